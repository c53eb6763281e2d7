"""ROS map_server maps: read (and write) the YAML + image pair a robot's SLAM saved, exactly as
nav2's map_server interprets it, and clean the grid up for simulation.

The semantics follow ``nav2_map_server/src/map_io.cpp`` (``loadMapYaml``, ``loadMapFromFile``):

- YAML fields ``image`` (relative paths are relative to the YAML file's folder), ``resolution``
  [m/pixel], ``origin`` = [x, y, yaw] the pose of the LOWER-LEFT pixel [m, m, rad, yaw
  counter-clockwise], ``negate`` (0/1 or a bool), ``occupied_thresh``, ``free_thresh``, and the
  optional ``mode`` (``trinary``, the default, ``scale`` or ``raw``).
- ``shade`` of a pixel = the mean of its R, G and B channels over 255 (a grey image: its one
  channel); in trinary mode an image with an alpha channel averages the opacity in with them.
- ``occ = shade`` if ``negate`` else ``1 - shade``.
- trinary: ``occ > occupied_thresh`` -> 100 (occupied), ``occ < free_thresh`` -> 0 (free), else
  -1 (unknown). scale: a pixel that is not fully opaque -> -1; above/below the thresholds as in
  trinary; in between ``rint((occ - free_thresh) / (occupied_thresh - free_thresh) * 100)``.
  raw: ``round(shade * 255)`` when in [0, 100], else -1 (negate and thresholds unused).
- image row y goes to grid row ``height - y - 1``: the image's top row is the grid's last row,
  the one farthest along the grid's y axis (``fuzzynav.sim.planning`` has the frame).

map_saver writes trinary maps as 254 (free), 0 (occupied) and 205 (unknown) grey levels
(``tryWriteMapToFile``). Its ROS 2 default ``free_thresh: 0.25`` reads the 205 of unknown cells
back as FREE (occ = 50 / 255 = 0.196 < 0.25; slam_toolbox issue #587): that is what map_server
does with such a file, and so does this reader. :func:`save_map` writes ROS 1's 0.196, which
keeps unknown unknown; a user whose file says 0.25 should set it to 0.196.

Beyond map_server: a cell is an obstacle for the simulator when its value is at least
``lethal_threshold`` (100, as nav2's costmap static layer's ``lethal_cost_threshold``), or when
it is unknown and ``unknown_is_obstacle`` (the default: the robot never drives into unmapped
space). :func:`clean_occupancy` optionally drops specks of noise and closes small gaps (dotted
rack legs) with ``scipy.ndimage``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from fuzzynav.sim.planning import OccupancyGrid

__all__ = [
    "MAP_MODES",
    "MapError",
    "MapMeta",
    "MapOptions",
    "clean_occupancy",
    "load_map",
    "occupancy_values",
    "read_image",
    "read_map_yaml",
    "save_map",
]

MAP_MODES = ("trinary", "scale", "raw")
UNKNOWN = -1  # nav2_util::OCC_GRID_UNKNOWN
MAX_PIXELS = 64_000_000  # refuse larger images before reading their data (8000 x 8000) [px]
_FIELDS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")


class MapError(ValueError):
    """A map that cannot be read; the message names the file and the field."""


@dataclass(frozen=True)
class MapMeta:
    """The map's YAML file, resolved."""

    image: Path  # the image file, made absolute against the YAML file's folder
    resolution_m: float  # [m/pixel]
    origin: tuple[float, float, float]  # lower-left pixel's pose x [m], y [m], yaw [rad]
    negate: bool  # dark pixels free, light ones occupied
    occupied_thresh: float  # occ above this: occupied [-]
    free_thresh: float  # occ below this: free [-]
    mode: str = "trinary"  # one of MAP_MODES


