"""A floor map under a picture: the occupancy grid of a world that has one."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.transforms import Affine2D

from fuzzynav.sim.planning import OccupancyGrid

__all__ = ["draw_map"]


def draw_map(ax: Axes, grid: OccupancyGrid) -> None:
    """Draw ``grid``'s obstacles (dark grey) in the world frame, under everything else."""
    h, w = grid.shape
    r = grid.resolution_m
    ox, oy = grid.origin_xy
    img = np.where(grid.occupied, 0.75, 0.0)  # grid row 0 at the bottom: origin="lower"
    turn = Affine2D().rotate_around(ox, oy, grid.origin_yaw_rad) + ax.transData
    ax.imshow(img, origin="lower", extent=(ox, ox + w * r, oy, oy + h * r), cmap="Greys",
              vmin=0.0, vmax=1.0, interpolation="nearest", transform=turn, zorder=0)
    corners = grid.corners_world()
    ax.set_xlim(corners[:, 0].min(), corners[:, 0].max())
    ax.set_ylim(corners[:, 1].min(), corners[:, 1].max())
