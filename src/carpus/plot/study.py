"""Figures of a study: output histograms and tornado plots of sensitivity indices."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from carpus.errors import CarpusError
from carpus.plot._axes import figure_and_axes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["StudyDisplay"]


@dataclass(frozen=True, slots=True)
class StudyDisplay:
    """Figures of a :class:`carpus.study.analysis.StudyReport` (computed once, drawn on demand)."""

    report: Any

    def plot_histograms(self, outputs: Any = None, bins: int = 30) -> Figure:
        """One histogram per output (finite values), with the 5/50/95 % quantiles marked."""
        import matplotlib.pyplot as plt

        names = list(outputs or self.report.outputs)
        if not names:
            raise CarpusError("StudyDisplay: no output to plot")
        cols = min(3, len(names))
        rows = math.ceil(len(names) / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3 * rows), squeeze=False,
                                 constrained_layout=True)
        for ax, name in zip(axes.flat, names, strict=False):
            v = np.asarray(self.report.values[name], dtype=np.float64)
            v = v[np.isfinite(v)]
            if v.size:
                ax.hist(v, bins=bins if np.ptp(v) > 0 else 1, color="tab:blue", alpha=0.8)
                for q in np.quantile(v, [0.05, 0.5, 0.95]):
                    ax.axvline(q, color="k", lw=0.8, ls="--")
            ax.set_title(name, fontsize=9)
            ax.set_ylabel("samples")
        for ax in list(axes.flat)[len(names):]:
            ax.set_visible(False)
        fig.suptitle(f"{self.report.name}: {self.report.n_samples} samples")
        return fig

    def plot_tornado(self, output: str, ax: Any = None) -> Figure:
        """Sensitivity of ``output`` to each parameter, largest first.

        Sobol' studies show first-order and total indices; other designs the PRCC.
        """
        if output not in self.report.sensitivity:
            raise CarpusError(f"StudyDisplay: unknown output {output!r}; available: "
                              f"{', '.join(self.report.outputs)}")
        s = self.report.sensitivity[output]
        params = list(self.report.parameters)
        key = "total" if "total" in s else "prcc"
        main = np.nan_to_num(np.asarray(s[key], dtype=np.float64))
        order = np.argsort(np.abs(main))
        fig, ax = figure_and_axes(ax, figsize=(6, 0.45 * len(params) + 1.5))
        y = np.arange(len(params))
        if key == "total":
            first = np.nan_to_num(np.asarray(s["first"], dtype=np.float64))
            ax.barh(y, main[order], color="tab:orange", label="total S_T")
            ax.barh(y, first[order], height=0.5, color="tab:blue", label="first-order S_1")
            ax.set_xlabel("Sobol' index")
            ax.legend(loc="lower right")
        else:
            ax.barh(y, main[order], color=np.where(main[order] >= 0, "tab:red", "tab:blue"))
            ax.axvline(0.0, color="k", lw=0.8)
            ax.set_xlim(-1, 1)
            ax.set_xlabel("partial rank correlation (PRCC)")
        ax.set_yticks(y, [params[i] for i in order])
        ax.set_title(output, fontsize=10)
        return fig
