"""Convolutive blind source separation of HD-EMG into motor-unit discharges.

The method of Negro et al. (2016, J. Neural Eng. 13:026027), in the CKC / FastICA
family (Holobar & Zazula 2007), applied to each grid separately:

1. **Pre-processing**: non-finite samples are refused; saturated (clipped) or flat
   channels are excluded with a :class:`SaturatedChannelWarning`; zero-phase
   band-pass (20–500 Hz, 2nd order, [DEFAULT]).
2. **Extension** by ``R`` delayed copies, ``x̃(n) = [x(n), x(n−1), …, x(n−R+1)]``
   (R = 16 [DEFAULT], Negro's rule ``R·m ≈ 1000``).
3. **Whitening** ``z = D^{-1/2} Eᵀ x̃`` from the eigen-decomposition (``eigh``) of
   the covariance of ``x̃``; eigenvalues below the mean of the smallest half are
   discarded (Negro's regularisation).
4. **Fixed-point iterations** ``w ← E[z g(wᵀz)] − E[g′(wᵀz)] w`` (Hyvärinen 1999),
   with ``g`` from the contrast ``G`` (skewness ``G = s³/3`` [DEFAULT], log-cosh,
   kurtosis), orthogonalised against every earlier separation vector (deflation),
   initialised at the samples of largest activity ``‖z(n)‖²``.
5. **Peak detection** on the source ``s = wᵀz`` (sign chosen by skewness), then
   **two-class clustering of the peak amplitudes |s|** (exact 1-D k-means): the
   high class are the discharges. Clustering on |s| and not on s² keeps the small
   discharges (HDEMG spec).
6. **Refinement**: ``w ← mean z(spikes)`` (the CKC update) while the CoV of the
   inter-spike intervals decreases.
7. Units with SIL ≥ ``sil_threshold`` (0.9) are accepted; **duplicates** (RoA ≥ 0.3
   after a lag search, the same unit locked at another delay) are removed, keeping
   the higher SIL.

Several candidate vectors are iterated together (``batch``) with symmetric
decorrelation inside the batch, so the products are matrix–matrix (BLAS-3); each
candidate is still orthogonal to all earlier ones, as in the deflation scheme.

Departures from the published method
------------------------------------
Batched fixed-point iterations (above); peak amplitudes clustered on |s| instead
of ``s|s|``; float32 whitened data (halves memory and time; the covariance and
its eigen-decomposition are float64).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, find_peaks, sosfiltfilt

from carpus.emg.neural import MotorUnitDischarges
from carpus.errors import CarpusError

from carpus.emg.hdemg.accuracy import rate_of_agreement
from carpus.emg.hdemg.layout import HDEMGRecording
from carpus.emg.hdemg.quality import (
    discharge_rate,
    isi_cov,
    pulse_to_noise,
    silhouette,
    two_class_split,
)

__all__ = ["Contrast", "DecompositionSettings", "MotorUnit", "Decomposition",
           "SaturatedChannelWarning", "NoMotorUnitsWarning", "decompose", "preprocess",
           "extend", "whiten", "Whitening", "detect_spikes", "source_quality"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

Progress = Callable[[int, int, int], None]


class SaturatedChannelWarning(UserWarning):
    """A channel is saturated (clipped) or flat and was excluded from the decomposition."""


class NoMotorUnitsWarning(UserWarning):
    """The decomposition of a grid accepted no motor unit (the result is empty but valid)."""


class Contrast(StrEnum):
    """Contrast function ``G`` of the fixed-point iteration."""

    SKEW = "skew"        # G = s³/3, g = s², g' = 2s (Negro et al. 2016)
    LOGCOSH = "logcosh"  # G = log cosh s, g = tanh s, g' = 1 − tanh² s
    KURTOSIS = "kurtosis"  # G = s⁴/4, g = s³, g' = 3s²


@dataclass(frozen=True, slots=True, kw_only=True)
class DecompositionSettings:
    """Settings of :func:`decompose` (per grid; [DEFAULT] unless cited).

    Attributes
    ----------
    extension : R, delayed copies per channel (16; Negro et al. 2016: R·m ≈ 1000).
    iterations : candidate sources per grid (200; the spec's 150–300).
    batch : candidates iterated together (16).
    max_fixed_point : fixed-point steps per batch (30).  tolerance : convergence of ``|wᵀw_old|``.
    contrast : :class:`Contrast`.
    sil_threshold : accept a unit with SIL ≥ this (0.9, Negro et al. 2016).
    min_interval : s, minimum distance between detected peaks (10 ms).
    min_discharges : a unit needs at least this many discharges (10).
    max_rate : Hz, a unit whose median rate exceeds this is rejected (80).
    refinement_steps : CKC refinement steps at most (10).
    bandpass : (low, high) Hz or None.
    duplicate_roa : RoA (after the lag search) above which two units are one (0.3).
    duplicate_lag : s, lag window of the duplicate search (0.05).
    saturation_fraction : a channel with at least this fraction of its samples at its
        extreme values is saturated (0.001).
    min_samples_per_dim : the recording needs ``n ≥ this · R · m`` samples (3).
    seed : random seed (used only to break ties in initialisation).
    """

    extension: int = 16
    iterations: int = 200
    batch: int = 16
    max_fixed_point: int = 30
    tolerance: float = 1e-4
    contrast: Contrast = Contrast.SKEW
    sil_threshold: float = 0.9
    min_interval: float = 0.010
    min_discharges: int = 10
    max_rate: float = 80.0
    refinement_steps: int = 10
    bandpass: tuple[float, float] | None = (20.0, 500.0)
    duplicate_roa: float = 0.3
    duplicate_lag: float = 0.05
    saturation_fraction: float = 0.001
    min_samples_per_dim: float = 3.0
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "contrast", Contrast(self.contrast))
        for name in ("extension", "iterations", "batch", "max_fixed_point", "min_discharges",
                     "refinement_steps"):
            v = getattr(self, name)
            if int(v) != v or v < (0 if name == "refinement_steps" else 1):
                raise CarpusError(f"DecompositionSettings.{name} must be a positive integer; "
                                  f"got {v!r}")
        if not -1 <= self.sil_threshold <= 1:
            raise CarpusError(f"sil_threshold must lie in [-1, 1]; got {self.sil_threshold}")
        if self.bandpass is not None and not 0 < self.bandpass[0] < self.bandpass[1]:
            raise CarpusError(f"bandpass must be (low, high) with 0 < low < high; "
                              f"got {self.bandpass}")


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
class Decomposition:
    """Result of :func:`decompose`.

    Attributes
    ----------
    units : accepted units, grid by grid, in order of decreasing SIL within a grid.
    grids : grid names of the recording.
    sample_rate : Hz.  n_samples : samples of the recording.  t0 : s.
    excluded_channels : grid → channel indices (within the grid) left out.
    elapsed : grid → s of wall time.
    candidates : grid → candidate sources tried.
    settings : the settings used.
    """

    units: tuple[MotorUnit, ...]
    grids: tuple[str, ...]
    sample_rate: float
    n_samples: int
    t0: float = 0.0
    excluded_channels: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    elapsed: Mapping[str, float] = field(default_factory=dict)
    candidates: Mapping[str, int] = field(default_factory=dict)
    settings: DecompositionSettings = field(default_factory=DecompositionSettings)

    @property
    def n_units(self) -> int:
        """Number of accepted units."""
        return len(self.units)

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


def preprocess(x: FloatArray, sample_rate: float, settings: DecompositionSettings, grid: str
               ) -> tuple[FloatArray, tuple[int, ...]]:
    """Check, exclude bad channels, band-pass; returns (filtered (n, m_kept), excluded).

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
    sat = _saturated(x, settings.saturation_fraction)
    excluded = tuple(int(i) for i in np.flatnonzero(sat))
    if excluded:
        warnings.warn(f"grid {grid!r}: channel(s) {', '.join(map(str, excluded))} saturated or "
                      "flat; excluded from the decomposition", SaturatedChannelWarning,
                      stacklevel=3)
    if len(excluded) == x.shape[1]:
        raise CarpusError(f"grid {grid!r}: every channel is saturated or flat")
    y = x[:, ~sat]
    if settings.bandpass is not None:
        lo, hi = settings.bandpass
        hi = min(hi, 0.45 * sample_rate)
        sos = butter(2, (lo, hi), btype="band", fs=sample_rate, output="sos")
        y = sosfiltfilt(sos, y, axis=0)
    return y, excluded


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
    """Batched fixed-point iterations; rows of ``w`` (b, k), orthogonal to ``basis`` (p, k)."""
    n = z.shape[1]

    def project(v: NDArray) -> NDArray:
        if basis.shape[0]:
            v = v - (v @ basis.T) @ basis
        u, _, vt = np.linalg.svd(v, full_matrices=False)
        return u @ vt

    w = project(w.astype(np.float32))
    for _ in range(s.max_fixed_point):
        src = w @ z                                           # (b, n)
        g, gp = _g(s.contrast, src)
        new = (g @ z.T) / n - gp.mean(axis=1)[:, None] * w
        if not np.all(np.isfinite(new)):
            break
        new = project(new.astype(np.float32))
        change = float(np.max(np.abs(1.0 - np.abs(np.sum(new * w, axis=1)))))
        w = new
        if change < s.tolerance:
            break
    return w


def detect_spikes(source: NDArray, sample_rate: float, min_interval: float
                  ) -> tuple[IntArray, float, FloatArray, tuple[float, float, float]]:
    """Peaks of ``source`` split into spikes and noise by 2-means on their amplitude.

    Returns ``(spikes, sil, peak_amplitudes, (threshold, c_low, c_high))``.
    """
    s = np.asarray(source, dtype=np.float64)
    dist = max(1, int(round(min_interval * sample_rate)))
    peaks, _ = find_peaks(s, distance=dist)
    peaks = peaks[s[peaks] > 0]
    if peaks.size < 3:
        return np.zeros(0, dtype=np.int64), 0.0, np.zeros(0), (math.inf, 0.0, 0.0)
    amp = np.abs(s[peaks])
    thr, lo, hi = two_class_split(amp)
    spikes = peaks[amp > thr].astype(np.int64)
    return spikes, silhouette(amp, thr, lo, hi), amp, (thr, lo, hi)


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


def _refine(z: NDArray[np.float32], w: NDArray, fs: float, s: DecompositionSettings
            ) -> tuple[NDArray, IntArray, float, NDArray[np.float32]]:
    src = w @ z
    sign = _orient(src)
    w, src = sign * w, sign * src
    spikes, sil, _, _ = detect_spikes(src, fs, s.min_interval)
    best = (w, spikes, sil, src)
    cov = isi_cov(spikes / fs) if spikes.size >= 3 else math.inf
    for _ in range(s.refinement_steps):
        if spikes.size < 3:
            break
        w_new = z[:, spikes].mean(axis=1)
        nrm = float(np.linalg.norm(w_new))
        if not nrm > 0:
            break
        w_new = w_new / nrm
        src_new = w_new @ z
        sp_new, sil_new, _, _ = detect_spikes(src_new, fs, s.min_interval)
        cov_new = isi_cov(sp_new / fs) if sp_new.size >= 3 else math.inf
        if not cov_new < cov:
            break
        w, spikes, sil, src, cov = w_new, sp_new, sil_new, src_new, cov_new
        best = (w, spikes, sil, src)
    return best


def _muap(y: FloatArray, spikes: IntArray, half: int, kept: NDArray[np.bool_]) -> FloatArray:
    n = y.shape[0]
    ok = spikes[(spikes >= half) & (spikes < n - half)]
    out = np.zeros((2 * half, kept.size))
    if ok.size:
        idx = ok[:, None] + np.arange(-half, half)[None, :]
        out[:, kept] = y[idx].mean(axis=0)
    return out


def _decompose_grid(x: FloatArray, fs: float, grid: str, s: DecompositionSettings,
                    progress: Progress | None, done0: int, total: int, t0: float
                    ) -> tuple[list[MotorUnit], tuple[int, ...], int]:
    n, m = x.shape
    need = int(math.ceil(s.min_samples_per_dim * s.extension * m))
    if n < need or n <= s.extension:
        raise CarpusError(
            f"grid {grid!r}: recording too short for the extension factor: {n} samples "
            f"({n / fs:.3g} s), need at least {need} ({need / fs:.3g} s) for R = {s.extension} "
            f"with {m} channels; use a longer recording or a smaller extension")
    y, excluded = preprocess(x, fs, s, grid)
    kept = np.ones(m, dtype=bool)
    kept[list(excluded)] = False
    scale = float(np.std(y))
    wh = whiten(extend(y / (scale if scale > 0 else 1.0), s.extension))
    z = wh.z
    k = z.shape[0]
    activity = np.einsum("ij,ij->j", z, z)
    order = np.argsort(activity)[::-1]
    used = np.zeros(n, dtype=bool)
    ptr = 0
    basis = np.zeros((0, k), dtype=np.float32)
    accepted: list[tuple[float, IntArray, NDArray]] = []
    tried = 0
    while tried < s.iterations and basis.shape[0] + 1 < k:
        b = min(s.batch, s.iterations - tried, k - basis.shape[0] - 1)
        starts = []
        while len(starts) < b and ptr < order.size:
            i = int(order[ptr])
            ptr += 1
            if not used[i]:
                starts.append(i)
                used[max(0, i - s.extension): i + s.extension + 1] = True
        if not starts:
            break
        w0 = z[:, starts].T
        w = _fixed_point(z, w0, basis, s)
        basis = np.concatenate([basis, w.astype(np.float32)], axis=0)
        for row in w:
            wr, spikes, sil, src = _refine(z, row, fs, s)
            if sil < s.sil_threshold or spikes.size < s.min_discharges:
                continue
            if spikes.size > 1 and np.median(np.diff(spikes)) < fs / s.max_rate:
                continue
            accepted.append((sil, spikes, src))
        tried += len(starts)
        if progress is not None:
            progress(done0 + tried, total, len(accepted))
    # duplicates: keep the higher SIL
    accepted.sort(key=lambda a: -a[0])
    units: list[MotorUnit] = []
    for sil, spikes, src in accepted:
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
    return units, excluded, tried


def decompose(recording: HDEMGRecording, settings: DecompositionSettings | None = None, *,
              grids: tuple[str, ...] | None = None, progress: Progress | None = None
              ) -> Decomposition:
    """Decompose each grid of ``recording`` into motor-unit discharges.

    Parameters
    ----------
    recording : the HD-EMG recording (V).
    settings : :class:`DecompositionSettings`.
    grids : grids to decompose (default all).
    progress : optional ``progress(done, total, n_found)`` called after each batch.

    Returns
    -------
    Decomposition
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
    elapsed: dict[str, float] = {}
    cands: dict[str, int] = {}
    total = s.iterations * len(names)
    for i, g in enumerate(names):
        t = time.perf_counter()
        u, ex, tried = _decompose_grid(recording.grid_data(g), fs, g, s, progress,
                                       i * s.iterations, total, recording.t0)
        units.extend(u)
        excluded[g] = ex
        cands[g] = tried
        elapsed[g] = time.perf_counter() - t
        if not u:
            warnings.warn(f"grid {g!r}: no motor unit reached SIL >= {s.sil_threshold}",
                          NoMotorUnitsWarning, stacklevel=2)
    return Decomposition(units=tuple(units), grids=tuple(names), sample_rate=fs,
                         n_samples=recording.n_samples, t0=recording.t0,
                         excluded_channels=excluded, elapsed=elapsed, candidates=cands,
                         settings=s)
