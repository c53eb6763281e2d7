"""The map_server reader against nav2's map_io semantics, on maps the tests write."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from fuzzynav.sim.maps import (
    MapError,
    MapOptions,
    clean_occupancy,
    load_map,
    occupancy_values,
    read_image,
    read_map_yaml,
    save_map,
)

# A 3 x 4 image, row 0 the TOP: black (occupied) top-left, mid grey (unknown) bottom-right.
PIXELS = np.array([[0, 254, 254, 254],
                   [254, 254, 100, 254],
                   [254, 254, 254, 205]], np.uint8)


def _yaml(tmp_path, image="map.pgm", **fields) -> str:
    doc = {"image": image, "resolution": 0.5, "origin": [1.0, 2.0, 0.0], "negate": 0,
           "occupied_thresh": 0.65, "free_thresh": 0.196}
    doc.update(fields)
    lines = [f"{k}: {v}" for k, v in doc.items() if v is not None]
    path = tmp_path / "map.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _p5(path, pixels=PIXELS, header=None):
    h, w = pixels.shape
    head = header if header is not None else b"P5\n# a comment\n%d %d\n255\n" % (w, h)
    path.write_bytes(head + pixels.tobytes())


def test_pixel_to_world_row_zero_is_the_top(tmp_path):
    _p5(tmp_path / "map.pgm")
    grid = load_map(_yaml(tmp_path), MapOptions(unknown_is_obstacle=False))
    assert grid.shape == (3, 4)
    # The black pixel is image row 0 (top), column 0: grid row 2, centred at
    # origin + (0.5 res, 2.5 res).
    assert grid.occupied[2, 0] and grid.occupied.sum() == 1
    assert np.allclose(grid.cell_to_world([2, 0]), [1.25, 3.25])
    assert not grid.is_free(np.array([1.25, 3.25])) and grid.is_free(np.array([1.25, 2.25]))


def test_rotated_origin(tmp_path):
    _p5(tmp_path / "map.pgm")
    grid = load_map(_yaml(tmp_path, origin=[1.0, 2.0, float(np.pi / 2)]),
                    MapOptions(unknown_is_obstacle=False))
    # With yaw 90 degrees the image's columns run along world +y and its rows (bottom to top)
    # along world -x: the top-left pixel's centre is at (1 - 2.5 res, 2 + 0.5 res).
    assert np.allclose(grid.cell_to_world([2, 0]), [1.0 - 1.25, 2.0 + 0.25])
    assert not grid.is_free(np.array([-0.25, 2.25]))
    assert grid.is_free(np.array([0.75, 2.25]))  # the bottom-left pixel is free


def _expected(pixels, negate=False, occ_th=0.65, free_th=0.196):
    """The trinary values map_io gives each pixel, in grid row order, computed one by one."""
    h, w = pixels.shape
    out = np.zeros((h, w), int)
    for y in range(h):
        for x in range(w):
            shade = pixels[y, x] / 255.0
            occ = shade if negate else 1.0 - shade
            value = 100 if occ_th < occ else (0 if occ < free_th else -1)
            out[h - y - 1, x] = value
    return out


def test_trinary_values_and_negate(tmp_path):
    _p5(tmp_path / "map.pgm")
    for negate in (0, 1):
        meta = read_map_yaml(_yaml(tmp_path, negate=negate))
        values = occupancy_values(meta, *read_image(meta.image))
        assert np.array_equal(values, _expected(PIXELS, bool(negate))), negate
    # negate: occ = shade, black is free and the near-white 254 is occupied.
    assert values[2, 0] == 0 and values[0, 0] == 100
    grid = load_map(_yaml(tmp_path, negate=1))
    assert not grid.occupied[2, 0] and grid.occupied[0, 0]


def test_plain_pgm_and_png_read_like_the_binary_pgm(tmp_path):
    _p5(tmp_path / "map.pgm")
    ref = load_map(_yaml(tmp_path)).occupied
    h, w = PIXELS.shape
    body = "\n".join(" ".join(str(v) for v in row) for row in PIXELS)
    (tmp_path / "plain.pgm").write_text(f"P2\n# plain\n{w} {h}\n255\n{body}\n")
    assert np.array_equal(load_map(_yaml(tmp_path, image="plain.pgm")).occupied, ref)
    Image.fromarray(PIXELS, "L").save(tmp_path / "map.png")
    assert np.array_equal(load_map(_yaml(tmp_path, image="map.png")).occupied, ref)
    rgb = np.repeat(PIXELS[..., None], 3, axis=2)
    Image.fromarray(rgb, "RGB").save(tmp_path / "rgb.png")
    assert np.array_equal(load_map(_yaml(tmp_path, image="rgb.png")).occupied, ref)


def test_scale_mode_grades_and_transparency_is_unknown(tmp_path):
    rgba = np.zeros((1, 4, 4), np.uint8)
    rgba[0, :, :3] = np.array([255, 128, 0, 0])[:, None]
    rgba[0, :, 3] = [255, 255, 255, 0]  # the last pixel is transparent
    Image.fromarray(rgba, "RGBA").save(tmp_path / "scale.png")
    meta = read_map_yaml(_yaml(tmp_path, image="scale.png", mode="scale",
                               occupied_thresh=0.9, free_thresh=0.1))
    values = occupancy_values(meta, *read_image(meta.image))
    occ = 1.0 - 128 / 255.0
    assert values.tolist() == [[0, int(np.rint((occ - 0.1) / 0.8 * 100)), 100, -1]]


def test_trinary_mode_averages_the_opacity_in(tmp_path):
    rgba = np.zeros((1, 2, 4), np.uint8)
    rgba[0, :, :3] = 255
    rgba[0, :, 3] = [255, 0]  # white opaque; white transparent: shade (3 + 0) / 4 = 0.75
    Image.fromarray(rgba, "RGBA").save(tmp_path / "alpha.png")
    meta = read_map_yaml(_yaml(tmp_path, image="alpha.png"))
    # The second: occ = 0.25, between free_thresh (0.196) and occupied_thresh: unknown.
    assert occupancy_values(meta, *read_image(meta.image)).tolist() == [[0, -1]]


def test_raw_mode_is_the_pixel_value(tmp_path):
    pixels = np.array([[0, 37, 100, 101, 255]], np.uint8)
    _p5(tmp_path / "raw.pgm", pixels)
    meta = read_map_yaml(_yaml(tmp_path, image="raw.pgm", mode="raw", negate=1))
    values = occupancy_values(meta, *read_image(meta.image))
    assert values.tolist() == [[0, 37, 100, -1, -1]]  # negate does not apply in raw mode


def test_save_map_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    values = rng.choice(np.array([-1, 0, 100]), size=(20, 30))
    path = save_map(tmp_path / "saved", values, 0.05, (-1.0, 2.0, 0.1))
    meta = read_map_yaml(path)
    assert meta.origin == (-1.0, 2.0, 0.1) and meta.resolution_m == 0.05
    assert np.array_equal(occupancy_values(meta, *read_image(meta.image)), values)
    # As map_server does, a file with ROS 2's default free_thresh 0.25 reads unknown as free.
    path = save_map(tmp_path / "ros2", values, 0.05, free_thresh=0.25)
    meta = read_map_yaml(path)
    assert np.array_equal(occupancy_values(meta, *read_image(meta.image)),
                          np.where(values == -1, 0, values))


@pytest.mark.parametrize(("fields", "message"), [
    ({"image": "nothing.pgm"}, "image: no such file"),
    ({"resolution": None}, "resolution is missing"),
    ({"resolution": -0.05}, "resolution must be > 0"),
    ({"origin": "[1.0, 2.0]"}, "origin must be"),
    ({"occupied_thresh": 0.1, "free_thresh": 0.5}, "free_thresh and occupied_thresh"),
    ({"negate": 2}, "negate must be 0 or 1"),
    ({"mode": "fancy"}, "mode must be one of"),
    ({"colour": "red"}, "unknown field 'colour'"),
])
def test_bad_map_yaml_names_the_field(tmp_path, fields, message):
    _p5(tmp_path / "map.pgm")
    with pytest.raises(MapError, match=message) as err:
        load_map(_yaml(tmp_path, **fields))
    assert "\n" not in str(err.value)


def test_wrong_size_and_huge_images_are_refused(tmp_path):
    _p5(tmp_path / "map.pgm", header=b"P5\n4 5\n255\n")  # 12 pixels, header says 20
    with pytest.raises(MapError, match="holds 12 pixels, the header says 4 x 5"):
        load_map(_yaml(tmp_path))
    # A header claiming 2 GB of pixels is refused before any data is read (there is none).
    (tmp_path / "huge.pgm").write_bytes(b"P5\n46341 46341\n255\n")
    with pytest.raises(MapError, match="46341 x 46341 pixels is more than"):
        load_map(_yaml(tmp_path, image="huge.pgm"))
    Image.new("L", (9000, 8000)).save(tmp_path / "big.png")
    with pytest.raises(MapError, match="9000 x 8000 pixels"):
        load_map(_yaml(tmp_path, image="big.png"))
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(MapError, match="not a readable image"):
        load_map(_yaml(tmp_path, image="junk.png"))


def test_cleaning_drops_specks_and_closes_dotted_lines():
    occ = np.zeros((40, 40), bool)
    occ[5, 5] = True  # a speck
    occ[20, 2:38:3] = True  # rack legs every 3 cells (15 cm at 5 cm)
    occ[20, 2:38:3] = True
    occ[30:34, 10:30] = True  # a solid rack
    out = clean_occupancy(occ, 0.05, speck_max_cells=1, close_gaps_m=0.0)
    assert not out[5, 5] and out[30:34, 10:30].all() and not out[20].any()
    out = clean_occupancy(occ, 0.05, speck_max_cells=0, close_gaps_m=0.15)
    assert out[20, 2:36].all()  # the legs read as one face
    assert out[5, 5] and not out[10, 10]  # closing frees nothing and fills no open floor
    assert np.all(out >= occ)
