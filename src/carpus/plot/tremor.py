"""Figures of a tremor simulation in the layout of Yao 2012 Figs. 3 and 4."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from carpus.errors import CarpusError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["TremorDisplay"]

_LABELS = {"flexion": "flexion-extension", "deviation": "radial-ulnar deviation",
           "pro_sup": "pronation-supination"}


@dataclass(frozen=True, slots=True)
class TremorDisplay:
    """Pulse widths and angles (Fig. 3), angular accelerations (Fig. 4), in degrees.

    ``trajectory`` is a single-run :class:`~carpus.dynamics.tremor.TremorTrajectory`.
    """

    trajectory: Any

    def __post_init__(self) -> None:
        if np.ndim(self.trajectory.angles) != 2:
            raise CarpusError("TremorDisplay: pass a single run (trajectory.member(i))")

    def plot_angles(self, axes: Any = None) -> Figure:
        """PW (us) of the stimulated muscles above the three angles (deg) against time."""
        import matplotlib.pyplot as plt

        tr = self.trajectory
        if axes is None:
            fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True, constrained_layout=True)
        else:
            fig = axes[0].figure
        for i, name in enumerate(tr.muscle_names):
            if np.any(tr.pulse_width[:, i] > 0):
                axes[0].plot(tr.time, tr.pulse_width[:, i] * 1e6, label=name)
        axes[0].set_ylabel("PW (us)")
        axes[0].legend(loc="upper right")
        for j, name in enumerate(tr.coordinate_names):
            axes[1].plot(tr.time, np.rad2deg(tr.angles[:, j]), label=_LABELS.get(name, name))
        axes[1].set_ylabel("angle (deg)")
        axes[1].set_xlabel("time (s)")
        axes[1].legend(loc="upper right")
        return fig

    def plot_acceleration(self, ax: Any = None) -> Figure:
        """Angular accelerations (deg/s^2) against time."""
        import matplotlib.pyplot as plt

        tr = self.trajectory
        if ax is None:
            fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
        else:
            fig = ax.figure
        for j, name in enumerate(tr.coordinate_names):
            ax.plot(tr.time, np.rad2deg(tr.accelerations[:, j]), label=_LABELS.get(name, name),
                    lw=0.8)
        ax.set_ylabel("angular acceleration (deg/s$^2$)")
        ax.set_xlabel("time (s)")
        ax.legend(loc="upper right")
        return fig
