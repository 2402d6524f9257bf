"""Figures of a forward simulation: coordinates (degrees) and activations against time."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from carpus.errors import CarpusError
from carpus.plot._axes import figure_and_axes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["SimulationDisplay"]


@dataclass(frozen=True, slots=True)
class SimulationDisplay:
    """Display of one member of a :class:`carpus.SimulationResult`.

    ``coordinates`` names the coordinates to draw (default: those that move);
    ``rotational`` (n_dof,) says which are angles (drawn in degrees).
    """

    simulation: Any
    rotational: Any
    member: int = 0
    coordinates: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not 0 <= self.member < self.simulation.n_members:
            raise CarpusError(f"SimulationDisplay: member {self.member} is not in 0.."
                              f"{self.simulation.n_members - 1}")

    def _moving(self) -> list[int]:
        names = self.simulation.coordinate_names
        if self.coordinates:
            return [names.index(c) for c in self.coordinates]
        q = self.simulation.q[self.member]
        return [j for j in range(q.shape[1]) if np.nanmax(q[:, j]) - np.nanmin(q[:, j]) > 0]

    def plot_angles(self, axes: Any = None) -> Figure:
        """Coordinates (deg, or m for sliders) above the activations, against time (s)."""
        sim = self.simulation
        fig, axes = figure_and_axes(axes, 2, 1, figsize=(7, 6), sharex=True)
        rot = np.asarray(self.rotational, bool)
        for j in self._moving():
            q = sim.q[self.member, :, j]
            axes[0].plot(sim.t, np.rad2deg(q) if rot[j] else q, label=sim.coordinate_names[j])
        axes[0].set_ylabel("coordinate (deg)")
        axes[0].legend(loc="best", fontsize="small")
        for i, name in enumerate(sim.muscle_names):
            axes[1].plot(sim.t, sim.activation[self.member, :, i], label=name)
        axes[1].set_ylabel("activation")
        axes[1].set_xlabel("time (s)")
        if sim.muscle_names:
            axes[1].legend(loc="best", fontsize="x-small", ncol=2)
        return fig
