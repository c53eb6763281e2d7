"""A warehouse floor as a SLAM run would map it: for the shipped floor map and the benchmarks.

The building (outer walls, rows of racks split by a main cross aisle, a few columns) is drawn
in its own frame, then scanned the way a lidar SLAM map comes out: rack bays holding pallets
show a solid front, empty bays only their legs (dotted lines) with the rack's inside unknown;
walls are ragged by a cell here and there; specks of noise dot the floor; everything outside
the walls is unknown; and the whole building sits ``tilt_deg`` off the image's axes (a map is
rarely started square to the walls). Values are nav_msgs/OccupancyGrid's (-1 unknown, 0 free,
100 occupied) in grid row order, ready for :func:`fuzzynav.sim.maps.save_map`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["FloorLayout", "scan_floor"]


@dataclass(frozen=True)
class FloorLayout:
    """The building to map [m]."""

    width_m: float = 24.0  # inside the outer walls, along x
    depth_m: float = 18.0  # along y
    rack_depth_m: float = 1.0  # one rack (two back to back read as one)
    aisle_width_m: float = 2.6  # between rows of racks
    end_aisle_m: float = 3.0  # between the racks' ends and the side walls
    cross_aisle_m: float = 4.0  # the main aisle across the racks' middle
    dock_depth_m: float = 4.0  # open floor along the bottom wall (loading docks)
    bay_m: float = 0.9  # rack bay width (leg to leg)
    full_bay_prob: float = 0.7  # a bay holds a pallet: its front reads solid
    wall_m: float = 0.15  # outer wall thickness
    n_columns: int = 3  # building columns standing in the dock area
    margin_m: float = 1.0  # unknown around the building in the image
    resolution_m: float = 0.05  # [m/cell]
    tilt_deg: float = 0.8  # the building off the image's axes [deg]
    speck_fraction: float = 1e-4  # free cells that read as occupied specks [-]

    def racks(self) -> np.ndarray:
        """(N, 4) rack rectangles [x_min, y_min, x_max, y_max] in the building frame [m]."""
        x0, x1 = self.end_aisle_m, self.width_m - self.end_aisle_m
        mid = 0.5 * (x0 + x1)
        halves = [(x0, mid - 0.5 * self.cross_aisle_m), (mid + 0.5 * self.cross_aisle_m, x1)]
        rows = []
        y = self.dock_depth_m
        while y + self.rack_depth_m <= self.depth_m - self.aisle_width_m + 1e-9:
            rows.append(y)
            y += self.rack_depth_m + self.aisle_width_m
        return np.array([[a, y, b, y + self.rack_depth_m] for y in rows for a, b in halves])

    def stations(self) -> dict[str, tuple[float, float]]:
        """Named points in the building frame [m]: docks, aisle ends, the cross aisle."""
        racks = self.racks()
        ys = sorted(set(racks[:, 3].round(6)))
        aisles = [y + 0.5 * self.aisle_width_m for y in ys[:-1]]
        x0, x1 = self.end_aisle_m, self.width_m - self.end_aisle_m
        mid = 0.5 * (x0 + x1)
        out = {f"dock_{i + 1}": (x, 0.5 * self.dock_depth_m)
               for i, x in enumerate(np.linspace(3.0, self.width_m - 3.0, 3))}
        for i, y in enumerate(aisles):
            out[f"aisle_{i + 1}_west"] = (x0 + 2.0, y)
            out[f"aisle_{i + 1}_east"] = (x1 - 2.0, y)
        out["cross_north"] = (mid, self.depth_m - 1.2)
        return out


def scan_floor(layout: FloorLayout, seed: int = 0
               ) -> tuple[np.ndarray, tuple[float, float, float], Callable]:
    """Map ``layout`` as SLAM would: ``(values, origin, to_map)``.

    ``values`` (H, W) int8 in grid row order; ``origin`` the map's [x, y, yaw] (yaw 0, as
    map_saver writes it, with the building tilted inside the image instead); ``to_map`` turns
    building-frame points (..., 2) into the map's world frame.
    """
    rng = np.random.default_rng(seed)
    res = layout.resolution_m
    # The building frame, at twice the resolution, so the tilted resampling keeps thin legs.
    fine = res / 2
    m = layout.margin_m
    w, h = layout.width_m + 2 * m, layout.depth_m + 2 * m
    nx, ny = int(math.ceil(w / fine)), int(math.ceil(h / fine))
    xs = (np.arange(nx) + 0.5) * fine - m  # cell centres, building frame [m]
    ys = (np.arange(ny) + 0.5) * fine - m
    X, Y = np.meshgrid(xs, ys)  # (ny, nx)
    t = layout.wall_m
    inside = (X > 0) & (X < layout.width_m) & (Y > 0) & (Y < layout.depth_m)
    values = np.where(inside, 0, -1).astype(np.int8)
    wall = (((X > -t) & (X < layout.width_m + t) & (Y > -t) & (Y < layout.depth_m + t))
            & ~inside)
    values[wall] = 100

    def box(x0, y0, x1, y1):
        return (X >= x0) & (X < x1) & (Y >= y0) & (Y < y1)

    leg = 0.1  # [m]
    for x0, y0, x1, y1 in layout.racks():
        values[box(x0, y0, x1, y1)] = -1  # the rack's inside: never seen
        n_bays = max(1, int(round((x1 - x0) / layout.bay_m)))
        edges = np.linspace(x0, x1, n_bays + 1)
        for face_y in (y0, y1 - leg):
            for a, b in zip(edges[:-1], edges[1:], strict=True):
                if rng.random() < layout.full_bay_prob:
                    values[box(a, face_y, b, face_y + leg)] = 100  # a pallet's front
            for a in edges:
                values[box(a - leg / 2, face_y, a + leg / 2, face_y + leg)] = 100  # legs
        values[box(x0, y0, x0 + leg, y1)] = 100  # the rack's ends are frames, seen solid
        values[box(x1 - leg, y0, x1, y1)] = 100
    for i in range(int(layout.n_columns)):
        cx = (i + 1) * layout.width_m / (layout.n_columns + 1)
        cy = 0.5 * layout.dock_depth_m + (1.0 if i % 2 else -1.0) * 0.25 * layout.dock_depth_m
        values[box(cx - 0.2, cy - 0.2, cx + 0.2, cy + 0.2)] = 100
    # Ragged walls: a cell of the wall's inner face now and then.
    ragged = inside & (rng.random(values.shape) < 0.02) & (
        (X < 2 * fine) | (X > layout.width_m - 2 * fine)
        | (Y < 2 * fine) | (Y > layout.depth_m - 2 * fine))
    values[ragged] = 100

    # Resample into the map's image, the building tilted by tilt_deg about its centre.
    tilt = math.radians(layout.tilt_deg)
    c, s = math.cos(tilt), math.sin(tilt)
    centre = np.array([0.5 * layout.width_m, 0.5 * layout.depth_m])

    def to_map(p):
        d = np.asarray(p, float) - centre
        return np.stack([c * d[..., 0] - s * d[..., 1], s * d[..., 0] + c * d[..., 1]], -1)

    corners = to_map(np.array([[-m, -m], [w - m, -m], [w - m, h - m], [-m, h - m]]))
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    out_w, out_h = int(math.ceil((hi[0] - lo[0]) / res)), int(math.ceil((hi[1] - lo[1]) / res))
    u = lo[0] + (np.arange(out_w) + 0.5) * res
    v = lo[1] + (np.arange(out_h) + 0.5) * res
    U, V = np.meshgrid(u, v)  # map-frame cell centres [m]
    # A map cell is occupied if any of four points in it falls on an occupied building cell
    # (a lidar return marks the cell), free only if all four fall on free floor.
    out = np.full((out_h, out_w), -1, np.int8)
    best = np.full((out_h, out_w), -2, np.int16)
    for di in (-0.25, 0.25):
        for dj in (-0.25, 0.25):
            # back into the building frame: the inverse rotation
            jj = np.floor((c * (U + dj * res) + s * (V + di * res) + centre[0] + m) / fine)
            ii = np.floor((-s * (U + dj * res) + c * (V + di * res) + centre[1] + m) / fine)
            jj, ii = jj.astype(np.int64), ii.astype(np.int64)
            inb = (ii >= 0) & (ii < ny) & (jj >= 0) & (jj < nx)
            val = np.where(inb, values[np.clip(ii, 0, ny - 1), np.clip(jj, 0, nx - 1)], -1)
            rank = np.where(val == 100, 2, np.where(val == 0, 0, 1))  # occupied > unknown > free
            best = np.maximum(best, rank)
    out[best == 0] = 0
    out[best == 2] = 100
    free = np.argwhere(out == 0)
    n_specks = int(layout.speck_fraction * len(free))
    specks = free[rng.choice(len(free), n_specks, replace=False)]
    out[specks[:, 0], specks[:, 1]] = 100
    origin = (float(lo[0]), float(lo[1]), 0.0)
    return out, origin, to_map
