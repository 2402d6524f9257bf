"""Figures of a tremor simulation in the layout of Yao 2012 Figs. 3 and 4."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from carpus.errors import CarpusError
from carpus.plot._axes import figure_and_axes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["TremorDisplay"]

_LABELS = {"flexion": "flexion-extension", "deviation": "radial-ulnar deviation",
           "pro_sup": "pronation-supination"}
#: s after the start left out of the acceleration axis limits: the step onset of the first
#: pulse gives a spike there that would otherwise set the scale (the trace is still drawn).
ONSET_S = 0.05


def _legend_outside(ax: Any) -> None:
    """The legend beside the axes (right), never over the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")


@dataclass(frozen=True, slots=True)
class TremorDisplay:
    """Pulse widths and angles (Fig. 3), angular accelerations (Fig. 4), in degrees.

    ``trajectory`` is a single-run :class:`~carpus.dynamics.tremor.TremorResult`.
    Legends sit beside the axes; the acceleration axis is scaled to the samples after
    the first :data:`ONSET_S` s (the onset spike is clipped, and the title says so).
    """

    trajectory: Any

    def __post_init__(self) -> None:
        if np.ndim(self.trajectory.angles) != 2:
            raise CarpusError("TremorDisplay: pass a single run (trajectory.member(i))")

    def plot_angles(self, axes: Any = None) -> Figure:
        """PW (µs) of the stimulated muscles above the three angles (deg) against time."""
        tr = self.trajectory
        fig, axes = figure_and_axes(axes, 2, 1, figsize=(8.5, 6), sharex=True)
        for i, name in enumerate(tr.muscle_names):
            if np.any(tr.pulse_width[:, i] > 0):
                axes[0].plot(tr.time, tr.pulse_width[:, i] * 1e6, label=name)
        axes[0].set_ylabel("PW (µs)")
        _legend_outside(axes[0])
        for j, name in enumerate(tr.coordinate_names):
            axes[1].plot(tr.time, np.rad2deg(tr.angles[:, j]), label=_LABELS.get(name, name))
        axes[1].set_ylabel("angle (deg)")
        axes[1].set_xlabel("time (s)")
        _legend_outside(axes[1])
        return fig

    def plot_acceleration(self, ax: Any = None) -> Figure:
        """Angular accelerations (deg/s^2) against time."""
        tr = self.trajectory
        fig, ax = figure_and_axes(ax, figsize=(8.5, 3.5))
        acc = np.rad2deg(np.asarray(tr.accelerations, dtype=np.float64))
        for j, name in enumerate(tr.coordinate_names):
            ax.plot(tr.time, acc[:, j], label=_LABELS.get(name, name), lw=0.8)
        later = acc[np.asarray(tr.time) >= tr.time[0] + ONSET_S]
        later = later[np.isfinite(later)]
        if later.size:
            lo, hi = float(later.min()), float(later.max())
            pad = 0.05 * (hi - lo) or 1.0
            ax.set_ylim(lo - pad, hi + pad)
            if np.nanmax(np.abs(acc)) > max(abs(lo), abs(hi)) + pad:
                ax.set_title(f"axis scaled after the first {ONSET_S * 1e3:.0f} ms "
                             "(the stimulation-onset spike is clipped)", fontsize="small")
        ax.set_ylabel("angular acceleration (deg/s$^2$)")
        ax.set_xlabel("time (s)")
        _legend_outside(ax)
        return fig
