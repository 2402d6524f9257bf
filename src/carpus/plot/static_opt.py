"""Muscle forces over the task, laid out like Monsabert 2018 Figs. 6-7."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from carpus.optimization.static import StaticOptimizationResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["StaticOptimizationDisplay"]

FLEXORS = ("FCU", "FCR", "PL", "APL")


@dataclass(frozen=True, slots=True)
class StaticOptimizationDisplay:
    """Top: the joint angle; then flexor and extensor forces (N) against time (s).

    Models without the wrist's flexors (FCU, FCR, PL, APL) get their muscles in file
    order, half in each panel.

    ``others`` (label → result) are drawn dashed in the same colours, e.g. a dataset variant.
    """

    result: StaticOptimizationResult
    angle_deg: Any
    angle_label: str = "flexion (deg)"
    others: tuple[tuple[str, StaticOptimizationResult], ...] = ()

    def plot(self, axes: Any = None) -> Figure:
        """Draw on three axes (angle, flexors, extensors) or a new figure; returns the figure."""
        import matplotlib.pyplot as plt

        if axes is None:
            fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True, constrained_layout=True,
                                     gridspec_kw={"height_ratios": [1, 2, 2]})
        else:
            fig = axes[0].figure
        r = self.result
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
            ax.plot(r.t, r.forces[:, i], color=c, label=name)
            for other in (o for _, o in self.others):
                ax.plot(other.t, other.forces[:, i], color=c, ls="--", lw=1)
        for ax, title in zip(axes[1:], titles, strict=True):
            ax.set_ylabel(f"{title}: force (N)")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize="small", ncol=4, loc="upper left")
            ax.grid(alpha=0.3)
        if self.others:
            axes[0].set_title("solid: base model; dashed: " + "; ".join(lbl for lbl, _ in self.others),
                              fontsize="small")
        axes[2].set_xlabel("time (s)")
        bad = ~r.solved
        if bad.any():
            for ax in axes[1:]:
                ax.plot(r.t[bad], np.zeros(bad.sum()), "rx", label="infeasible")
        return fig
