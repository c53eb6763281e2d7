"""Write the shipped floor map, configs/maps/floor.{yaml,pgm}, and print its stations.

    python scripts/make_floor_map.py [--out configs/maps/floor] [--seed 0]

The map is a warehouse floor scanned the way lidar SLAM maps one (``fuzzynav.sim.synthetic_floor``:
dotted rack fronts, ragged walls, specks, unknown outside, a slight tilt), saved as map_saver
saves a trinary map. The stations are printed in the map's frame for configs/floor.yaml.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fuzzynav.sim.maps import save_map
from fuzzynav.sim.synthetic_floor import FloorLayout, scan_floor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("configs/maps/floor"))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    layout = FloorLayout()
    values, origin, to_map = scan_floor(layout, seed=args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    origin = tuple(round(v, 3) for v in origin)  # as map_saver writes it (3 digits)
    path = save_map(args.out, values, layout.resolution_m, origin)
    h, w = values.shape
    print(f"wrote {path} ({w} x {h} pixels at {layout.resolution_m} m)")
    print("stations:")
    for name, xy in layout.stations().items():
        x, y = np.round(to_map(np.array(xy)), 2)
        print(f"    {name}: [{x}, {y}]")


if __name__ == "__main__":
    main()
