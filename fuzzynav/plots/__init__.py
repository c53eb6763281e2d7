"""Pictures (matplotlib). Nothing in the simulator or the runtime imports this package."""

from fuzzynav.plots.trajectory import ZoneStyle, animate_episode, plot_episode

__all__ = ["ZoneStyle", "animate_episode", "plot_episode"]
