"""Compare muscle forces between two static-optimisation results (Monsabert 2018 Figs. 6-7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from carpus._types import FloatArray
from carpus.errors import CarpusError
from carpus.optimization.static import StaticOptimizationResult

__all__ = ["ForceComparison", "compare_forces"]


@dataclass(frozen=True, slots=True, kw_only=True)
class ForceComparison:
    """Variant minus base, per muscle.

    Attributes
    ----------
    t : (n,) s
    difference : (n, n_mus) N, variant − base.
    relative_to_peak : (n, n_mus) %, difference / base peak force × 100.
    at_base_peak : (n_mus,) N, difference at the time of each muscle's base peak.
    at_base_peak_percent : (n_mus,) %, relative to the base peak.
    largest : (muscle, time s, difference N, percent of that muscle's base peak).
    """

    muscle_names: tuple[str, ...]
    t: FloatArray
    difference: FloatArray
    relative_to_peak: FloatArray
    at_base_peak: FloatArray
    at_base_peak_percent: FloatArray
    largest: tuple[str, float, float, float]

    def table(self) -> list[dict[str, object]]:
        """One row per muscle for CSV/JSON output."""
        rows = []
        for i, m in enumerate(self.muscle_names):
            k = int(np.nanargmax(np.abs(self.difference[:, i])))
            rows.append({
                "muscle": m,
                "difference_at_base_peak_N": float(self.at_base_peak[i]),
                "difference_at_base_peak_percent": float(self.at_base_peak_percent[i]),
                "largest_difference_N": float(self.difference[k, i]),
                "largest_difference_time_s": float(self.t[k]),
                "largest_difference_percent_of_peak": float(self.relative_to_peak[k, i]),
            })
        return rows


def compare_forces(base: StaticOptimizationResult, variant: StaticOptimizationResult) -> ForceComparison:
    """Per-muscle force differences over time and at peaks (frames not solved in either are NaN)."""
    if base.muscle_names != variant.muscle_names or not np.array_equal(base.t, variant.t):
        raise CarpusError("compare_forces: results must share muscles and time samples")
    diff = variant.forces - base.forces
    peak_k = np.nanargmax(np.where(np.isnan(base.forces), -np.inf, base.forces), axis=0)
    peak = base.forces[peak_k, np.arange(len(base.muscle_names))]
    safe = np.where(peak > 0, peak, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = 100.0 * diff / safe
    at_peak = diff[peak_k, np.arange(len(base.muscle_names))]
    absd = np.where(np.isnan(diff), -np.inf, np.abs(diff))
    k, i = np.unravel_index(int(np.argmax(absd)), diff.shape)
    return ForceComparison(
        muscle_names=base.muscle_names,
        t=base.t,
        difference=diff,
        relative_to_peak=rel,
        at_base_peak=at_peak,
        at_base_peak_percent=100.0 * at_peak / safe,
        largest=(base.muscle_names[i], float(base.t[k]), float(diff[k, i]), float(rel[k, i])),
    )
