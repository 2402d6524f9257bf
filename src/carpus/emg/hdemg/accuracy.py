"""Accuracy against ground truth: rate of agreement, sensitivity, precision, matching.

A decomposition reports each unit's discharges at a constant, unit-specific delay
from the true firing instants (where the extended source locks onto the MUAP,
typically 5–25 ms). Each pair of trains is therefore first aligned by the constant
lag ``L`` (within ``±max_lag``) that maximises the number of discharges coinciding
within the tolerance, then scored (Holobar et al. 2010, J. Neural Eng. 7:056003;
tolerance ±0.5 ms as in Marateb et al. 2011)::

    RoA = c / (c + a + b)    sensitivity = c / (c + a)    precision = c / (c + b)

with ``c`` the discharges found in both (one-to-one, within the tolerance after the
lag), ``a`` the true discharges missed and ``b`` the reported ones not in the truth.
Times are compared on the sample grid (``round(t fs)``); at 2048 Hz the ±0.5 ms
tolerance is ±1 sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment

from carpus.errors import CarpusError

__all__ = ["Agreement", "Matching", "rate_of_agreement", "match_units"]

IntArray = NDArray[np.int64]


@numba.njit(cache=True)
def _lag_histogram(a: IntArray, b: IntArray, maxlag: int) -> IntArray:  # pragma: no cover
    hist = np.zeros(2 * maxlag + 1, dtype=np.int64)
    j0 = 0
    for i in range(b.size):
        while j0 < a.size and a[j0] < b[i] - maxlag:
            j0 += 1
        j = j0
        while j < a.size and a[j] <= b[i] + maxlag:
            hist[b[i] - a[j] + maxlag] += 1
            j += 1
    return hist


@numba.njit(cache=True)
def _count_matches(a: IntArray, b: IntArray, lag: int, tol: int) -> int:  # pragma: no cover
    i = 0
    j = 0
    c = 0
    while i < a.size and j < b.size:
        d = (b[j] - lag) - a[i]
        if d < -tol:
            j += 1
        elif d > tol:
            i += 1
        else:
            c += 1
            i += 1
            j += 1
    return c


@dataclass(frozen=True, slots=True, kw_only=True)
class Agreement:
    """Agreement of a reported train with a reference train.

    Attributes
    ----------
    roa, sensitivity, precision : fractions in [0, 1].
    lag : s, reported minus true delay found by the lag search.
    n_common, n_missed, n_false : discharge counts ``c``, ``a``, ``b``.
    """

    roa: float
    sensitivity: float
    precision: float
    lag: float
    n_common: int
    n_missed: int
    n_false: int

    def to_dict(self) -> dict:
        """JSON-ready fields."""
        return {k: getattr(self, k) for k in self.__slots__}


def _samples(times: ArrayLike, fs: float) -> IntArray:
    t = np.asarray(times, dtype=np.float64).ravel()
    return np.unique(np.round(t * fs).astype(np.int64))


def _check(fs: float, tolerance: float, max_lag: float) -> tuple[int, int]:
    if not (math.isfinite(fs) and fs > 0):
        raise CarpusError(f"sample_rate must be > 0 Hz; got {fs!r}")
    if not (tolerance >= 0 and max_lag >= 0):
        raise CarpusError("tolerance and max_lag must be >= 0 s")
    return int(math.floor(tolerance * fs + 1e-9)), int(round(max_lag * fs))


def _agree(a: IntArray, b: IntArray, tol: int, maxlag: int) -> tuple[int, int]:
    if a.size == 0 or b.size == 0:
        return 0, 0
    hist = _lag_histogram(a, b, maxlag)
    if tol > 0:
        hist = np.convolve(hist, np.ones(2 * tol + 1, dtype=np.int64), mode="same")
    best = int(np.argmax(hist)) - maxlag
    # refine: the exact one-to-one count around the histogram peak
    cands = range(max(best - tol, -maxlag), min(best + tol, maxlag) + 1)
    counts = [(_count_matches(a, b, lag, tol), -abs(lag - best), lag) for lag in cands]
    c, _, lag = max(counts)
    return int(c), int(lag)


def rate_of_agreement(true_times: ArrayLike, times: ArrayLike, sample_rate: float, *,
                      tolerance: float = 0.5e-3, max_lag: float = 0.05) -> Agreement:
    """RoA, sensitivity and precision of ``times`` against ``true_times`` (both s).

    Parameters
    ----------
    true_times, times : (n_true,), (n,) discharge times, s.
    sample_rate : Hz, the grid both are rounded to.
    tolerance : s, a discharge matches a true one within ±tolerance after alignment.
    max_lag : s, the constant-lag search covers ``[-max_lag, max_lag]``.
    """
    fs = float(sample_rate)
    tol, maxlag = _check(fs, tolerance, max_lag)
    a, b = _samples(true_times, fs), _samples(times, fs)
    c, lag = _agree(a, b, tol, maxlag)
    na, nb = a.size - c, b.size - c
    tot = c + na + nb
    return Agreement(roa=c / tot if tot else 0.0, sensitivity=c / a.size if a.size else 0.0,
                     precision=c / b.size if b.size else 0.0, lag=lag / fs, n_common=c,
                     n_missed=na, n_false=nb)


@dataclass(frozen=True, slots=True, kw_only=True)
class Matching:
    """One-to-one matching of reported units to true units.

    Attributes
    ----------
    roa : (n_reported, n_true) RoA of every pair (after each pair's lag search).
    true_index : (n_reported,) matched true unit, -1 if none reached ``min_roa``.
    agreements : one :class:`Agreement` per reported unit (with its match, or with
        its best true unit if unmatched; ``None`` if there are no true units).
    """

    roa: NDArray[np.float64]
    true_index: IntArray
    agreements: tuple[Agreement | None, ...]

    @property
    def n_matched(self) -> int:
        """Reported units with a true counterpart."""
        return int(np.sum(self.true_index >= 0))


def match_units(true_trains: Sequence[ArrayLike], trains: Sequence[ArrayLike],
                sample_rate: float, *, tolerance: float = 0.5e-3, max_lag: float = 0.05,
                min_roa: float = 0.3) -> Matching:
    """Match reported trains to true trains (Hungarian assignment maximising RoA).

    A pair counts as a match only if its RoA ≥ ``min_roa`` (0.3 [DEFAULT]).
    """
    fs = float(sample_rate)
    nt, nr = len(true_trains), len(trains)
    roa = np.zeros((nr, nt))
    for i, tr in enumerate(trains):
        for j, tt in enumerate(true_trains):
            roa[i, j] = rate_of_agreement(tt, tr, fs, tolerance=tolerance, max_lag=max_lag).roa
    idx = np.full(nr, -1, dtype=np.int64)
    if nr and nt:
        rows, cols = linear_sum_assignment(-roa)
        for r, c in zip(rows, cols, strict=True):
            if roa[r, c] >= min_roa:
                idx[r] = c
    agreements: list[Agreement | None] = []
    for i, tr in enumerate(trains):
        j = int(idx[i]) if idx[i] >= 0 else (int(np.argmax(roa[i])) if nt else -1)
        agreements.append(None if j < 0 else rate_of_agreement(
            true_trains[j], tr, fs, tolerance=tolerance, max_lag=max_lag))
    roa.setflags(write=False)
    return Matching(roa=roa, true_index=idx, agreements=tuple(agreements))
