"""Figures of the EMG-driven pipeline: transformations, cycle-average torque, stiffness."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from carpus.plot._axes import figure_and_axes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from carpus.emg.evaluation import TrialEvaluationResult
    from carpus.emg.forward import ForwardResult

__all__ = ["PipelineDisplay", "CycleTorqueDisplay", "StiffnessDisplay"]


@dataclass(frozen=True, slots=True)
class PipelineDisplay:
    """Excitation → activation → force → torque over time (paper Figs. 5–7)."""

    result: ForwardResult
    measured: Any = None
    title: str = ""

    def plot(self, axes: Any = None) -> Figure:
        """Four stacked axes (or the given ones); returns the figure."""
        fig, axes = figure_and_axes(axes, 4, 1, figsize=(8, 9), sharex=True)
        r = self.result
        for i, m in enumerate(r.muscles):
            axes[0].plot(r.time, r.excitation[:, i], label=m)
            axes[1].plot(r.time, r.activation[:, i], label=m)
            axes[2].plot(r.time, r.force[:, i], label=m)
        axes[3].plot(r.time, r.torque, label="estimated", color="m")
        if self.measured is not None:
            axes[3].plot(r.time, self.measured, label="measured", color="b", lw=0.8)
        for ax, lab in zip(axes, ("excitation", "activation", "MTU force (N)", "torque (N m)"),
                           strict=True):
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize="small", ncol=3)
        axes[3].legend(fontsize="small")
        axes[3].set_xlabel("time (s)")
        fig.suptitle(self.title)
        return fig


@dataclass(frozen=True, slots=True)
class CycleTorqueDisplay:
    """Cycle-average measured and estimated torque ± SD (paper Figs. 8–9).

    The measured mean is drawn on top (solid, blue) of the estimate (dashed, magenta);
    the bands are ± 1 SD over the trial's cycles. A trial without a complete cycle has
    nothing to draw: :meth:`plot` raises :class:`carpus.errors.CarpusError` with the
    trial's exclusion reason rather than drawing an empty figure.
    """

    evaluation: TrialEvaluationResult

    def plot(self, ax: Any = None) -> Figure:
        """One axis; returns the figure."""
        from carpus.errors import CarpusError

        if self.evaluation.n_cycles == 0:
            raise CarpusError(f"trial {self.evaluation.name!r} has no cycle figure: "
                              f"{self.evaluation.reason}")
        fig, ax = figure_and_axes(ax, figsize=(6, 4))
        e = self.evaluation
        x = np.linspace(0, 100, e.measured_mean.size)
        for mean, sd, col, lab, ls, z in (
                (e.estimated_mean, e.estimated_sd, "m", "estimated", "--", 2),
                (e.measured_mean, e.measured_sd, "b", "measured", "-", 3)):
            ax.plot(x, mean, color=col, label=f"{lab} (mean)", ls=ls, lw=1.6, zorder=z)
            ax.fill_between(x, mean - sd, mean + sd, color=col, alpha=0.15, lw=0,
                            label=f"{lab} ± 1 SD over cycles", zorder=z - 1)
        ax.set_xlabel("cycle (%)")
        ax.set_ylabel("flexion torque (N m)")
        ax.set_title(f"{e.name}: R {e.r:.3f}, RMSE {e.rmse:.3f} N m, {e.n_cycles} cycles")
        ax.legend(fontsize="small")
        ax.grid(alpha=0.3)
        return fig


@dataclass(frozen=True, slots=True)
class StiffnessDisplay:
    """Joint stiffness (N m/rad) against time and MTU stiffness (N/m)."""

    result: ForwardResult

    def plot(self, axes: Any = None) -> Figure:
        """Two axes; returns the figure."""
        fig, axes = figure_and_axes(axes, 2, 1, figsize=(8, 5), sharex=True)
        r = self.result
        if r.joint_stiffness is not None:
            axes[0].plot(r.time, r.joint_stiffness, color="k")
        axes[0].set_ylabel("joint stiffness (N m/rad)")
        if r.mtu_stiffness is not None:
            for i, m in enumerate(r.muscles):
                axes[1].plot(r.time, r.mtu_stiffness[:, i], label=m)
        axes[1].set_ylabel("MTU stiffness (N/m)")
        axes[1].set_xlabel("time (s)")
        axes[1].legend(fontsize="small", ncol=3)
        for ax in axes:
            ax.grid(alpha=0.3)
        return fig
