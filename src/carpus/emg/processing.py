"""Excitation processing: filters, envelopes, normalisation, resampling (spec 2.1).

Two chains end in the same normalised excitations on the model grid:

* **Cumulative spike trains** (HD-EMG, the paper's chain): 4th-order Butterworth
  low-pass at 2 Hz applied forward and backward (MATLAB ``filtfilt``, so an effective
  8th order with no lag and a gain of ``|H|^2``, i.e. -6 dB at the cut-off), division
  by the maximum of that participant's group over all trials, resampling to 100 Hz.
* **Bipolar surface EMG** (:func:`bipolar_envelope`, CEINMS's standard input): the
  raw EMG is band-passed (Butterworth, default 20-450 Hz), full-wave rectified and
  low-passed (Butterworth, default 6 Hz), each pass zero-phase (``sosfiltfilt``) or
  causal (``sosfilt``, ``zero_phase=False``); then divided by the maximum envelope of
  the MVC trials, or of all the participant's trials (:func:`normalisation_factors`).
  CEINMS takes envelopes already made this way; the cut-offs are the lab's choice
  (Lloyd & Besier 2003: high-pass 30 Hz, rectification, low-pass 6 Hz); the defaults
  here are the common 20-450 Hz band of surface EMG and 6 Hz [DEFAULT].
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import butter, sosfilt, sosfiltfilt

from carpus.errors import CarpusError

__all__ = [
    "BipolarSettings",
    "FlatExcitationWarning",
    "ProcessingSettings",
    "SamplingRateWarning",
    "bandpass",
    "bipolar_envelope",
    "bipolar_sos",
    "envelope",
    "lowpass",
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


def lowpass(x: ArrayLike, sample_rate: float, *, cutoff: float = 2.0, order: int = 4,
            zero_phase: bool = True) -> FloatArray:
    """Butterworth low-pass along axis 0, zero-phase (``filtfilt``) by default; same shape.

    Parameters
    ----------
    x : (n_t, ...) signal.
    sample_rate : Hz.
    cutoff : Hz, below the Nyquist frequency.
    order : order of the single-pass filter (the forward-backward result has twice it).
    zero_phase : forward and backward (gain ``|H|^2``, no lag; default) or one causal
        pass (``sosfilt``, gain ``|H|``, the filter's phase lag).

    Departures from the published model
    -----------------------------------
    Second-order sections (``scipy.signal.sosfiltfilt``) replace MATLAB's transfer
    function form; numerically safer at 2 Hz / 2048 Hz, and equal to rounding
    (both use odd padding of ``3 (order + 1)`` samples at each end, MATLAB's default).
    """
    x = np.asarray(x, dtype=np.float64)
    fs = _rate(sample_rate)
    if not 0 < cutoff < fs / 2:
        raise CarpusError(f"cutoff {cutoff} Hz must lie in (0, {fs / 2}) Hz (Nyquist)")
    sos = butter(order, cutoff, btype="low", fs=fs, output="sos")
    return _apply(sos, x, order, zero_phase)


def _rate(sample_rate: float) -> float:
    fs = float(sample_rate)
    if not (math.isfinite(fs) and fs > 0):
        raise CarpusError(f"sample_rate must be > 0 Hz; got {sample_rate!r}")
    return fs


def _apply(sos: FloatArray, x: FloatArray, n_poles: int, zero_phase: bool) -> FloatArray:
    """``sos`` along axis 0: forward-backward with odd padding of ``3 (n_poles + 1)``
    samples at each end (MATLAB's ``filtfilt`` default), or one causal pass."""
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(x))[0]
        raise CarpusError(f"signal sample {tuple(int(i) for i in bad)} is {float(x[tuple(bad)])!r}; "
                          "signals must be finite")
    pad = 3 * (n_poles + 1) if zero_phase else 0
    if x.shape[0] <= pad or x.shape[0] < 3:
        raise CarpusError(f"signal too short to filter: {x.shape[0]} samples, need > {pad}")
    return sosfiltfilt(sos, x, axis=0, padlen=pad) if zero_phase else sosfilt(sos, x, axis=0)


def bandpass(x: ArrayLike, sample_rate: float, *, band: tuple[float, float] = (20.0, 450.0),
             order: int = 4, zero_phase: bool = True) -> FloatArray:
    """Butterworth band-pass along axis 0 (zero-phase by default); same shape as ``x``.

    Parameters
    ----------
    x : (n_t, ...) signal (e.g. raw bipolar EMG, V).
    sample_rate : Hz.
    band : (low, high) Hz, ``0 < low < high < sample_rate / 2``.
    order : order of the low-pass prototype (scipy's ``butter(order, band, "bandpass")``
        has ``2 order`` poles); zero-phase doubles it again.
    zero_phase : as in :func:`lowpass`.
    """
    x = np.asarray(x, dtype=np.float64)
    fs = _rate(sample_rate)
    lo, hi = (float(b) for b in band)
    if not 0 < lo < hi < fs / 2:
        raise CarpusError(f"band-pass {lo:g}-{hi:g} Hz must satisfy 0 < low < high < "
                          f"{fs / 2:g} Hz (Nyquist at {fs:g} Hz); lower the high cut-off")
    sos = butter(order, (lo, hi), btype="bandpass", fs=fs, output="sos")
    return _apply(sos, x, 2 * order, zero_phase)


@dataclass(frozen=True, slots=True, kw_only=True)
class BipolarSettings:
    """Settings of the bipolar EMG → envelope chain (:func:`bipolar_envelope`).

    Attributes
    ----------
    band : (low, high) Hz of the band-pass, default (20, 450) [DEFAULT, the usual
        surface-EMG band]; None skips it (EMG already band-passed).
    band_order : order of the band-pass prototype, default 4 [DEFAULT].
    cutoff : Hz, low-pass of the rectified signal, default 6 [DEFAULT; Lloyd & Besier
        2003].
    order : order of that low-pass, default 4 [DEFAULT].
    zero_phase : forward-backward passes (no lag, gains squared; default) or causal
        passes (what an online system does).
    normalisation : ``"max"`` (the maximum envelope over all the participant's trials,
        default) or ``"mvc"`` (the maximum over the MVC trials), per channel, as CEINMS.
    """

    band: tuple[float, float] | None = (20.0, 450.0)
    band_order: int = 4
    cutoff: float = 6.0
    order: int = 4
    zero_phase: bool = True
    normalisation: str = "max"

    def __post_init__(self) -> None:
        if self.band is not None:
            if len(self.band) != 2 or not all(math.isfinite(b) for b in self.band) or \
                    not 0 < self.band[0] < self.band[1]:
                raise CarpusError(f"BipolarSettings.band must be (low, high) Hz with 0 < low < "
                                  f"high; got {self.band!r}")
            object.__setattr__(self, "band", (float(self.band[0]), float(self.band[1])))
        if not (math.isfinite(self.cutoff) and self.cutoff > 0):
            raise CarpusError(f"BipolarSettings.cutoff must be > 0 Hz; got {self.cutoff!r}")
        for name in ("band_order", "order"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or not 1 <= v <= 10:
                raise CarpusError(f"BipolarSettings.{name} must be an integer in 1..10; got {v!r}")
        if self.normalisation not in ("max", "mvc"):
            raise CarpusError(f"BipolarSettings.normalisation must be 'max' or 'mvc'; got "
                              f"{self.normalisation!r}")


def bipolar_sos(settings: BipolarSettings, sample_rate: float
                ) -> tuple[FloatArray | None, FloatArray]:
    """The second-order sections of the chain's two linear stages at ``sample_rate``.

    Returns
    -------
    (band-pass sos or None, low-pass sos), each ``(n_sections, 6)`` as
    ``scipy.signal.butter(..., output="sos")`` gives them. One pass has the gain
    ``|H(f)|`` (``scipy.signal.sosfreqz``); a zero-phase pass ``|H(f)|^2``.
    """
    fs = _rate(sample_rate)
    s = settings
    band = None
    if s.band is not None:
        if not s.band[1] < fs / 2:
            raise CarpusError(f"band-pass {s.band[0]:g}-{s.band[1]:g} Hz: the high cut-off must "
                              f"be below {fs / 2:g} Hz (Nyquist at {fs:g} Hz)")
        band = butter(s.band_order, s.band, btype="bandpass", fs=fs, output="sos")
    if not s.cutoff < fs / 2:
        raise CarpusError(f"low-pass {s.cutoff:g} Hz must be below {fs / 2:g} Hz (Nyquist)")
    return band, butter(s.order, s.cutoff, btype="low", fs=fs, output="sos")


def bipolar_envelope(emg: ArrayLike, sample_rate: float,
                     settings: BipolarSettings | None = None) -> FloatArray:
    """Linear envelope of raw bipolar EMG: band-pass → |·| → low-pass (not yet normalised).

    Parameters
    ----------
    emg : (n_t, ...) raw EMG (any unit, e.g. V), sampled at ``sample_rate``.
    sample_rate : Hz.
    settings : :class:`BipolarSettings` (default 20-450 Hz, 6 Hz, zero-phase).

    Returns
    -------
    (n_t, ...) envelope, same unit as ``emg``, the small negative ripple the low-pass
    leaves clipped to 0. For a stationary carrier of RMS ``σ`` the envelope is the mean
    of the rectified band-passed signal (``σ sqrt(2/π)`` for Gaussian noise; ``2A/π`` for
    a sine of amplitude ``A`` in the pass band).
    """
    s = settings or BipolarSettings()
    x = np.asarray(emg, dtype=np.float64)
    band, low = bipolar_sos(s, sample_rate)
    if x.ndim == 0 or x.shape[0] < 3:
        raise CarpusError(f"EMG too short to filter: shape {x.shape}")
    if band is not None:
        x = _apply(band, x, 2 * s.band_order, s.zero_phase)
    y = _apply(low, np.abs(x), s.order, s.zero_phase)
    return np.maximum(y, 0.0)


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
