"""Figures of an HD-EMG decomposition: discharge raster and MUAP grids."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from carpus.plot._axes import figure_and_axes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from carpus.emg.hdemg.decompose import DecompositionResult, MotorUnit
    from carpus.emg.hdemg.layout import GridLayout

__all__ = ["RasterDisplay", "MUAPDisplay"]


@dataclass(frozen=True, slots=True)
class RasterDisplay:
    """Discharge raster of every unit (one row per unit, grids stacked), with SIL."""

    decomposition: DecompositionResult
    title: str = ""

    def plot(self, ax: Any = None) -> Figure:
        """One axis; returns the figure."""
        import matplotlib.pyplot as plt

        d = self.decomposition
        fig, ax = figure_and_axes(ax, figsize=(9, 1.5 + 0.25 * max(d.n_units, 4)))
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for i, u in enumerate(d.units):
            c = colors[d.grids.index(u.grid) % len(colors)]
            ax.vlines(u.times, i + 0.6, i + 1.4, color=c, lw=0.6)
        labels, seen = [], dict.fromkeys(d.grids, 0)
        for u in d.units:
            labels.append(f"{u.grid} {seen[u.grid]} (SIL {u.sil:.2f})")
            seen[u.grid] += 1
        if d.n_units <= 40:
            ax.set_yticks(np.arange(1, d.n_units + 1), labels)
        ax.set_xlim(d.t0, d.t0 + d.n_samples / d.sample_rate)
        ax.set_ylim(0.4, max(d.n_units, 1) + 0.6)
        ax.set_xlabel("time (s)")
        ax.set_title(self.title or f"{d.n_units} motor units"
                     + ("" if d.n_units else " (none found)"))
        return fig


@dataclass(frozen=True, slots=True)
class MUAPDisplay:
    """Spike-triggered MUAP of one unit drawn at each electrode's grid position, with
    amplitude (µV) and time (ms) scale bars; the title wraps onto two lines."""

    unit: MotorUnit
    layout: GridLayout
    sample_rate: float

    def plot(self, ax: Any = None) -> Figure:
        """One axis; returns the figure."""
        fig, ax = figure_and_axes(ax, figsize=(4, 8))
        h = self.unit.muap
        peak = float(np.max(np.abs(h))) or 1.0
        L = h.shape[0]
        x = np.linspace(-0.4, 0.4, L)
        for ch, (r, c) in enumerate(self.layout.electrodes):
            ax.plot(c + x, r - 0.45 * h[:, ch] / peak, color="k", lw=0.6)
        # scale bars beside the last column: 0.45 row = the peak amplitude, 0.8 column =
        # the window's duration
        bx, by = self.layout.n_cols - 0.3, -0.9
        ax.plot([bx, bx], [by, by + 0.45], color="C3", lw=2, clip_on=False)
        ax.text(bx + 0.08, by + 0.22, f"{peak * 1e6:.0f} µV", color="C3", va="center", fontsize="small")
        ax.plot([bx - 0.8, bx], [by, by], color="C3", lw=2, clip_on=False)
        ax.text(bx - 0.4, by - 0.12, f"{L / self.sample_rate * 1e3:.0f} ms", color="C3", ha="center",
                va="bottom", fontsize="small")
        ax.set_xlim(-0.6, self.layout.n_cols + 0.4)
        ax.set_ylim(-1.2, self.layout.n_rows - 0.4)
        ax.invert_yaxis()
        ax.set_xticks(range(self.layout.n_cols))
        ax.set_yticks(range(self.layout.n_rows))
        ax.set_xlabel("column")
        ax.set_ylabel("row (along the fibres)")
        ax.set_title(f"{self.unit.grid}: MUAP\npeak {peak * 1e6:.1f} µV, "
                     f"{L / self.sample_rate * 1e3:.0f}-ms windows", fontsize="medium")
        return fig
