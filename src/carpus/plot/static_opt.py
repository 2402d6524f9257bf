"""Muscle forces over the task, laid out like Monsabert 2018 Figs. 6-7."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from carpus.optimization.static import StaticOptimizationResult
from carpus.plot._axes import figure_and_axes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["StaticOptimizationDisplay"]

FLEXORS = ("FCU", "FCR", "PL", "APL")
#: N, forces are drawn rounded to this (QP solver noise is ~1e-10 N).
FORCE_RESOLUTION_N = 1e-6


def _drawn(forces: Any) -> Any:
    return np.round(np.asarray(forces, dtype=np.float64) / FORCE_RESOLUTION_N) * FORCE_RESOLUTION_N


@dataclass(frozen=True, slots=True)
class StaticOptimizationDisplay:
    """Top: the joint angle; then flexor and extensor forces (N) against time (s).

    Models without the wrist's flexors (FCU, FCR, PL, APL) get their muscles in file
    order, half in each panel.

    ``others`` (label → result) are drawn dashed in the same colours, e.g. a dataset variant.
    ``title`` (e.g. the posture and whether the JRF limits are on) heads the figure; with
    ``jrf_limits`` (a :class:`~carpus.optimization.JointReactionLimits`) a fourth panel
    shows the JRF angles α, β (deg) and the limits. Forces are drawn rounded to 1 µN
    (:data:`FORCE_RESOLUTION_N`) so that solver noise (~1e-10 N) does not draw as
    jagged lines; infeasible frames are red crosses, in the legend.
    """

    result: StaticOptimizationResult
    angle_deg: Any
    angle_label: str = "flexion (deg)"
    others: tuple[tuple[str, StaticOptimizationResult], ...] = ()
    title: str = ""
    jrf_limits: Any = None

    def plot(self, axes: Any = None) -> Figure:
        """Draw on three axes (angle, flexors, extensors) or a new figure; returns the figure."""
        import matplotlib.pyplot as plt

        r = self.result
        jrf_panel = self.jrf_limits is not None and bool(np.isfinite(r.jrf_angles).any())
        if axes is not None:
            jrf_panel = jrf_panel and len(axes) > 3
        n = 4 if jrf_panel else 3
        fig, axes = figure_and_axes(axes, n, 1, figsize=(7, 8 + 2 * (n - 3)), sharex=True,
                                    gridspec_kw={"height_ratios": [1, 2, 2, 1.5][:n]})
        axes[0].plot(r.t, self.angle_deg, color="k")
        axes[0].set_ylabel(self.angle_label)
        colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        names = r.muscle_names
        if any(n in FLEXORS for n in names):  # a wrist model: flexors above, extensors below
            top = [n in FLEXORS for n in names]
            titles = ("flexors", "extensors")
        else:  # another model: its muscles in file order, half in each panel
            top = [i < (len(names) + 1) // 2 for i in range(len(names))]
            titles = ("muscles", "muscles")
        for i, name in enumerate(names):
            ax = axes[1] if top[i] else axes[2]
            c = colours[i % len(colours)]
            ax.plot(r.t, _drawn(r.forces[:, i]), color=c, label=name)
            for other in (o for _, o in self.others):
                ax.plot(other.t, _drawn(other.forces[:, i]), color=c, ls="--", lw=1)
        bad = ~r.solved
        if bad.any():  # before the legends, so that they list the marker
            for ax in axes[1:3]:
                ax.plot(r.t[bad], np.zeros(bad.sum()), "rx", label="infeasible (no force set)")
        for ax, title in zip(axes[1:3], titles, strict=True):
            ax.set_ylabel(f"{title}: force (N)")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize="small", ncol=4, loc="upper left")
            ax.grid(alpha=0.3)
        heading = [self.title] if self.title else []
        if self.others:
            heading.append("solid: base model; dashed: " + "; ".join(lbl for lbl, _ in self.others))
        if heading:
            axes[0].set_title("\n".join(heading), fontsize="small")
        if jrf_panel:
            ax = axes[3]
            for k, (sym, lim) in enumerate((("α", self.jrf_limits.alpha), ("β", self.jrf_limits.beta))):
                c = colours[k]
                ax.plot(r.t, np.rad2deg(r.jrf_angles[:, k]), color=c, label=f"JRF {sym}")
                for v in lim:
                    if np.isfinite(v):
                        ax.axhline(np.rad2deg(v), color=c, ls=":", lw=1)
            ax.plot([], [], color="0.3", ls=":", lw=1, label="limits")
            ax.set_ylabel("JRF angle (deg)")
            ax.legend(fontsize="small", ncol=3, loc="upper left")
            ax.grid(alpha=0.3)
        axes[-1 if jrf_panel else 2].set_xlabel("time (s)")
        return fig
