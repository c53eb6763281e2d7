"""The floor map drawn under a picture, in the world frame."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fuzzynav.plots.floor import draw_map  # noqa: E402
from fuzzynav.sim.planning import OccupancyGrid  # noqa: E402


def test_draw_map_places_the_rotated_grid():
    occ = np.zeros((10, 20), bool)
    occ[0, 0] = True
    grid = OccupancyGrid(occ, 0.1, (1.0, 2.0), np.pi / 2)
    fig, ax = plt.subplots()
    draw_map(ax, grid)
    assert len(ax.images) == 1
    image = ax.images[0]
    assert image.get_array()[0, 0] > 0 and image.get_array()[0, 1] == 0  # row 0 at the bottom
    # The limits hold the rotated grid: x from 1 - 1.0 to 1, y from 2 to 2 + 2.0.
    assert np.allclose(ax.get_xlim(), (0.0, 1.0)) and np.allclose(ax.get_ylim(), (2.0, 4.0))
    plt.close(fig)
