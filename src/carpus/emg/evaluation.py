"""Evaluation of estimated torque: cycles, time normalisation, Pearson R, RMSE (spec 2.9).

Paper: cycles run from one torque minimum to the next; each cycle is
time-normalised with cubic splines ([DEFAULT] 101 samples); per trial the
measured and estimated cycle means are compared by Pearson R and RMSE; per
participant the trial values are averaged.

No silent NaN: a trial whose measured torque holds no complete cycle (fewer than two
prominent minima) is *excluded*, with its reason in :attr:`TrialEvaluationResult.reason`;
its cycle scores are NaN in the record and ``null`` with a ``"r_status"`` reason in
:meth:`TrialEvaluationResult.to_dict`. :func:`participant_summary` averages the held-out
trials only (the paper's validation: calibration trials are not scored) unless asked,
and lists the trials it left out and why.

Departures: the paper averages over its participants' held-out trials and gives no rule
for a trial without a cycle; excluding it (rather than scoring the raw series) is
carpus's choice [DEFAULT].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline
from scipy.signal import find_peaks

from carpus._deprecated import renamed
from carpus.errors import CarpusError
from carpus.status import StatusCode, StatusMixin

__all__ = ["extract_cycles", "time_normalise", "cycle_average", "pearson_r", "rmse",
           "TrialEvaluationResult", "evaluate_trial", "participant_summary"]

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
class TrialEvaluationResult(StatusMixin):
    """Cycle-average comparison of one trial.

    Attributes
    ----------
    name : trial.   n_cycles : cycles found in the measured torque.
    r, rmse : Pearson R (1) and RMSE (N m) between the cycle means (the paper's
        measures); NaN when the trial is excluded (no complete cycle).
    r_raw, rmse_raw : the same on the whole time series.
    measured_mean, measured_sd, estimated_mean, estimated_sd : (101,) N m.
    cycles : (start, stop) indices.
    reason : why the trial is excluded from cycle scores; "" when it is scored.
    status : int (:mod:`carpus.status`): 0 scored;
        :attr:`~carpus.status.StatusCode.EXCLUDED` without a complete cycle;
        :attr:`~carpus.status.StatusCode.NOT_FINITE` when R is not computed (a cycle-mean
        signal is constant). message : "ok" or why; ok : status 0.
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
    reason: str = ""

    def __post_init__(self) -> None:
        if self.n_cycles != len(self.cycles):
            raise CarpusError(f"TrialEvaluationResult {self.name!r}: n_cycles={self.n_cycles} but "
                              f"{len(self.cycles)} cycles given")
        if self.n_cycles == 0 and not self.reason:
            raise CarpusError(f"TrialEvaluationResult {self.name!r}: a trial without cycles "
                              "needs a reason (field 'reason')")

    @property
    def excluded(self) -> bool:
        """True when the trial has no cycle scores (see :attr:`reason`)."""
        return self.n_cycles == 0

    @property
    def status(self) -> int:
        """0 scored, EXCLUDED (no complete cycle) or NOT_FINITE (R not computed)."""
        if self.excluded:
            return int(StatusCode.EXCLUDED)
        return int(StatusCode.OK) if np.isfinite(self.r) else int(StatusCode.NOT_FINITE)

    @property
    def message(self) -> str:
        """"ok", or why the trial has no cycle scores."""
        code = self.status
        if code == StatusCode.EXCLUDED:
            return f"excluded: {self.reason}"
        if code == StatusCode.NOT_FINITE:
            return "R not computed: a cycle-mean signal is constant"
        return "ok"

    def to_dict(self) -> dict:
        """JSON-ready summary (no arrays): NaN scores are None with a ``*_status`` reason."""
        d: dict = {"trial": self.name, "status": "excluded" if self.excluded else "scored",
                   "n_cycles": self.n_cycles}
        if self.excluded:
            d["reason"] = self.reason
        for key, value in (("r", self.r), ("rmse_Nm", self.rmse),
                           ("r_time_series", self.r_raw), ("rmse_time_series_Nm", self.rmse_raw)):
            finite = bool(np.isfinite(value))
            d[key] = float(value) if finite else None
            if not finite:
                d[f"{key}_status"] = (self.reason if self.excluded and key in ("r", "rmse_Nm")
                                      else "not computed: a signal is constant")
        return d


def evaluate_trial(time: ArrayLike, measured: ArrayLike, estimated: ArrayLike, *,
                   name: str = "", n: int = 101, prominence: float = 0.3) -> TrialEvaluationResult:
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
        reason = ""
    else:
        mm = ms = em = es = np.full(n, np.nan)
        r = err = float("nan")
        n_min = len(find_peaks(-m, prominence=prominence * float(np.ptp(m)))[0]) if np.ptp(m) > 0 else 0
        reason = (f"no complete cycle: the measured torque has {n_min} prominent minim"
                  f"{'um' if n_min == 1 else 'a'} (a cycle runs from one minimum to the next; "
                  f"prominence {prominence} of the range, at least 5 samples)")
    return TrialEvaluationResult(name=name, n_cycles=len(cycles), r=r, rmse=err,
                                 r_raw=pearson_r(m, e), rmse_raw=rmse(m, e), measured_mean=mm,
                                 measured_sd=ms, estimated_mean=em, estimated_sd=es,
                                 cycles=tuple(cycles), reason=reason)


def participant_summary(evaluations: Sequence[TrialEvaluationResult], *,
                        calibration_trials: Sequence[str] = (),
                        include_calibration: bool = False) -> dict:
    """Mean and SD (population, ddof 0) of R and RMSE over the scored held-out trials.

    Parameters
    ----------
    evaluations : the trials' evaluations.
    calibration_trials : names of the trials the model was calibrated on; they are left
        out of the means (the paper scores held-out trials) unless ``include_calibration``.
    include_calibration : average the calibration trials too.

    Returns
    -------
    dict
        ``n_trials`` and ``trials`` (the names averaged), ``r_mean``, ``r_sd``,
        ``rmse_mean_Nm``, ``rmse_sd_Nm`` (None with an ``r_mean_status`` etc. reason
        when no trial is left) and ``left_out``: ``{trial: reason}``.
    """
    cal = set(calibration_trials)
    left_out: dict[str, str] = {}
    ok = []
    for e in evaluations:
        if e.excluded:
            left_out[e.name] = e.reason
        elif e.name in cal and not include_calibration:
            left_out[e.name] = "calibration trial (not held out; include_calibration=False)"
        elif not np.isfinite(e.r):
            left_out[e.name] = "R not computed: a cycle-mean signal is constant"
        else:
            ok.append(e)
    out: dict = {"n_trials": len(ok), "trials": [e.name for e in ok],
                 "include_calibration": bool(include_calibration)}
    if not ok:
        why = "no held-out trial with a complete cycle" if not include_calibration \
            else "no trial with a complete cycle"
        for k in ("r_mean", "r_sd", "rmse_mean_Nm", "rmse_sd_Nm"):
            out[k] = None
            out[f"{k}_status"] = why
    else:
        r = np.array([e.r for e in ok])
        er = np.array([e.rmse for e in ok])
        out.update({"r_mean": float(r.mean()), "r_sd": float(r.std()),
                    "rmse_mean_Nm": float(er.mean()), "rmse_sd_Nm": float(er.std())})
    out["left_out"] = left_out
    return out


#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"TrialEvaluation": "TrialEvaluationResult"})