@dataclass(frozen=True)
class MapOptions:
    """How the simulator turns a map's values into obstacles (module docstring)."""

    unknown_is_obstacle: bool = True  # unknown (-1) cells are obstacles
    lethal_threshold: int = 100  # values at or above this are obstacles (1..100)
    speck_max_cells: int = 0  # drop occupied blobs of at most this many cells; 0: keep all
    close_gaps_m: float = 0.0  # close gaps up to this wide between obstacles [m]; 0: off

    def __post_init__(self) -> None:
        if not 1 <= self.lethal_threshold <= 100:
            raise ValueError("map.lethal_threshold must be in [1, 100]")
        if self.speck_max_cells < 0:
            raise ValueError("map.speck_max_cells must be >= 0")
        if not (math.isfinite(self.close_gaps_m) and self.close_gaps_m >= 0):
            raise ValueError("map.close_gaps_m must be >= 0")


def read_map_yaml(path: str | Path) -> MapMeta:
    """Read and check a map_server YAML file (``loadMapYaml``); errors name the field."""
    path = Path(path)
    where = str(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MapError(f"{where}: no such map file") from None
    except (OSError, yaml.YAMLError) as e:
        raise MapError(f"{where}: not a readable YAML file ({str(e).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise MapError(f"{where}: a map YAML file is a mapping of {', '.join(_FIELDS)}")
    unknown = sorted(set(doc) - set(_FIELDS))
    if unknown:
        raise MapError(f"{where}: unknown field {unknown[0]!r}; known: {', '.join(_FIELDS)}")
    for name in _FIELDS[:-1]:
        if name not in doc:
            raise MapError(f"{where}: {name} is missing")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise MapError(f"{where}: image must be a non-empty file name")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    res = _number(doc, "resolution", where)
    if not res > 0:
        raise MapError(f"{where}: resolution must be > 0 m/pixel, got {res}")
    origin = doc["origin"]
    if not isinstance(origin, list | tuple) or len(origin) != 3:
        raise MapError(f"{where}: origin must be [x, y, yaw] (3 numbers), got {origin!r}")
    origin = tuple(_number({"origin": v}, "origin", where) for v in origin)
    negate = doc["negate"]
    if negate not in (0, 1) or isinstance(negate, float):  # True/False are 1/0
        raise MapError(f"{where}: negate must be 0 or 1, got {negate!r}")
    occ_th = _number(doc, "occupied_thresh", where)
    free_th = _number(doc, "free_thresh", where)
    if not 0.0 <= free_th < occ_th <= 1.0:
        raise MapError(f"{where}: free_thresh and occupied_thresh must satisfy 0 <= free_thresh "
                       f"< occupied_thresh <= 1, got {free_th} and {occ_th}")
    mode = doc.get("mode", "trinary")
    if mode not in MAP_MODES:
        raise MapError(f"{where}: mode must be one of {', '.join(MAP_MODES)}, got {mode!r}")
    if not image_path.is_file():
        raise MapError(f"{where}: image: no such file {str(image_path)!r}")
    return MapMeta(image_path, res, origin, bool(negate), occ_th, free_th, mode)


def _number(doc: dict, name: str, where: str) -> float:
    value = doc[name]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MapError(f"{where}: {name} must be a finite number, got {value!r}")
    return float(value)


def read_image(path: str | Path, max_pixels: int = MAX_PIXELS) -> tuple[np.ndarray, np.ndarray]:
    """An image's pixels as ``(channels, alpha)``, image row 0 its top.

    ``channels`` (H, W, C) values in [0, 1] with C = 1 (grey) or 3 (colour); ``alpha`` (H, W)
    opacity in [0, 1], all ones without an alpha channel. PGM (P5 binary and P2 plain, 8 or 16
    bit) is read here, anything else (PNG, BMP) through Pillow; either way the size is checked
    from the header before any pixel data is read.
    """
    path = Path(path)
    with path.open("rb") as f:
        magic = f.read(2)
    if magic in (b"P5", b"P2"):
        channels = _read_pgm(path, max_pixels)
        return channels, np.ones(channels.shape[:2])
    from PIL import Image

    try:
        img = Image.open(path)  # reads the header only
    except (OSError, Image.DecompressionBombError) as e:
        raise MapError(f"{path}: image: not a readable image ({e})") from None
    width, height = img.size
    _check_size(path, width, height, max_pixels)
    has_alpha = "A" in img.getbands() or "transparency" in img.info
    if img.mode.startswith("I;16"):
        data = np.asarray(img, dtype=float) / 65535.0
        return data[..., None], np.ones(data.shape)
    grey = img.mode in ("L", "LA", "1", "I", "F") or (img.mode == "P" and _grey_palette(img))
    rgba = np.asarray(img.convert("RGBA"), dtype=float) / 255.0  # (H, W, 4)
    alpha = rgba[..., 3] if has_alpha else np.ones(rgba.shape[:2])
    return (rgba[..., :1] if grey else rgba[..., :3]), alpha


def _grey_palette(img) -> bool:
    pal = np.asarray(img.getpalette() or [], dtype=int).reshape(-1, 3)
    return bool(len(pal)) and bool(np.all(pal == pal[:, :1]))


def _check_size(path: Path, width: int, height: int, max_pixels: int) -> None:
    if width < 1 or height < 1:
        raise MapError(f"{path}: image: empty image ({width} x {height} pixels)")
    if width * height > max_pixels:
        raise MapError(f"{path}: image: {width} x {height} pixels is more than the "
                       f"{max_pixels:,} a map may have")


def _read_pgm(path: Path, max_pixels: int) -> np.ndarray:
    """(H, W, 1) values in [0, 1] of a P5 or P2 PGM (Netpbm: header tokens separated by
    whitespace, ``#`` comments to the end of a line, one whitespace byte before P5's data)."""
    with path.open("rb") as f:
        head = f.read(4096)
        tokens, pos = [], 0
        while len(tokens) < 4:
            while pos < len(head) and head[pos:pos + 1].isspace():
                pos += 1
            if pos < len(head) and head[pos:pos + 1] == b"#":
                while pos < len(head) and head[pos:pos + 1] not in (b"\n", b"\r"):
                    pos += 1
                continue
            start = pos
            while pos < len(head) and not head[pos:pos + 1].isspace() and head[pos:pos + 1] != b"#":
                pos += 1
            if start == pos:
                raise MapError(f"{path}: image: truncated PGM header")
            tokens.append(head[start:pos])
        magic = tokens[0]
        try:
            width, height, maxval = (int(t) for t in tokens[1:])
        except ValueError:
            raise MapError(f"{path}: image: bad PGM header {b' '.join(tokens)!r}") from None
        _check_size(path, width, height, max_pixels)
        if not 1 <= maxval <= 65535:
            raise MapError(f"{path}: image: PGM maxval must be in [1, 65535], got {maxval}")
        if magic == b"P5":
            f.seek(pos + 1)  # one whitespace byte ends the header
            dtype = np.dtype(">u2") if maxval > 255 else np.dtype("u1")
            raw = f.read(width * height * dtype.itemsize)
            if len(raw) != width * height * dtype.itemsize:
                raise MapError(f"{path}: image: PGM data holds {len(raw) // dtype.itemsize} "
                               f"pixels, the header says {width} x {height}")
            data = np.frombuffer(raw, dtype=dtype).astype(float)
        else:
            f.seek(pos)
            text = b"\n".join(line.split(b"#")[0] for line in f.read().splitlines())
            data = np.array(text.split(), dtype=float)
            if data.size != width * height:
                raise MapError(f"{path}: image: PGM data holds {data.size} pixels, the header "
                               f"says {width} x {height}")
    return (data.reshape(height, width) / maxval)[..., None]


def occupancy_values(meta: MapMeta, channels: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """(H, W) int8 nav_msgs/OccupancyGrid values (-1 unknown, 0..100) in GRID row order (row 0
    the image's bottom row), exactly as ``loadMapFromFile`` (module docstring)."""
    parts = [channels[..., c] for c in range(channels.shape[-1])]
    if meta.mode == "trinary" and not np.all(alpha == 1.0):
        parts.append(alpha)  # map_io averages the opacity in, in trinary mode
    shade = np.mean(parts, axis=0) if len(parts) > 1 else parts[0]  # (H, W) in [0, 1]
    occ = shade if meta.negate else 1.0 - shade
    values = np.full(shade.shape, UNKNOWN, np.int16)
    if meta.mode == "raw":
        raw = np.round(shade * 255.0)
        values = np.where((raw >= 0) & (raw <= 100), raw, UNKNOWN).astype(np.int16)
    else:
        values[occ < meta.free_thresh] = 0
        if meta.mode == "scale":
            mid = (occ >= meta.free_thresh) & (occ <= meta.occupied_thresh)
            scaled = np.rint((occ - meta.free_thresh)
                             / (meta.occupied_thresh - meta.free_thresh) * 100.0)
            values[mid] = scaled[mid]
        values[occ > meta.occupied_thresh] = 100
        if meta.mode == "scale":
            values[alpha < 1.0] = UNKNOWN  # any transparency is unknown
    return values[::-1].astype(np.int8)  # data[width * (height - y - 1) + x]


def clean_occupancy(occupied: np.ndarray, resolution_m: float, speck_max_cells: int = 0,
                    close_gaps_m: float = 0.0) -> np.ndarray:
    """(H, W) bool obstacles with specks of at most ``speck_max_cells`` (8-connected) removed,
    then gaps up to ``close_gaps_m`` wide closed (a morphological closing with a square, which
    joins even one-cell-thin dotted lines, as a disc would not), so a dotted rack front reads
    as one face. Closing never frees a cell."""
    from scipy import ndimage  # only maps need it; the simulator imports without scipy

    out = np.asarray(occupied, bool).copy()
    if speck_max_cells > 0:
        labels, n = ndimage.label(out, structure=np.ones((3, 3), bool))
        if n:
            sizes = np.bincount(labels.ravel())
            small = sizes <= speck_max_cells
            small[0] = False
            out[small[labels]] = False
    radius = int(math.ceil(0.5 * close_gaps_m / resolution_m))
    if radius > 0:
        square = np.ones((2 * radius + 1, 2 * radius + 1), bool)
        padded = np.pad(out, radius + 1, constant_values=False)
        closed = ndimage.binary_closing(padded, structure=square)[radius + 1:-radius - 1,
                                                                 radius + 1:-radius - 1]
        out |= closed
    return out


def load_map(path: str | Path, options: MapOptions | None = None) -> OccupancyGrid:
    """The map at ``path`` (its YAML file) as the simulator's obstacle grid."""
    options = options or MapOptions()
    meta = read_map_yaml(path)
    channels, alpha = read_image(meta.image)
    values = occupancy_values(meta, channels, alpha)
    occupied = values >= options.lethal_threshold
    if options.unknown_is_obstacle:
        occupied |= values == UNKNOWN
    occupied = clean_occupancy(occupied, meta.resolution_m, options.speck_max_cells,
                               options.close_gaps_m)
    if occupied.all():
        raise MapError(f"{path}: the map has no free cell")
    return OccupancyGrid(occupied, meta.resolution_m, meta.origin[:2], meta.origin[2])


def save_map(path: str | Path, values: np.ndarray, resolution_m: float,
             origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
             occupied_thresh: float = 0.65, free_thresh: float = 0.196) -> Path:
    """Write (H, W) OccupancyGrid values (grid row order) as map_saver does in trinary mode:
    ``<path>.yaml`` and a P5 ``<path>.pgm`` beside it; returns the YAML file's path."""
    path = Path(path).with_suffix("")
    values = np.asarray(values)
    free_i, occ_i = round(free_thresh * 100), round(occupied_thresh * 100)
    img = np.full(values.shape, 205, np.uint8)  # unknown
    img[(values >= 0) & (values <= free_i)] = 254
    img[(values >= occ_i) & (values <= 100)] = 0
    img = img[::-1]  # grid row 0 is the image's bottom row
    h, w = img.shape
    pgm = path.with_suffix(".pgm")
    pgm.write_bytes(b"P5\n# CREATOR: fuzzynav save_map\n%d %d\n255\n" % (w, h) + img.tobytes())
    meta = {"image": pgm.name, "mode": "trinary", "resolution": float(resolution_m),
            "origin": [float(v) for v in origin], "negate": 0,
            "occupied_thresh": float(occupied_thresh), "free_thresh": float(free_thresh)}
    out = path.with_suffix(".yaml")
    out.write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=None),
                   encoding="utf-8")
    return out
