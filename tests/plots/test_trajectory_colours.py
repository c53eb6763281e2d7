"""The trajectory picture: the zones have colours of their own (none of the modes'), are in the
legend, and the legend sits beside the map, not on it (a warehouse fills its whole box); a saved
picture is closed (a tuning run draws six)."""

from __future__ import annotations

import matplotlib.colors as mcolors
import numpy as np

from fuzzynav.controllers import FuzzyNavigator, paper_baseline
from fuzzynav.params import ControllerLimits
from fuzzynav.plots.trajectory import _MODE_COLOURS, plot_episode
from fuzzynav.sim.policies import navigator_policy
from fuzzynav.sim.rollout import RolloutConfig, rollout
from fuzzynav.sim.scenarios import get_scenario


def test_zones_have_their_own_colours_and_the_legend_stays_off_the_map(tmp_path):
    import matplotlib.pyplot as plt

    scenario = get_scenario("warehouse")
    world = scenario.generate(scenario.params_type(), 1, np.random.default_rng(0))
    nav = FuzzyNavigator.from_params(paper_baseline(), ControllerLimits())
    out = rollout(world, navigator_policy(nav), RolloutConfig(max_time_s=30.0, record=True), 0)
    assert (out.trajectory.mode[0] == 1).any()  # an OAFLC switch, so zones are drawn
    fig = plot_episode(world, out.trajectory, 0, tmp_path / "w.png", zones=nav)
    assert not plt.fignum_exists(fig.number)  # saved, so pyplot holds it no longer
    ax = fig.axes[0]
    legend = ax.get_legend()
    labels = [t.get_text() for t in legend.get_texts()]
    assert "safe zone at a switch" in labels and "avoiding zone at a switch" in labels
    handles = dict(zip(labels, legend.legend_handles, strict=True))
    modes = {mcolors.to_hex(c) for c in _MODE_COLOURS.values()}
    for zone in ("safe zone at a switch", "avoiding zone at a switch"):
        assert mcolors.to_hex(handles[zone].get_color()) not in modes
    fig.canvas.draw()
    box, axes = legend.get_window_extent(), ax.get_window_extent()
    assert box.x0 >= axes.x1  # entirely to the right of the map
