"""Moment-arm and excursion curves of a coordinate sweep."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from carpus.geometry.sweep import CoordinateSweep
from carpus.plot._axes import figure_and_axes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["MomentArmDisplay"]


@dataclass(frozen=True, slots=True)
class MomentArmDisplay:
    """Excursion (mm) and moment arm (mm) against the swept angle (deg), per muscle."""

    sweep: CoordinateSweep

    def plot(self, axes: Any = None) -> Figure:
        """Draw on two axes (excursion, moment arm), or on a new figure; returns the figure."""
        fig, axes = figure_and_axes(axes, 1, 2, figsize=(10, 4))
        s = self.sweep
        j = s.coordinate_names.index(s.coordinate)
        rotational = s.coordinate_rotational[j]
        angle = np.rad2deg(s.values) if rotational else s.values
        for i, name in enumerate(s.muscle_names):
            axes[0].plot(angle, s.excursion[:, i] * 1e3, label=name)
            axes[1].plot(angle, s.moment_arms[:, i, j] * 1e3, label=name)
        axes[0].set_ylabel("excursion (mm)")
        axes[1].set_ylabel(f"moment arm about {s.coordinate} ({'mm' if rotational else 'mm/m'})")
        for ax in axes:
            ax.set_xlabel(f"{s.coordinate} ({'deg' if rotational else 'm'})")
            ax.axhline(0.0, color="0.7", lw=0.8)
            ax.grid(alpha=0.3)
        axes[1].legend(fontsize="small", ncol=2)
        fig.suptitle(f"{s.model_name}: {s.coordinate} sweep")
        return fig
