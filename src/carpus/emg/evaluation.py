"""Evaluation of estimated torque: cycles, time normalisation, Pearson R, RMSE (spec 2.9).

Paper: cycles run from one torque minimum to the next; each cycle is
time-normalised with cubic splines ([DEFAULT] 101 samples); per trial the
measured and estimated cycle means are compared by Pearson R and RMSE; per
participant the trial values are averaged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline
from scipy.signal import find_peaks

from carpus.errors import CarpusError

__all__ = ["extract_cycles", "time_normalise", "cycle_average", "pearson_r", "rmse",
           "TrialEvaluation", "evaluate_trial", "participant_summary"]

FloatArray = NDArray[np.float64]


def extract_cycles(signal: ArrayLike, *, prominence: float = 0.3, min_samples: int = 5
                   ) -> list[tuple[int, int]]:
    """Cycles from minimum to minimum: ``[(start, stop), ...]`` sample indices (stop inclusive).

    Parameters
    ----------
    signal : (n_t,) e.g. measured torque.
    prominence : a minimum counts if its prominence exceeds this fraction of the
        signal's range [DEFAULT 0.3], which ignores noise ripples.
    min_samples : shortest accepted cycle.
    """
    x = np.asarray(signal, dtype=np.float64)
    if x.ndim != 1 or x.size < 3:
        raise CarpusError("extract_cycles: need a 1-D signal of at least 3 samples")
    span = float(np.ptp(x))
    if not span > 0:
        return []
    minima, _ = find_peaks(-x, prominence=prominence * span)
    return [(int(a), int(b)) for a, b in zip(minima[:-1], minima[1:], strict=True)
            if b - a >= min_samples]


def time_normalise(time: ArrayLike, values: ArrayLike, start: int, stop: int, n: int = 101
                   ) -> FloatArray:
    """Values of one cycle ``[start, stop]`` on ``n`` equally spaced points (cubic spline)."""
    t = np.asarray(time, dtype=np.float64)[start:stop + 1]
    v = np.asarray(values, dtype=np.float64)[start:stop + 1]
    if t.size < 4:
        raise CarpusError("time_normalise: a cycle needs at least 4 samples")
    return CubicSpline(t, v, axis=0)(np.linspace(t[0], t[-1], n))


def cycle_average(time: ArrayLike, values: ArrayLike, cycles: Sequence[tuple[int, int]],
                  n: int = 101) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(cycles (n_cycles, n, ...), mean (n, ...), SD (n, ...)) over the cycles."""
    if not cycles:
        raise CarpusError("cycle_average: no cycles")
    c = np.stack([time_normalise(time, values, a, b, n) for a, b in cycles])
    sd = c.std(axis=0, ddof=1) if len(cycles) > 1 else np.zeros(c.shape[1:])
    return c, c.mean(axis=0), sd


def pearson_r(a: ArrayLike, b: ArrayLike) -> float:
    """Pearson correlation coefficient (NaN if either signal is constant)."""
    x = np.asarray(a, dtype=np.float64).ravel()
    y = np.asarray(b, dtype=np.float64).ravel()
    x = x - x.mean()
    y = y - y.mean()
    den = float(np.sqrt((x @ x) * (y @ y)))
    return float(x @ y) / den if den > 0 else float("nan")


def rmse(a: ArrayLike, b: ArrayLike) -> float:
    """Root mean square error."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    return float(np.sqrt(np.mean(d * d)))


@dataclass(frozen=True, slots=True, kw_only=True)
class TrialEvaluation:
    """Cycle-average comparison of one trial.

    Attributes
    ----------
    name : trial.   n_cycles : cycles found in the measured torque.
    r, rmse : Pearson R (1) and RMSE (N m) between the cycle means (the paper's
        measures); NaN with fewer than 1 cycle.
    r_raw, rmse_raw : the same on the whole time series.
    measured_mean, measured_sd, estimated_mean, estimated_sd : (101,) N m.
    cycles : (start, stop) indices.
    """

    name: str
    n_cycles: int
    r: float
    rmse: float
    r_raw: float
    rmse_raw: float
    measured_mean: FloatArray
    measured_sd: FloatArray
    estimated_mean: FloatArray
    estimated_sd: FloatArray
    cycles: tuple[tuple[int, int], ...]

    def to_dict(self) -> dict:
        """JSON-ready summary (no arrays)."""
        return {"trial": self.name, "n_cycles": self.n_cycles, "r": self.r, "rmse_Nm": self.rmse,
                "r_time_series": self.r_raw, "rmse_time_series_Nm": self.rmse_raw}


def evaluate_trial(time: ArrayLike, measured: ArrayLike, estimated: ArrayLike, *,
                   name: str = "", n: int = 101, prominence: float = 0.3) -> TrialEvaluation:
    """Cycles of the measured torque applied to both signals; R and RMSE of the means."""
    t = np.asarray(time, dtype=np.float64)
    m = np.asarray(measured, dtype=np.float64)
    e = np.asarray(estimated, dtype=np.float64)
    if not (t.shape == m.shape == e.shape):
        raise CarpusError(f"evaluate_trial: shapes differ: {t.shape}, {m.shape}, {e.shape}")
    cycles = extract_cycles(m, prominence=prominence)
    if cycles:
        _, mm, ms = cycle_average(t, m, cycles, n)
        _, em, es = cycle_average(t, e, cycles, n)
        r, err = pearson_r(mm, em), rmse(mm, em)
    else:
        mm = ms = em = es = np.full(n, np.nan)
        r = err = float("nan")
    return TrialEvaluation(name=name, n_cycles=len(cycles), r=r, rmse=err, r_raw=pearson_r(m, e),
                           rmse_raw=rmse(m, e), measured_mean=mm, measured_sd=ms,
                           estimated_mean=em, estimated_sd=es, cycles=tuple(cycles))


def participant_summary(evaluations: Sequence[TrialEvaluation]) -> dict:
    """Mean and SD of R and RMSE over trials (trials without cycles are skipped)."""
    ok = [e for e in evaluations if e.n_cycles > 0]
    if not ok:
        return {"n_trials": 0}
    r = np.array([e.r for e in ok])
    er = np.array([e.rmse for e in ok])
    return {"n_trials": len(ok), "r_mean": float(r.mean()), "r_sd": float(r.std()),
            "rmse_mean_Nm": float(er.mean()), "rmse_sd_Nm": float(er.std())}
