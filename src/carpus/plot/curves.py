"""Normalised muscle curves of one or more families, side by side."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from carpus.muscles import CurveSet
from carpus.plot._axes import figure_and_axes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["CurveDisplay", "curve_samples"]


def curve_samples(curves: CurveSet, n: int = 201) -> dict[str, np.ndarray]:
    """Sampled curves: normalised fibre length 0.4–1.8, velocity −1…1, tendon strain 0–0.06."""
    length = np.linspace(0.4, 1.8, n)
    velocity = np.linspace(-1.0, 1.0, n)
    strain = np.linspace(0.0, 0.06, n)
    return {
        "normalized_fiber_length": length,
        "active_force_length": curves.active_force_length.value(length),
        "passive_force_length": curves.passive_force_length.value(length),
        "normalized_fiber_velocity": velocity,
        "force_velocity": curves.force_velocity.value(velocity),
        "tendon_strain": strain,
        "tendon_force_strain": curves.tendon_force_strain.value(strain),
    }


@dataclass(frozen=True, slots=True)
class CurveDisplay:
    """Force-length (active, passive), force-velocity and tendon curves of each family."""

    families: tuple[CurveSet, ...]

    def plot(self, axes: Any = None) -> Figure:
        """Draw on three axes or a new figure; returns the figure."""
        fig, axes = figure_and_axes(axes, 1, 3, figsize=(12, 3.8))
        for cs in self.families:
            s = curve_samples(cs)
            line = axes[0].plot(s["normalized_fiber_length"], s["active_force_length"], label=cs.family)[0]
            axes[0].plot(s["normalized_fiber_length"], s["passive_force_length"], ls="--", color=line.get_color())
            axes[1].plot(s["normalized_fiber_velocity"], s["force_velocity"], color=line.get_color())
            axes[2].plot(s["tendon_strain"], s["tendon_force_strain"], color=line.get_color())
        axes[0].set(xlabel="fibre length / l_opt", ylabel="force / F_max", title="force-length (dashed: passive)")
        axes[1].set(xlabel="fibre velocity / v_max (+ lengthening)", title="force-velocity")
        axes[2].set(xlabel="tendon strain", title="tendon force-strain")
        axes[0].legend(fontsize="small")
        for ax in axes:
            ax.grid(alpha=0.3)
        return fig
