"""Pictures of a controller: every variable's membership functions and the rule tables.

- :func:`plot_membership_functions`: one panel per input variable (TFLC error angle and
  distance; OAFLC obstacle speed, relative position and deflection), one curve per label with
  its name at the peak. Several controllers (say, before and after tuning) are overlaid, one
  line style each.
- :func:`plot_rule_tables`: the TFLC table (error angle x distance) and the OAFLC tables
  (relative position x deflection, one per obstacle-speed label), as heatmaps of the wheel
  speed with the nearest output label written in each cell.

The curves are drawn from the fuzzy systems the engine evaluates (``build_tflc`` and
``build_oaflc``), so the picture is the controller, not a re-derivation of it. matplotlib is
imported only when a picture is drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fuzzynav.controllers import build_oaflc, build_tflc
from fuzzynav.fis import FuzzySystem, OutputVariable, Variable
from fuzzynav.params import ControllerLimits, ControllerParams

__all__ = ["nearest_output_label", "plot_membership_functions", "plot_rule_tables"]

_LINE_STYLES = ("-", "--", ":", "-.")
_ANGLE_VARIABLES = ("error_angle", "relative_position", "deflection")
_UNITS = {
    "error_angle": ("error angle e", "deg"),
    "distance": ("distance to target d", "m"),
    "obstacle_speed": ("obstacle speed V_o", "m/s"),
    "relative_position": ("relative position P_o", "deg"),
    "deflection": ("deflection theta_o", "deg"),
}


def nearest_output_label(output: OutputVariable, value: np.ndarray) -> np.ndarray:
    """The output label whose evenly spaced singleton is nearest ``value``
    (:meth:`fuzzynav.fis.OutputVariable.nearest_label`, as the controller file's ``labels``).

    Consequents are continuous wheel speeds; this is the name a reader would give them.
    """
    return output.nearest_label(value)


def _single(params: ControllerParams) -> ControllerParams:
    if params.batch_shape != ():
        raise ValueError(
            f"plots take one controller, got a batch of shape {params.batch_shape}; use .row(i)"
        )
    return params


def _systems(params: ControllerParams, limits: ControllerLimits) -> tuple[FuzzySystem, ...]:
    p = _single(params)
    return build_tflc(p, limits), build_oaflc(p, limits)


def _curves(v: Variable, n: int = 1441) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n,) grid in the variable's units for plotting, the same grid in its own units, and
    (n, M) memberships."""
    low, high = v.universe
    x = np.linspace(low, high, n)
    shown = np.degrees(x) if v.name in _ANGLE_VARIABLES else x
    return shown, x, v.membership(x)


def _peak(v: Variable, k: int) -> float:
    """Where label ``k`` is 1, in the variable's own units, inside the universe."""
    low, high = v.universe
    a, b, c, d = np.asarray(v.mfs, dtype=float)[k]
    if v.circular:
        centre = 0.5 * (b + c)
        return float(low + np.mod(centre - low, high - low))
    return 0.5 * (max(b, low) + min(c, high))


def plot_membership_functions(
    controllers: ControllerParams | Sequence[ControllerParams],
    path: str | Path,
    *,
    names: Sequence[str] | None = None,
    limits: ControllerLimits | None = None,
    title: str = "",
) -> Path:
    """Every input variable's membership functions as a PNG; several controllers overlaid.

    Args:
        controllers: one controller, or up to four (e.g. the baseline and a tuned one).
        path: the PNG to write.
        names: a legend entry per controller (default "controller 0", ...).
        limits: the universes (default ``ControllerLimits()``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if isinstance(controllers, ControllerParams):
        controllers = [controllers]
    if not 1 <= len(controllers) <= len(_LINE_STYLES):
        raise ValueError(f"plot 1 to {len(_LINE_STYLES)} controllers, got {len(controllers)}")
    names = (
        list(names) if names is not None else [f"controller {i}" for i in range(len(controllers))]
    )
    if len(names) != len(controllers):
        raise ValueError("names needs one entry per controller")
    limits = limits or ControllerLimits()
    systems = [_systems(c, limits) for c in controllers]

    panels = [(0, 0), (0, 1), (1, 0), (1, 1), (1, 2)]  # (system, input) per panel
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.6 * len(panels)))
    colours = plt.get_cmap("tab10").colors
    for ax, (s, i) in zip(axes, panels, strict=True):
        for c, (sys_pair, style) in enumerate(zip(systems, _LINE_STYLES, strict=False)):
            v = sys_pair[s].inputs[i]
            shown, _, mu = _curves(v)
            for k, label in enumerate(v.labels):
                ax.plot(shown, mu[:, k], style, color=colours[k % len(colours)], lw=1.6)
                peak = _peak(v, k)
                px = np.degrees(peak) if v.name in _ANGLE_VARIABLES else peak
                lo, hi = shown[0], shown[-1]
                px = min(max(px, lo + 0.015 * (hi - lo)), hi - 0.015 * (hi - lo))  # on the axes
                ax.text(
                    px,
                    1.04 + 0.13 * c,
                    label,
                    ha="center",
                    va="bottom",
                    fontsize=8,
                    color=colours[k % len(colours)],
                )
        v0 = systems[0][s].inputs[i]
        what, unit = _UNITS.get(v0.name, (v0.name, ""))
        system_name = systems[0][s].name.upper()
        ax.set_title(
            f"{system_name}: {what}" + (" (circular)" if v0.circular else ""),
            loc="left",
            fontsize=10,
        )
        ax.set_xlabel(f"{what} [{unit}]" if unit else what)
        ax.set_ylabel("membership")
        ax.set_ylim(-0.03, 1.1 + 0.13 * len(systems))
        lo, hi = v0.universe
        if v0.name in _ANGLE_VARIABLES:
            lo, hi = np.degrees(lo), np.degrees(hi)
            ax.set_xticks(np.arange(-180, 181, 45))
        ax.set_xlim(lo, hi)
        ax.grid(alpha=0.3)
    if len(systems) > 1:
        handles = [
            plt.Line2D([], [], color="0.2", ls=style, label=name)
            for name, style in zip(names, _LINE_STYLES, strict=False)
        ]
        axes[0].legend(
            handles=handles,
            loc="upper right",
            fontsize=8,
            framealpha=0.9,
            bbox_to_anchor=(1.0, 1.45),
            ncol=len(handles),
        )
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _heatmap(
    ax: Any,
    table: np.ndarray,
    output: OutputVariable,
    rows: Sequence[str],
    cols: Sequence[str],
    v_range: tuple[float, float],
    title: str,
    xlabel: str,
    ylabel: str,
) -> Any:
    """One rule table: wheel speed as colour, the nearest output label and the value as text."""
    v_min, v_max = v_range
    image = ax.imshow(table, cmap="viridis", vmin=v_min, vmax=v_max, aspect="auto")
    names = nearest_output_label(output, table)
    for r in range(table.shape[0]):
        for c in range(table.shape[1]):
            light = table[r, c] < v_min + 0.6 * (v_max - v_min)
            ax.text(
                c,
                r,
                f"{names[r, c]}\n{table[r, c]:.2f}",
                ha="center",
                va="center",
                fontsize=7,
                color="white" if light else "black",
            )
    ax.set_xticks(range(len(cols)), cols)
    ax.set_yticks(range(len(rows)), rows)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    return image


def plot_rule_tables(
    params: ControllerParams,
    path: str | Path,
    *,
    limits: ControllerLimits | None = None,
    title: str = "",
) -> Path:
    """The TFLC and OAFLC rule tables of one controller as annotated heatmaps, in a PNG.

    Rows: TFLC error-angle labels x distance labels; OAFLC relative position x deflection, one
    pair of tables (LV, RV) per obstacle-speed label. Each cell shows the nearest output label
    and the consequent [m/s].
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    limits = limits or ControllerLimits()
    tflc, oaflc = _systems(params, limits)
    # one colour scale for every table: from the low end of the TFLC's universe (0, or its
    # inner wheel's fastest backward speed) to the top speed
    v_range = (tflc.outputs[0].universe[0], limits.max_wheel_speed_mps)
    t_table = np.asarray(tflc.consequents)  # (2, 7, 7) wheel x angle x distance [m/s]
    o_table = np.asarray(oaflc.consequents)  # (2, 2, 3, 8) wheel x V_o x P_o x theta_o [m/s]
    angle, distance = tflc.inputs
    speed, position, deflection = oaflc.inputs

    n_rows = 1 + len(speed.labels)
    fig, axes = plt.subplots(n_rows, 2, figsize=(13, 3.6 * n_rows), layout="constrained")
    image = None
    for w, out in enumerate(tflc.outputs):
        image = _heatmap(
            axes[0, w],
            t_table[w],
            out,
            angle.labels,
            distance.labels,
            v_range,
            f"TFLC {out.name} [m/s]",
            "distance d",
            "error angle e",
        )
    for s, s_label in enumerate(speed.labels):
        for w, out in enumerate(oaflc.outputs):
            _heatmap(
                axes[1 + s, w],
                o_table[w, s],
                out,
                position.labels,
                [f"{t}°" for t in deflection.labels],
                v_range,
                f"OAFLC {out.name}, V_o = {s_label} [m/s]",
                "deflection theta_o",
                "position P_o",
            )
    fig.colorbar(image, ax=axes, shrink=0.5, label="wheel speed [m/s]")
    if title:
        fig.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
