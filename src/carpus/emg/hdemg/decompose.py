"""Convolutive blind source separation of HD-EMG into motor-unit discharges.

The method of Negro et al. (2016, J. Neural Eng. 13:026027), in the CKC / FastICA
family (Holobar & Zazula 2007), applied to each grid separately:

1. **Pre-processing**: non-finite samples are refused; saturated (clipped) or flat
   channels are excluded with a :class:`SaturatedChannelWarning`; zero-phase
   band-pass (20–500 Hz, 2nd order, [DEFAULT]); **mains interference** removed by
   zero-phase IIR notches (``scipy.signal.iirnotch``, Q = 30 [DEFAULT]) at the
   mains frequency and its harmonics inside the band, the frequency given or
   detected (50 or 60 Hz whose Welch power stands ``notch_ratio`` times above the
   neighbouring ±5 Hz); **bad channels** flagged and excluded with a
   :class:`BadChannelWarning`: an RMS more than ``bad_rms_ratio`` times above or below
   the grid's median RMS (noisy or disconnected electrode), or a median correlation
   with the 8 neighbouring electrodes of the layout below ``bad_correlation`` on a
   grid whose channels correlate well otherwise (:func:`bad_channels`).
2. **Extension** by ``R`` delayed copies, ``x̃(n) = [x(n), x(n−1), …, x(n−R+1)]``
   (R = 16 [DEFAULT], Negro's rule ``R·m ≈ 1000``).
3. **Whitening** ``z = D^{-1/2} Eᵀ x̃`` from the eigen-decomposition (``eigh``) of
   the covariance of ``x̃``; eigenvalues below the mean of the smallest half are
   discarded (Negro's regularisation).
4. **Fixed-point iterations** ``w ← E[z g(wᵀz)] − E[g′(wᵀz)] w`` (Hyvärinen 1999),
   with ``g`` from the contrast ``G`` (skewness ``G = s³/3`` [DEFAULT], log-cosh,
   kurtosis), orthogonalised against the separation vectors of the **accepted**
   units (Negro's deflation; ``deflation="all"`` also against rejected candidates,
   carpus's earlier rule, which exhausts the whitened space on real data).
   **Start points**: ``restart="activity"`` [DEFAULT] takes them in order of
   activity ``‖z(n)‖²``; ``"random"`` draws them (seeded) among the 10 % most active
   samples. Either way the samples within ±R of an earlier start, and within ±2R of
   an accepted unit's discharges, are removed from the pool (a peel-off of the start
   points, so the search turns to activity no known unit explains; on the generator
   this takes the strongly detectable units found from 5 to 14 of 16).
5. **Spike detection** on the source ``s = wᵀz`` (sign chosen by skewness):
   ``sil_method="squared"`` [DEFAULT] is the field's rule (Negro et al. 2016, MUedit,
   openhdemg): two-class k-means on the peaks of ``q = s·|s|`` over the whole source,
   the high class are the discharges, SIL from squared distances
   (:func:`~carpus.emg.hdemg.quality.silhouette_squared`); ``"squared_all"`` takes the
   noise centroid over every non-spike sample (openhdemg < 0.2); ``"abs"`` is
   carpus's earlier variant (k-means and absolute distances on the peak amplitudes
   ``|s|``, :func:`~carpus.emg.hdemg.quality.silhouette`).
6. **Refinement**: ``w ← mean z(spikes)`` (the CKC update) while the CoV of the
   inter-spike intervals decreases. A candidate whose discharges already match an
   accepted unit (RoA ≥ ``duplicate_roa`` after the lag search) is dropped at once,
   without further refinement.
7. **Acceptance** (``accept``): SIL ≥ ``sil_threshold`` (0.9, Negro et al. 2016)
   [DEFAULT], or PNR ≥ ``pnr_threshold`` (30 dB, Holobar et al. 2014), or either.
   Duplicates (RoA ≥ 0.3 after a lag search: the same unit locked at another delay)
   are removed, keeping the higher SIL.
8. **Stop** after ``iterations`` candidates, or when ``patience`` candidates in a row
   gave no new unit [DEFAULT 96], or when the start points or the whitened
   dimensions run out.

Several candidate vectors are iterated together (``batch``) with symmetric
decorrelation inside the batch, so the products are matrix–matrix (BLAS-3); the
refinement steps of a batch are also one matrix product per step.

Departures from the published method
------------------------------------
Batched fixed-point iterations and refinement (above); random start points with a
peel-off of the start pool instead of re-whitening the residual; float32 whitened
data (halves memory and time; the covariance and its eigen-decomposition are
float64).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, find_peaks, iirnotch, sosfiltfilt, tf2sos, welch

from carpus.emg.neural import MotorUnitDischarges
from carpus.errors import CarpusError
from carpus.status import ProgressCallback, StatusCode, StatusMixin, describe

from carpus.emg.hdemg.accuracy import rate_of_agreement
from carpus.emg.hdemg.layout import GridLayout, HDEMGRecording
from carpus.emg.hdemg.quality import (
    discharge_rate,
    isi_cov,
    pulse_to_noise,
    silhouette,
    silhouette_squared,
    two_class_split,
)

__all__ = ["Contrast", "SilMethod", "Acceptance", "Restart", "Deflation",
           "DecompositionSettings", "MotorUnit", "DecompositionResult", "Preprocessed",
           "SaturatedChannelWarning", "BadChannelWarning", "NoMotorUnitsWarning", "decompose",
           "preprocess", "preprocess_grid", "detect_mains", "bad_channels", "extend", "whiten", "Whitening",
           "detect_spikes", "source_quality"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: The progress callback of :func:`decompose`: ``progress(done, total, info)``.
Progress = ProgressCallback


class SaturatedChannelWarning(UserWarning):
    """A channel is saturated (clipped) or flat and was excluded from the decomposition."""


class BadChannelWarning(UserWarning):
    """A channel was flagged (amplitude or correlation with its neighbours) and excluded."""


class NoMotorUnitsWarning(UserWarning):
    """The decomposition of a grid accepted no motor unit (the result is empty but valid)."""


class Contrast(StrEnum):
    """Contrast function ``G`` of the fixed-point iteration."""

    SKEW = "skew"        # G = s³/3, g = s², g' = 2s (Negro et al. 2016)
    LOGCOSH = "logcosh"  # G = log cosh s, g = tanh s, g' = 1 − tanh² s
    KURTOSIS = "kurtosis"  # G = s⁴/4, g = s³, g' = 3s²


class SilMethod(StrEnum):
    """Spike detection and SIL (module docstring, step 5)."""

    SQUARED = "squared"          # k-means on the peaks of s|s|, noise = other peaks (Negro 2016)
    SQUARED_ALL = "squared_all"  # the same, noise centroid over every other sample
    ABS = "abs"                  # carpus's earlier variant: |s| peak amplitudes, L1 distances


class Acceptance(StrEnum):
    """Which quality figure accepts a unit."""

    SIL = "sil"        # SIL >= sil_threshold
    PNR = "pnr"        # PNR >= pnr_threshold
    EITHER = "either"  # either of the two
    BOTH = "both"      # both


class Restart(StrEnum):
    """How the start points of the candidates are chosen (module docstring, step 4)."""

    RANDOM = "random"      # seeded draws among the most active samples
    ACTIVITY = "activity"  # in order of decreasing activity


class Deflation(StrEnum):
    """What each new candidate is orthogonalised against."""

    ACCEPTED = "accepted"  # the accepted units' separation vectors (Negro et al. 2016)
    ALL = "all"            # every earlier candidate (carpus's earlier rule)


@dataclass(frozen=True, slots=True, kw_only=True)
class DecompositionSettings:
    """Settings of :func:`decompose` (per grid; [DEFAULT] unless cited).

    Attributes
    ----------
    extension : R, delayed copies per channel (16; Negro et al. 2016: R·m ≈ 1000).
    iterations : candidate sources per grid at most (200; the spec's 150–300).
    patience : stop when this many candidates in a row gave no new unit (96; 0 = never).
        On the generator's 30 s × 2 × 64-channel case, 48 stopped at 144 and 160
        candidates with 89 % and 90 % of the strongly detectable units; 96 runs to 184 and
        177 (start points exhausted) and finds 94 % and 90 % (0 false units both ways,
        CPU +13 %); on the real file's 12-s test window both stop at 186 candidates
        (start points exhausted) with the same units.
    batch : candidates iterated together (16).
    max_fixed_point : fixed-point steps per batch (30).  tolerance : convergence of ``|wᵀw_old|``.
    contrast : :class:`Contrast`.
    sil_method : :class:`SilMethod` (``"squared"``, the field's SIL).
    accept : :class:`Acceptance` (``"sil"``).
    sil_threshold : accept a unit with SIL ≥ this (0.9, Negro et al. 2016).
    pnr_threshold : dB, accept a unit with PNR ≥ this (30, Holobar et al. 2014).
    restart : :class:`Restart` (``"activity"``).  start_fraction : the random start points
        are drawn among this fraction of the most active samples (0.1).
    deflation : :class:`Deflation` (``"accepted"``).
    peel : samples, half-width of the start-pool peel-off around each accepted unit's
        discharges (None: 2R, 32 at the default R).
    min_interval : s, minimum distance between detected peaks (10 ms).
    min_discharges : a unit needs at least this many discharges (10).
    max_rate : Hz, a unit whose median rate exceeds this is rejected (80).
    refinement_steps : CKC refinement steps at most (10).
    bandpass : (low, high) Hz or None.
    notch : mains frequency in Hz, ``"auto"`` (detect 50 or 60 Hz) or None (no notch).
    notch_q : quality factor of each notch (30).  notch_ratio : a mains peak is detected
        when its power is this many times the median of the neighbouring ±5 Hz (5).
    bad_channels : flag and exclude bad channels (True).
    bad_rms_ratio : a channel whose RMS is this many times above or below the grid's
        median is bad (5).
    bad_correlation : a channel whose median correlation with its neighbours is below
        this is bad, on a grid whose median is at least twice it (0.2; on the real recording of the
        tests the channels' median neighbour correlations are 0.26–0.96, median 0.68).
    duplicate_roa : RoA (after the lag search) above which two units are one (0.3).
    duplicate_lag : s, lag window of the duplicate search (0.05).
    saturation_fraction : a channel with at least this fraction of its samples at its
        extreme values is saturated (0.001).
    min_samples_per_dim : the recording needs ``n ≥ this · R · m`` samples (3).
    seed : random seed of the start points.
    """

    extension: int = 16
    iterations: int = 200
    patience: int = 96
    batch: int = 16
    max_fixed_point: int = 30
    tolerance: float = 1e-4
    contrast: Contrast = Contrast.SKEW
    sil_method: SilMethod = SilMethod.SQUARED
    accept: Acceptance = Acceptance.SIL
    sil_threshold: float = 0.9
    pnr_threshold: float = 30.0
    restart: Restart = Restart.ACTIVITY
    start_fraction: float = 0.1
    deflation: Deflation = Deflation.ACCEPTED
    peel: int | None = None
    min_interval: float = 0.010
    min_discharges: int = 10
    max_rate: float = 80.0
    refinement_steps: int = 10
    bandpass: tuple[float, float] | None = (20.0, 500.0)
    notch: float | str | None = "auto"
    notch_q: float = 30.0
    notch_ratio: float = 5.0
    bad_channels: bool = True
    bad_rms_ratio: float = 5.0
    bad_correlation: float = 0.2
    duplicate_roa: float = 0.3
    duplicate_lag: float = 0.05
    saturation_fraction: float = 0.001
    min_samples_per_dim: float = 3.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name, enum in (("contrast", Contrast), ("sil_method", SilMethod),
                           ("accept", Acceptance), ("restart", Restart),
                           ("deflation", Deflation)):
            v = getattr(self, name)
            try:
                object.__setattr__(self, name, enum(v))
            except ValueError:
                raise CarpusError(f"DecompositionSettings.{name} must be one of "
                                  f"{', '.join(e.value for e in enum)}; got {v!r}") from None
        for name in ("extension", "iterations", "batch", "max_fixed_point", "min_discharges",
                     "refinement_steps", "patience", "peel"):
            v = getattr(self, name)
            if v is None and name == "peel":
                continue
            low = 0 if name in ("refinement_steps", "patience", "peel") else 1
            if isinstance(v, bool) or int(v) != v or v < low:
                raise CarpusError(f"DecompositionSettings.{name} must be a "
                                  f"{'non-negative' if low == 0 else 'positive'} integer; "
                                  f"got {v!r}")
        if not -1 <= self.sil_threshold <= 1:
            raise CarpusError(f"sil_threshold must lie in [-1, 1]; got {self.sil_threshold}")
        for name in ("pnr_threshold", "notch_q", "notch_ratio", "bad_rms_ratio",
                     "start_fraction", "min_interval", "max_rate", "duplicate_lag"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or (v <= 0 and name != "pnr_threshold"):
                raise CarpusError(f"DecompositionSettings.{name} must be finite"
                                  f"{'' if name == 'pnr_threshold' else ' and > 0'}; got {v!r}")
        if not 0 < self.start_fraction <= 1:
            raise CarpusError(f"start_fraction must lie in (0, 1]; got {self.start_fraction}")
        if self.bad_rms_ratio <= 1:
            raise CarpusError(f"bad_rms_ratio must be > 1; got {self.bad_rms_ratio}")
        if not -1 <= self.bad_correlation <= 1:
            raise CarpusError(f"bad_correlation must lie in [-1, 1]; got {self.bad_correlation}")
        if not 0 < self.duplicate_roa <= 1:
            raise CarpusError(f"duplicate_roa must lie in (0, 1]; got {self.duplicate_roa}")
        if self.bandpass is not None and not 0 < self.bandpass[0] < self.bandpass[1]:
            raise CarpusError(f"bandpass must be (low, high) with 0 < low < high; "
                              f"got {self.bandpass}")
        n = self.notch
        if isinstance(n, str):
            if n.strip().lower() == "auto":
                object.__setattr__(self, "notch", "auto")
            elif n.strip().lower() in ("none", "off", ""):
                object.__setattr__(self, "notch", None)
            else:
                try:
                    object.__setattr__(self, "notch", float(n))
                except ValueError:
                    raise CarpusError(f"notch must be a frequency in Hz, 'auto' or None; "
                                      f"got {n!r}") from None
        if isinstance(self.notch, (int, float)) and not isinstance(self.notch, bool):
            if not (math.isfinite(self.notch) and self.notch > 0):
                raise CarpusError(f"notch must be a positive frequency in Hz; got {self.notch!r}")
            object.__setattr__(self, "notch", float(self.notch))
        elif self.notch not in (None, "auto"):
            raise CarpusError(f"notch must be a frequency in Hz, 'auto' or None; got {self.notch!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class MotorUnit:
    """One decomposed motor unit.

    Attributes
    ----------
    grid : grid (group) name.
    samples : (n_discharges,) int, discharge sample indices.
    times : (n_discharges,) s, discharge times (``t0 + samples / fs``).
    sil, pnr : quality (see :mod:`carpus.emg.hdemg.quality`), PNR in dB.
    rate : Hz, mean discharge rate.  cov : CoV of the ISIs.
    source : (n_samples,) float32, the normalised source ``s`` (spike class mean 1).
    muap : (n_window, n_channels) V, spike-triggered average of the filtered grid
        signal, window centred on the discharge (excluded channels are 0).
    """

    grid: str
    samples: IntArray
    times: FloatArray
    sil: float
    pnr: float
    rate: float
    cov: float
    source: NDArray[np.float32]
    muap: FloatArray

    @property
    def n_discharges(self) -> int:
        """Number of discharges."""
        return int(self.samples.size)

    def summary(self) -> dict:
        """JSON-ready quality record."""
        return {"grid": self.grid, "n_discharges": self.n_discharges, "sil": self.sil,
                "pnr_db": self.pnr, "rate_hz": self.rate,
                "cov_isi": None if math.isnan(self.cov) else self.cov}


@dataclass(frozen=True, slots=True, kw_only=True)
class DecompositionResult(StatusMixin):
    """Result of :func:`decompose` (formerly ``Decomposition``, a deprecated alias).

    Attributes
    ----------
    units : accepted units, grid by grid, in order of decreasing SIL within a grid.
    grids : grid names of the recording.
    sample_rate : Hz.  n_samples : samples of the recording.  t0 : s.
    excluded_channels : grid → channel indices (within the grid) left out.
    channel_flags : grid → {channel: reason} of the excluded channels (``"saturated"``,
        ``"flat"``, ``"amplitude"``, ``"correlation"``).
    mains : grid → mains frequency notched (Hz), or None.
    elapsed : grid → s of wall time.
    candidates : grid → candidate sources tried.
    stop_reason : grid → why the search stopped.
    settings : the settings used.
    status : (n_grids,) int per grid (:mod:`carpus.status`): 0, or
        :attr:`~carpus.status.StatusCode.EMPTY` where no motor unit was accepted (a valid,
        empty result; :class:`NoMotorUnitsWarning`). message : (n_grids,) "ok" or why,
        with the stop reason; ok : every grid has units.
    """

    units: tuple[MotorUnit, ...]
    grids: tuple[str, ...]
    sample_rate: float
    n_samples: int
    t0: float = 0.0
    excluded_channels: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    channel_flags: Mapping[str, Mapping[int, str]] = field(default_factory=dict)
    mains: Mapping[str, float | None] = field(default_factory=dict)
    elapsed: Mapping[str, float] = field(default_factory=dict)
    candidates: Mapping[str, int] = field(default_factory=dict)
    stop_reason: Mapping[str, str] = field(default_factory=dict)
    settings: DecompositionSettings = field(default_factory=DecompositionSettings)

    @property
    def n_units(self) -> int:
        """Number of accepted units."""
        return len(self.units)

    @property
    def status(self) -> IntArray:
        """(n_grids,) 0 where the grid has accepted units, EMPTY where it has none."""
        found = {u.grid for u in self.units}
        return np.array([0 if g in found else int(StatusCode.EMPTY) for g in self.grids],
                        dtype=np.int64)

    @property
    def message(self) -> tuple[str, ...]:
        """(n_grids,) "ok", or "no motor unit accepted" with the grid and its stop reason."""
        s = self.settings
        words = {int(StatusCode.EMPTY): f"no motor unit accepted ({s.accept}: SIL >= "
                                        f"{s.sil_threshold}, PNR >= {s.pnr_threshold} dB)"}

        def detail(k: int) -> str:
            g = self.grids[k]
            why = self.stop_reason.get(g)
            return f"grid {g!r}" + (f", stopped after {why}" if why else "")
        return describe(self.status, words, detail)  # type: ignore[return-value]

    def grid_units(self, grid: str) -> tuple[MotorUnit, ...]:
        """Units of ``grid``."""
        return tuple(u for u in self.units if u.grid == grid)

    def discharges(self) -> MotorUnitDischarges:
        """Discharge times per grid, the input of :mod:`carpus.emg` (one group per grid)."""
        return MotorUnitDischarges(units={g: tuple(u.times for u in self.grid_units(g))
                                          for g in self.grids})

    def cst(self, grid: str) -> FloatArray:
        """(n_samples,) cumulative spike train of ``grid`` (counts per sample)."""
        return self.discharges().cst(grid, self.sample_rate, self.n_samples, t0=self.t0)


# ----------------------------------------------------------------------------- steps


def _saturated(x: FloatArray, fraction: float) -> NDArray[np.bool_]:
    n = x.shape[0]
    hi, lo = x.max(axis=0), x.min(axis=0)
    at_ext = np.sum(x >= hi, axis=0) + np.sum(x <= lo, axis=0)
    return (hi == lo) | (at_ext >= max(4, int(math.ceil(fraction * n))))


def detect_mains(x: FloatArray, sample_rate: float, ratio: float = 5.0
                 ) -> tuple[float | None, dict[float, float]]:
    """Mains frequency of ``x`` (n, m): 50 or 60 Hz, or None.

    The Welch power (8-s segments, 0.125-Hz bins, averaged over the channels; the
    largest within ±0.5 Hz) at each candidate is
    compared with the median over the neighbouring ±5 Hz (±1 Hz left out); the
    candidate with the larger ratio is the mains if that ratio exceeds ``ratio``.

    Returns
    -------
    (frequency or None, {candidate Hz: power ratio}).
    """
    n = x.shape[0]
    seg = int(min(n, round(8 * sample_rate)))
    if seg < 64:
        return None, {}
    f, pxx = welch(x, fs=sample_rate, nperseg=seg, axis=0)
    p = pxx.mean(axis=1) if pxx.ndim == 2 else pxx
    ratios: dict[float, float] = {}
    for f0 in (50.0, 60.0):
        if f0 >= 0.5 * sample_rate - 5:
            continue
        near = (np.abs(f - f0) <= 5.0) & (np.abs(f - f0) > 1.0)
        base = float(np.median(p[near])) if near.any() else 0.0
        at = np.abs(f - f0) <= 0.5
        if not at.any():  # a recording too short to resolve f0: no verdict for it
            continue
        peak = float(p[at].max())
        ratios[f0] = peak / base if base > 0 else (math.inf if peak > 0 else 0.0)
    if not ratios:
        return None, ratios
    best = max(ratios, key=lambda k: ratios[k])
    return (best if ratios[best] > ratio else None), ratios


def _notch(y: FloatArray, fs: float, f0: float, top: float, q: float) -> FloatArray:
    h = 1
    while h * f0 < min(top, 0.49 * fs):
        b, a = iirnotch(h * f0, q, fs=fs)
        y = sosfiltfilt(tf2sos(b, a), y, axis=0)
        h += 1
    return y


def bad_channels(y: FloatArray, layout: GridLayout | None, rms_ratio: float = 5.0,
                 min_correlation: float = 0.2) -> dict[int, str]:
    """Bad channels of the filtered grid signal ``y`` (n, m): ``{channel: reason}``.

    ``"amplitude"``: RMS above ``rms_ratio`` × or below 1/``rms_ratio`` × the median RMS
    (a noisy or a disconnected electrode). ``"correlation"``: median correlation with
    the layout's 8-neighbourhood below ``min_correlation``, judged only on a grid
    whose median of these medians is at least ``2 · min_correlation`` [DEFAULT]: a
    grid dominated by uncorrelated noise, such as the generator's at 20 dB (neighbour
    correlations -0.03 to 0.4, median 0.15), cannot tell a bad channel by
    correlation. Needs the layout; a channel without a neighbour is not judged.
    """
    m = y.shape[1]
    rms = np.sqrt(np.mean(y * y, axis=0))
    med = float(np.median(rms))
    out: dict[int, str] = {}
    if med > 0:
        for c in np.flatnonzero((rms > rms_ratio * med) | (rms < med / rms_ratio)):
            out[int(c)] = "amplitude"
    if layout is not None and layout.n_channels == m:
        ok = rms > 0
        yn = np.zeros_like(y)
        yn[:, ok] = (y[:, ok] - y[:, ok].mean(axis=0)) / (rms[ok] * math.sqrt(y.shape[0]))
        corr = yn.T @ yn
        e = layout.electrodes
        med = np.full(m, np.nan)
        for c in range(m):
            if c in out:
                continue
            d = np.abs(e - e[c]).max(axis=1)
            nb = np.flatnonzero((d == 1) & ok)
            nb = np.array([j for j in nb if j not in out], dtype=np.int64)
            if nb.size:
                med[c] = float(np.median(corr[c, nb]))
        judged = med[np.isfinite(med)]
        if judged.size >= 3 and float(np.median(judged)) >= 2.0 * min_correlation:
            for c in np.flatnonzero(np.isfinite(med) & (med < min_correlation)):
                out[int(c)] = "correlation"
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class Preprocessed:
    """The pre-processed grid signal.

    Attributes
    ----------
    y : (n_samples, n_kept) V, filtered signal of the kept channels.
    excluded : channel indices left out (within the grid).
    flags : {channel: reason} for the excluded channels.
    mains : Hz, the mains frequency notched, or None.
    """

    y: FloatArray
    excluded: tuple[int, ...]
    flags: Mapping[int, str]
    mains: float | None


def preprocess_grid(x: FloatArray, sample_rate: float, settings: DecompositionSettings,
                    grid: str, layout: GridLayout | None = None) -> Preprocessed:
    """Check, exclude saturated and bad channels, band-pass, notch (module docstring, step 1).

    Raises
    ------
    CarpusError
        Non-finite samples (naming the channels), or every channel excluded.
    """
    bad = ~np.isfinite(x)
    if np.any(bad):
        chans = np.flatnonzero(bad.any(axis=0))
        raise CarpusError(
            f"grid {grid!r}: {int(bad.sum())} NaN or infinite sample(s) in channel(s) "
            f"{', '.join(map(str, chans[:10]))}{' ...' if chans.size > 10 else ''}; "
            "interpolate or remove them before decomposing")
    m = x.shape[1]
    sat = _saturated(x, settings.saturation_fraction)
    flags: dict[int, str] = {int(c): ("flat" if x[:, c].max() == x[:, c].min() else "saturated")
                             for c in np.flatnonzero(sat)}
    if flags:
        warnings.warn(f"grid {grid!r}: channel(s) {', '.join(map(str, sorted(flags)))} saturated "
                      "or flat; excluded from the decomposition", SaturatedChannelWarning,
                      stacklevel=3)
    if len(flags) == m:
        raise CarpusError(f"grid {grid!r}: every channel is saturated or flat")
    fs = float(sample_rate)
    y = np.array(x, dtype=np.float64)
    top = 0.45 * fs
    if settings.bandpass is not None:
        lo, hi = settings.bandpass
        top = min(hi, 0.45 * fs)
        sos = butter(2, (lo, top), btype="band", fs=fs, output="sos")
        y = sosfiltfilt(sos, y, axis=0)
    mains: float | None = None
    if settings.notch == "auto":
        keep = np.setdiff1d(np.arange(m), list(flags))
        mains, _ = detect_mains(y[:, keep], fs, settings.notch_ratio)
    elif settings.notch is not None:
        mains = float(settings.notch)  # type: ignore[arg-type]
    if mains is not None:
        y = _notch(y, fs, mains, top, settings.notch_q)
    if settings.bad_channels:
        keep = np.setdiff1d(np.arange(m), list(flags))
        sub = None
        if layout is not None and layout.n_channels == m:
            sub = GridLayout(name=layout.name, n_rows=layout.n_rows, n_cols=layout.n_cols,
                             ied=layout.ied, electrodes=layout.electrodes[keep])
        more = {int(keep[c]): r for c, r in bad_channels(
            y[:, keep], sub, settings.bad_rms_ratio, settings.bad_correlation).items()}
        if more:
            warnings.warn(f"grid {grid!r}: channel(s) "
                          f"{', '.join(f'{c} ({r})' for c, r in sorted(more.items()))} flagged "
                          "as bad; excluded from the decomposition", BadChannelWarning,
                          stacklevel=3)
            flags.update(more)
    if len(flags) == m:
        raise CarpusError(f"grid {grid!r}: every channel is saturated, flat or bad")
    excluded = tuple(sorted(flags))
    kept = np.ones(m, dtype=bool)
    kept[list(excluded)] = False
    return Preprocessed(y=y[:, kept], excluded=excluded, flags=dict(sorted(flags.items())),
                        mains=mains)


def preprocess(x: FloatArray, sample_rate: float, settings: DecompositionSettings, grid: str,
               layout: GridLayout | None = None) -> tuple[FloatArray, tuple[int, ...]]:
    """:func:`preprocess_grid` as (filtered (n, m_kept), excluded channel indices)."""
    p = preprocess_grid(x, sample_rate, settings, grid, layout)
    return p.y, p.excluded


def extend(x: FloatArray, extension: int, dtype: type = np.float32) -> NDArray:
    """Extended signal ``(m·R, n)``: row ``r·m + i`` is channel i delayed by r samples.

    Parameters
    ----------
    x : (n, m) signal.  extension : R ≥ 1.
    The first ``r`` samples of the delayed copies are zero.
    """
    n, m = x.shape
    out = np.zeros((m * extension, n), dtype=dtype)
    xt = x.T.astype(dtype)
    for r in range(extension):
        out[r * m:(r + 1) * m, r:] = xt[:, : n - r]
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class Whitening:
    """Whitened extended data.

    Attributes
    ----------
    z : (k, n) float32 whitened signal, ``E[z zᵀ] ≈ I``.
    eigenvalues : (k,) kept eigenvalues of the extended covariance (descending).
    n_discarded : eigenvalues dropped by the regularisation.
    """

    z: NDArray[np.float32]
    eigenvalues: FloatArray
    n_discarded: int


def whiten(xe: NDArray) -> Whitening:
    """ZCA-free PCA whitening of the extended signal ``xe`` (d, n) via ``eigh``.

    Eigenvalues below the mean of the smallest half are discarded (Negro et al.
    2016), which also removes the rank deficiency of the zero-padded edges.
    """
    d, n = xe.shape
    xe = xe - xe.mean(axis=1, keepdims=True)
    cov = (xe @ xe.T).astype(np.float64) / n
    lam, vec = np.linalg.eigh(cov)
    lam, vec = lam[::-1], vec[:, ::-1]
    lam = np.maximum(lam, 0.0)
    floor = float(lam[d // 2:].mean()) if d > 1 else 0.0
    keep = lam > max(floor, lam[0] * 1e-10)
    keep[0] = True
    w = (vec[:, keep] / np.sqrt(lam[keep])).T.astype(np.float32)
    z = w @ xe
    return Whitening(z=z, eigenvalues=lam[keep], n_discarded=int(np.sum(~keep)))


def _g(contrast: Contrast, s: NDArray) -> tuple[NDArray, NDArray]:
    if contrast is Contrast.SKEW:
        return s * s, 2.0 * s
    if contrast is Contrast.KURTOSIS:
        return s * s * s, 3.0 * s * s
    t = np.tanh(s)
    return t, 1.0 - t * t


def _fixed_point(z: NDArray[np.float32], w: NDArray, basis: NDArray, s: DecompositionSettings
                 ) -> NDArray:
    """Batched fixed-point iterations; rows of ``w`` (b, k), orthogonal to ``basis`` (p, k).

    A row stops iterating once it has converged (``|1 − |wᵀw_old|| < tolerance``); the
    rows still iterating are kept orthogonal to the converged ones and symmetrically
    decorrelated among themselves.
    """
    n = z.shape[1]

    def project(v: NDArray, fixed: NDArray) -> NDArray:
        for bb in (basis, fixed):
            if bb.shape[0]:
                v = v - (v @ bb.T) @ bb
        u, _, vt = np.linalg.svd(v, full_matrices=False)
        return u @ vt

    w = project(w.astype(np.float32), np.zeros((0, w.shape[1]), dtype=np.float32))
    active = np.ones(w.shape[0], dtype=bool)
    for _ in range(s.max_fixed_point):
        wa = w[active]
        src = wa @ z                                          # (b_active, n)
        g, gp = _g(s.contrast, src)
        # z (k, n) @ gᵀ (n, b): 3-4x faster in OpenBLAS than g @ zᵀ for long n
        new = (z @ np.ascontiguousarray(g.T)).T / n - gp.mean(axis=1)[:, None] * wa
        if not np.all(np.isfinite(new)):
            break
        new = project(new.astype(np.float32), w[~active])
        change = np.abs(1.0 - np.abs(np.sum(new * wa, axis=1)))
        w[active] = new
        idx = np.flatnonzero(active)
        active[idx[change < s.tolerance]] = False
        if not active.any():
            break
    return w


def detect_spikes(source: NDArray, sample_rate: float, min_interval: float,
                  method: SilMethod | str = SilMethod.SQUARED
                  ) -> tuple[IntArray, float, FloatArray, tuple[float, float, float]]:
    """Peaks of ``source`` split into spikes and noise by two-class k-means; the SIL.

    Parameters
    ----------
    source : (n,) the source ``s`` (spikes pointing up).
    sample_rate : Hz.  min_interval : s, minimum distance between peaks.
    method : :class:`SilMethod`; ``"squared"``/``"squared_all"`` cluster the peaks of
        ``q = s·|s|``, ``"abs"`` the positive peaks' amplitudes ``|s|``.

    Returns
    -------
    (spikes (n_spikes,) int, sil, clustered peak values (n_peaks,), (threshold, c_low, c_high)).
    """
    method = SilMethod(method)
    s = np.asarray(source, dtype=np.float64)
    dist = max(1, int(round(min_interval * sample_rate)))
    if method is SilMethod.ABS:
        peaks, _ = find_peaks(s, distance=dist)
        peaks = peaks[s[peaks] > 0]
        if peaks.size < 3:
            return np.zeros(0, dtype=np.int64), 0.0, np.zeros(0), (math.inf, 0.0, 0.0)
        amp = np.abs(s[peaks])
        thr, lo, hi = two_class_split(amp)
        spikes = peaks[amp > thr].astype(np.int64)
        return spikes, silhouette(amp, thr, lo, hi), amp, (thr, lo, hi)
    q = s * np.abs(s)
    peaks, _ = find_peaks(q, distance=dist)
    if peaks.size < 3:
        return np.zeros(0, dtype=np.int64), 0.0, np.zeros(0), (math.inf, 0.0, 0.0)
    v = q[peaks]
    thr, lo, hi = two_class_split(v)
    spikes = peaks[v > thr].astype(np.int64)
    sil = silhouette_squared(q, spikes, peaks if method is SilMethod.SQUARED else None)
    return spikes, sil, v, (thr, lo, hi)


def source_quality(source: NDArray, spikes: IntArray, sample_rate: float
                   ) -> tuple[float, float, float]:
    """(PNR dB, rate Hz, ISI CoV) of a source and its spikes."""
    t = spikes / sample_rate
    return pulse_to_noise(source, spikes), discharge_rate(t), isi_cov(t)


def _orient(src: NDArray) -> float:
    """Sign that gives the source a positive skewness (spikes point up)."""
    c = src.astype(np.float64)
    c = c - c.mean()
    return 1.0 if float(np.mean(c ** 3)) >= 0 else -1.0


def _duplicate(spikes: IntArray, known: list[IntArray], fs: float, s: DecompositionSettings
               ) -> bool:
    if spikes.size == 0:
        return False
    t = spikes / fs
    return any(rate_of_agreement(k / fs, t, fs, max_lag=s.duplicate_lag).roa >= s.duplicate_roa
               for k in known)


def _cov(spikes: IntArray, fs: float) -> float:
    if spikes.size < 3:
        return math.inf
    c = isi_cov(spikes / fs)
    return c if math.isfinite(c) else math.inf


def _refine_batch(z: NDArray[np.float32], w: NDArray, fs: float, s: DecompositionSettings,
                  known: list[IntArray]
                  ) -> list[tuple[NDArray, IntArray, float, NDArray[np.float32]] | None]:
    """CKC refinement of the rows of ``w`` together (one matrix product per step).

    A row whose discharges match a ``known`` unit is dropped (None) at once.
    """
    src = w @ z
    out: list[list | None] = []
    cov: list[float] = []
    active: list[int] = []
    for i in range(w.shape[0]):
        sign = _orient(src[i])
        wi, si = sign * w[i], sign * src[i]
        spikes, sil, _, _ = detect_spikes(si, fs, s.min_interval, s.sil_method)
        if s.refinement_steps and _duplicate(spikes, known, fs, s):
            out.append(None)
            cov.append(math.inf)
            continue
        out.append([wi, spikes, sil, si])
        cov.append(_cov(spikes, fs))
        if spikes.size >= 3:
            active.append(i)
    for _ in range(s.refinement_steps):
        if not active:
            break
        rows = []
        for i in active:
            wn = z[:, out[i][1]].mean(axis=1)  # type: ignore[index]
            nrm = float(np.linalg.norm(wn))
            rows.append(wn / nrm if nrm > 0 else wn)
        wn = np.stack(rows).astype(np.float32)
        sn = wn @ z
        still = []
        for r, i in enumerate(active):
            if not float(np.linalg.norm(wn[r])) > 0:
                continue
            sp, sil, _, _ = detect_spikes(sn[r], fs, s.min_interval, s.sil_method)
            c = _cov(sp, fs)
            if not c < cov[i]:
                continue
            if _duplicate(sp, known, fs, s):
                out[i] = None
                continue
            out[i] = [wn[r], sp, sil, sn[r]]
            cov[i] = c
            if sp.size >= 3:
                still.append(i)
        active = still
    return [None if o is None else (o[0], o[1], float(o[2]), o[3]) for o in out]


def _muap(y: FloatArray, spikes: IntArray, half: int, kept: NDArray[np.bool_]) -> FloatArray:
    n = y.shape[0]
    ok = spikes[(spikes >= half) & (spikes < n - half)]
    out = np.zeros((2 * half, kept.size))
    if ok.size:
        idx = ok[:, None] + np.arange(-half, half)[None, :]
        out[:, kept] = y[idx].mean(axis=0)
    return out


def _accepted(sil: float, pnr: float, s: DecompositionSettings) -> bool:
    a, b = sil >= s.sil_threshold, pnr >= s.pnr_threshold
    return {Acceptance.SIL: a, Acceptance.PNR: b, Acceptance.EITHER: a or b,
            Acceptance.BOTH: a and b}[s.accept]


@dataclass(slots=True)
class _Search:
    """Mutable state of one grid's search (local to :func:`_decompose_grid`)."""

    activity: NDArray
    free: NDArray[np.bool_]
    pool: IntArray
    ptr: int = 0


def _starts(st: _Search, b: int, s: DecompositionSettings, rng: np.random.Generator) -> list[int]:
    out: list[int] = []
    r = s.extension
    if s.restart is Restart.ACTIVITY:
        while len(out) < b and st.ptr < st.pool.size:
            i = int(st.pool[st.ptr])
            st.ptr += 1
            if st.free[i]:
                out.append(i)
                st.free[max(0, i - r): i + r + 1] = False
        return out
    cand = st.pool[st.free[st.pool]]
    while len(out) < b and cand.size:
        i = int(cand[rng.integers(cand.size)])
        out.append(i)
        st.free[max(0, i - r): i + r + 1] = False
        cand = cand[st.free[cand]]
    return out


def _decompose_grid(x: FloatArray, fs: float, grid: str, s: DecompositionSettings,
                    progress: Progress | None, done0: int, total: int, t0: float,
                    layout: GridLayout | None = None, found0: int = 0
                    ) -> tuple[list[MotorUnit], Preprocessed, int, str]:
    n, m = x.shape
    need = int(math.ceil(s.min_samples_per_dim * s.extension * m))
    if n < need or n <= s.extension:
        raise CarpusError(
            f"grid {grid!r}: recording too short for the extension factor: {n} samples "
            f"({n / fs:.3g} s), need at least {need} ({need / fs:.3g} s) for R = {s.extension} "
            f"with {m} channels; use a longer recording or a smaller extension")
    pre = preprocess_grid(x, fs, s, grid, layout)
    y = pre.y
    kept = np.ones(m, dtype=bool)
    kept[list(pre.excluded)] = False
    scale = float(np.std(y))
    wh = whiten(extend(y / (scale if scale > 0 else 1.0), s.extension))
    z = wh.z
    k = z.shape[0]
    activity = np.einsum("ij,ij->j", z, z)
    order = np.argsort(activity)[::-1]
    if s.restart is Restart.RANDOM:
        order = order[: max(1, int(math.ceil(s.start_fraction * n)))]
    st = _Search(activity=activity, free=np.ones(n, dtype=bool), pool=order)
    rng = np.random.default_rng(s.seed)
    accepted_w = np.zeros((0, k), dtype=np.float32)
    every_w = np.zeros((0, k), dtype=np.float32)
    accepted: list[tuple[float, IntArray, NDArray, float]] = []
    tried = 0
    since_new = 0
    reason = f"{s.iterations} candidates"
    while tried < s.iterations:
        basis = accepted_w if s.deflation is Deflation.ACCEPTED else every_w
        b = min(s.batch, s.iterations - tried, k - basis.shape[0] - 1)
        if b < 1:
            reason = "whitened dimensions exhausted"
            break
        starts = _starts(st, b, s, rng)
        if not starts:
            reason = "start points exhausted"
            break
        w = _fixed_point(z, z[:, starts].T, basis, s)
        every_w = np.concatenate([every_w, w.astype(np.float32)], axis=0)
        known = [a[1] for a in accepted]
        new = 0
        for res in _refine_batch(z, w, fs, s, known):
            if res is None:
                continue
            wr, spikes, sil, src = res
            if spikes.size < s.min_discharges:
                continue
            if spikes.size > 1 and np.median(np.diff(spikes)) < fs / s.max_rate:
                continue
            hi = float(np.mean(src[spikes])) or 1.0
            pnr = pulse_to_noise(src / hi, spikes)
            if not _accepted(sil, pnr, s):
                continue
            if _duplicate(spikes, [a[1] for a in accepted], fs, s):
                # the same unit found twice in this batch: keep the better one
                j = next(j for j, a in enumerate(accepted)
                         if _duplicate(spikes, [a[1]], fs, s))
                if sil > accepted[j][0]:
                    accepted[j] = (sil, spikes, src, pnr)
                continue
            accepted.append((sil, spikes, src, pnr))
            accepted_w = np.concatenate([accepted_w, wr[None, :].astype(np.float32)], axis=0)
            r = 2 * s.extension if s.peel is None else s.peel
            for i in spikes:                              # peel-off of the start pool
                st.free[max(0, int(i) - r): int(i) + r + 1] = False
            new += 1
        tried += len(starts)
        since_new = 0 if new else since_new + len(starts)
        if progress is not None:
            progress(done0 + tried, total,
                     {"accepted": found0 + len(accepted), "grid": grid, "found": len(accepted)})
        if s.patience and since_new >= s.patience:
            reason = f"no new unit in {since_new} candidates"
            break
    # duplicates: keep the higher SIL
    accepted.sort(key=lambda a: -a[0])
    units: list[MotorUnit] = []
    for sil, spikes, src, _ in accepted:
        if any(rate_of_agreement(u.samples / fs, spikes / fs, fs,
                                 max_lag=s.duplicate_lag).roa >= s.duplicate_roa
               for u in units):
            continue
        hi = float(np.mean(src[spikes])) or 1.0
        src = (src / hi).astype(np.float32)
        pnr, rate, cov = source_quality(src, spikes, fs)
        units.append(MotorUnit(grid=grid, samples=spikes, times=t0 + spikes / fs, sil=float(sil),
                               pnr=pnr, rate=rate, cov=cov, source=src,
                               muap=_muap(y, spikes, int(round(0.025 * fs)), kept)))
    return units, pre, tried, reason


def decompose(recording: HDEMGRecording, settings: DecompositionSettings | None = None, *,
              grids: tuple[str, ...] | None = None, progress: Progress | None = None
              ) -> DecompositionResult:
    """Decompose each grid of ``recording`` into motor-unit discharges.

    Parameters
    ----------
    recording : the HD-EMG recording (V).
    settings : :class:`DecompositionSettings`.
    grids : grids to decompose (default all).
    progress : optional ``progress(done, total, info)`` (:class:`carpus.status.ProgressCallback`)
        called after each batch: ``done`` of ``total`` candidates over all grids (a grid
        that stops early skips the rest of its ``iterations``); ``info`` holds
        ``"accepted"`` (units so far, all grids; before the final duplicate check),
        ``"grid"`` (the current grid) and ``"found"`` (its units so far).

    Returns
    -------
    DecompositionResult
        Possibly with no unit (then a :class:`NoMotorUnitsWarning` is issued).

    Raises
    ------
    CarpusError
        NaN samples, a recording too short for the extension factor, unknown grids.
    """
    s = settings or DecompositionSettings()
    names = grids or recording.grids
    for g in names:
        recording.channel_slice(g)
    fs = recording.sample_rate
    units: list[MotorUnit] = []
    excluded: dict[str, tuple[int, ...]] = {}
    flags: dict[str, dict[int, str]] = {}
    mains: dict[str, float | None] = {}
    elapsed: dict[str, float] = {}
    cands: dict[str, int] = {}
    reasons: dict[str, str] = {}
    total = s.iterations * len(names)
    for i, g in enumerate(names):
        t = time.perf_counter()
        u, pre, tried, why = _decompose_grid(recording.grid_data(g), fs, g, s, progress,
                                             i * s.iterations, total, recording.t0,
                                             recording.layout(g), found0=len(units))
        units.extend(u)
        excluded[g] = pre.excluded
        flags[g] = dict(pre.flags)
        mains[g] = pre.mains
        cands[g] = tried
        reasons[g] = why
        elapsed[g] = time.perf_counter() - t
        if not u:
            warnings.warn(f"grid {g!r}: no motor unit accepted ({s.accept}: SIL >= "
                          f"{s.sil_threshold}, PNR >= {s.pnr_threshold} dB)",
                          NoMotorUnitsWarning, stacklevel=2)
    return DecompositionResult(units=tuple(units), grids=tuple(names), sample_rate=fs,
                         n_samples=recording.n_samples, t0=recording.t0,
                         excluded_channels=excluded, channel_flags=flags, mains=mains,
                         elapsed=elapsed, candidates=cands, stop_reason=reasons, settings=s)


def __getattr__(name: str) -> object:
    if name == "Decomposition":
        warnings.warn("carpus.emg.hdemg.decompose.Decomposition is deprecated; use "
                      "DecompositionResult (issue 14: results are named *Result)",
                      DeprecationWarning, stacklevel=2)
        return DecompositionResult
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
