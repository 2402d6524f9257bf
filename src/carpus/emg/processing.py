"""Excitation processing: zero-phase low-pass, normalisation, resampling (spec 2.1).

The paper's chain for each cumulative spike train: 4th-order Butterworth low-pass
at 2 Hz applied forward and backward (MATLAB ``filtfilt``, so an effective 8th
order with no lag and a gain of ``|H|^2``, i.e. -6 dB at the cut-off), division by
the maximum of that participant's group over all trials, resampling to 100 Hz.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import butter, sosfiltfilt

from carpus.errors import CarpusError

__all__ = [
    "ProcessingSettings",
    "SamplingRateWarning",
    "FlatExcitationWarning",
    "lowpass",
    "envelope",
    "normalisation_factors",
    "resample",
    "sample_rate_of",
]

FloatArray = NDArray[np.float64]


class SamplingRateWarning(UserWarning):
    """A signal was not at the model rate and was resampled onto the model grid."""


class FlatExcitationWarning(UserWarning):
    """A group's excitation is all zero in a trial (the paper had to exclude such a trial)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ProcessingSettings:
    """Settings of the excitation chain.

    Attributes
    ----------
    cutoff : Hz, low-pass cut-off, default 2 (paper).
    order : Butterworth order of one pass, default 4 (paper).
    rate : Hz, model rate after resampling, default 100 (paper).
    clip_negative : set the small negative ripple the filter leaves after bursts to 0
        (default True; [DEFAULT], CEINMS would clip it with a warning).
    """

    cutoff: float = 2.0
    order: int = 4
    rate: float = 100.0
    clip_negative: bool = True

    def __post_init__(self) -> None:
        for name in ("cutoff", "rate"):
            x = getattr(self, name)
            if not (math.isfinite(x) and x > 0):
                raise CarpusError(f"ProcessingSettings.{name} must be > 0; got {x!r}")
        if int(self.order) != self.order or self.order < 1:
            raise CarpusError(f"ProcessingSettings.order must be an integer >= 1; got {self.order}")


def lowpass(x: ArrayLike, sample_rate: float, *, cutoff: float = 2.0, order: int = 4
            ) -> FloatArray:
    """Zero-phase Butterworth low-pass along axis 0 (``filtfilt``), same shape as ``x``.

    Parameters
    ----------
    x : (n_t, ...) signal.
    sample_rate : Hz.
    cutoff : Hz, below the Nyquist frequency.
    order : order of the single-pass filter (the forward-backward result has twice it).

    Departures from the published model
    -----------------------------------
    Second-order sections (``scipy.signal.sosfiltfilt``) replace MATLAB's transfer
    function form; numerically safer at 2 Hz / 2048 Hz, and equal to rounding
    (both use odd padding of ``3 (order + 1)`` samples at each end, MATLAB's default).
    """
    x = np.asarray(x, dtype=np.float64)
    fs = float(sample_rate)
    if not (math.isfinite(fs) and fs > 0):
        raise CarpusError(f"sample_rate must be > 0 Hz; got {sample_rate!r}")
    if not 0 < cutoff < fs / 2:
        raise CarpusError(f"cutoff {cutoff} Hz must lie in (0, {fs / 2}) Hz (Nyquist)")
    sos = butter(order, cutoff, btype="low", fs=fs, output="sos")
    pad = 3 * (order + 1)
    if x.shape[0] <= pad:
        raise CarpusError(f"signal too short to filter: {x.shape[0]} samples, need > {pad}")
    return sosfiltfilt(sos, x, axis=0, padlen=pad)


def envelope(cst: ArrayLike, sample_rate: float, settings: ProcessingSettings | None = None
             ) -> FloatArray:
    """Low-passed CST (not yet normalised), negative ripple clipped if configured."""
    s = settings or ProcessingSettings()
    y = lowpass(cst, sample_rate, cutoff=s.cutoff, order=s.order)
    return np.maximum(y, 0.0) if s.clip_negative else y


def normalisation_factors(signals: Mapping[str, ArrayLike], groups: tuple[str, ...]
                          ) -> FloatArray:
    """Per-group maximum over all trials of a participant, shape ``(n_groups,)``.

    Parameters
    ----------
    signals : trial name → (n_t, n_groups) envelopes, columns in ``groups`` order.
    groups : group names (for messages).

    Raises
    ------
    CarpusError
        A group is zero in every trial (nothing to normalise by).
    """
    if not signals:
        raise CarpusError("no trials to normalise")
    peak = np.max([np.max(np.asarray(v, dtype=np.float64), axis=0) for v in signals.values()],
                  axis=0)
    flat = [g for g, p in zip(groups, np.atleast_1d(peak), strict=True) if not p > 0]
    if flat:
        raise CarpusError(f"excitation group(s) {', '.join(flat)} are zero in every trial; "
                          "cannot normalise (no motor-unit activity)")
    return np.atleast_1d(peak)


def sample_rate_of(time: ArrayLike, what: str = "signal", *, rtol: float = 1e-3) -> float:
    """The uniform sample rate (Hz) of ``time``; non-uniform sampling is refused."""
    t = np.asarray(time, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise CarpusError(f"{what}: need at least two time samples")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise CarpusError(f"{what}: time must increase strictly")
    mean = (t[-1] - t[0]) / (t.size - 1)
    if np.max(np.abs(dt - mean)) > rtol * mean:
        raise CarpusError(f"{what}: time is not uniformly sampled (steps {dt.min():.6g}.."
                          f"{dt.max():.6g} s); resample it first")
    return 1.0 / mean


def resample(time: ArrayLike, values: ArrayLike, new_time: ArrayLike, *, what: str = "signal",
             warn_rate: float | None = None) -> FloatArray:
    """Values on ``new_time`` by linear interpolation along axis 0.

    Linear interpolation is enough for signals already low-passed far below both
    rates (2 Hz content at 100 Hz: error < 1e-3 of the amplitude).

    Parameters
    ----------
    time : (n_t,) s, uniform.  values : (n_t, ...).  new_time : (m,) s, must lie
        within ``time`` (to half a source sample).
    warn_rate : if given and the source rate differs from it by more than 0.1 %,
        a :class:`SamplingRateWarning` is issued (the documented behaviour for a
        rate mismatch: resample with a warning).
    """
    t = np.asarray(time, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    tn = np.asarray(new_time, dtype=np.float64)
    fs = sample_rate_of(t, what)
    if v.shape[0] != t.size:
        raise CarpusError(f"{what}: {v.shape[0]} values for {t.size} time samples")
    tol = 0.5 / fs + 1e-9
    if tn[0] < t[0] - tol or tn[-1] > t[-1] + tol:
        raise CarpusError(f"{what}: spans {t[0]:.6g}..{t[-1]:.6g} s but "
                          f"{tn[0]:.6g}..{tn[-1]:.6g} s is needed (signals of unequal length)")
    if warn_rate is not None and abs(fs - warn_rate) > 1e-3 * warn_rate:
        warnings.warn(f"{what}: sampled at {fs:.6g} Hz, resampled to {warn_rate:.6g} Hz",
                      SamplingRateWarning, stacklevel=2)
    flat = v.reshape(t.size, -1)
    out = np.empty((tn.size, flat.shape[1]))
    for j in range(flat.shape[1]):
        out[:, j] = np.interp(tn, t, flat[:, j])
    return out.reshape((tn.size,) + v.shape[1:])
