"""Quality metrics of a decomposed source: SIL, PNR, discharge rate and its CoV.

Definitions used throughout carpus (they differ between tools and tool versions;
see the module docs):

* **SIL** (silhouette, Negro et al. 2016, J. Neural Eng. 13:026027): the peaks of the source are split into a *spike* and a *noise*
  class by two-class k-means on their amplitude ``a = |s|``. With ``c_spike`` and
  ``c_noise`` the class centroids and the sums over the spike-class peaks
  ``D_w = Σ |a − c_spike|`` and ``D_b = Σ |a − c_noise|``,
  ``SIL = (D_b − D_w) / max(D_w, D_b)`` ∈ [−1, 1]; 1 is a perfectly separated train.
* **SIL, the field's definition** (:func:`silhouette_squared`; Negro et al. 2016 and their
  MATLAB code, MUedit, openhdemg's ``compute_sil``): the source is squared keeping its
  sign, ``q = s·|s|``; its peaks over the whole source (minimum distance
  ``min_interval``) are split by two-class k-means on ``q``; with squared distances
  ``W = Σ_spikes (q − c_spike)²`` and ``B = Σ_spikes (q − c_noise)²``,
  ``SIL = (B − W) / max(B, W)``. The noise centroid is that of the other *peaks*
  (openhdemg ≥ 0.2, ``compute_on_peaks_only=True``, and Negro's code) or, with
  ``noise="all"``, of every other sample (openhdemg < 0.2). It reads higher than the
  |s| variant on the same source (squared distances, squared amplitudes).
* **SIL, carpus's earlier variant** (:func:`silhouette`): the same split on ``a = |s|``
  with absolute distances ``D_w = Σ |a − c_spike|``, ``D_b = Σ |a − c_noise|``.
* **PNR** (pulse-to-noise ratio, Holobar et al. 2014, J. Neural Eng. 11:016008):
  ``PNR = 10 log10( mean_{k ∈ spikes} s_k² / mean_{k ∉ spikes} s_k² )`` dB on the
  linear source ``s``; PNR ≥ 30 dB corresponded to > 90 % sensitivity there.
* **Discharge rate** ``1 / mean(ISI)`` Hz and **CoV** ``std(ISI) / mean(ISI)``, over the
  inter-spike intervals shorter than ``max_isi`` (0.25 s [DEFAULT]): longer ones are
  pauses (de-recruitment) and would bias both.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["two_class_split", "silhouette", "silhouette_squared", "pulse_to_noise",
           "discharge_rate", "isi_cov"]

FloatArray = NDArray[np.float64]


def two_class_split(values: ArrayLike) -> tuple[float, float, float]:
    """Exact 1-D two-class k-means: ``(threshold, c_low, c_high)``.

    In 1-D the optimal 2-means partition is a threshold on the sorted values; every
    split is scored by its within-class sum of squares (cumulative sums, O(n log n)),
    so the result is the global optimum (Lloyd's algorithm may stop in a local one).
    Values ``> threshold`` form the high class. Fewer than two distinct values give
    ``(inf, mean, mean)`` (no high class).
    """
    a = np.sort(np.asarray(values, dtype=np.float64).ravel())
    n = a.size
    if n < 2 or a[0] == a[-1]:
        m = float(a.mean()) if n else 0.0
        return math.inf, m, m
    c1 = np.cumsum(a)
    c2 = np.cumsum(a * a)
    k = np.arange(1, n)                        # size of the low class
    s_lo, q_lo = c1[:-1], c2[:-1]
    s_hi, q_hi = c1[-1] - s_lo, c2[-1] - q_lo
    sse = (q_lo - s_lo ** 2 / k) + (q_hi - s_hi ** 2 / (n - k))
    i = int(np.argmin(sse))
    lo, hi = s_lo[i] / k[i], s_hi[i] / (n - k[i])
    return float(0.5 * (a[i] + a[i + 1])), float(lo), float(hi)


def silhouette(amplitudes: ArrayLike, threshold: float, c_low: float, c_high: float) -> float:
    """SIL of the spike class (see the module docstring); 0 if there is no spike class."""
    a = np.asarray(amplitudes, dtype=np.float64)
    spikes = a[a > threshold]
    if spikes.size == 0:
        return 0.0
    dw = float(np.sum(np.abs(spikes - c_high)))
    db = float(np.sum(np.abs(spikes - c_low)))
    den = max(dw, db)
    return (db - dw) / den if den > 0 else 0.0


def silhouette_squared(q: ArrayLike, spikes: ArrayLike, peaks: ArrayLike | None = None) -> float:
    """SIL as the field defines it (module docstring) on the signed square ``q = s·|s|``.

    Parameters
    ----------
    q : (n,) the signed squared source ``s·|s|``.
    spikes : (n_spikes,) int, sample indices of the spike class.
    peaks : (n_peaks,) int, every peak of ``q`` (the spikes among them); the noise
        centroid is the mean of the peaks that are not spikes. None: the mean of every
        sample that is not a spike (openhdemg < 0.2).

    Returns
    -------
    float
        SIL in [-1, 1]; 0 with no spike, 1 when no noise sample remains.
    """
    v = np.asarray(q, dtype=np.float64).ravel()
    k = np.asarray(spikes, dtype=np.int64).ravel()
    if k.size == 0:
        return 0.0
    if peaks is None:
        mask = np.ones(v.size, dtype=bool)
    else:
        mask = np.zeros(v.size, dtype=bool)
        mask[np.asarray(peaks, dtype=np.int64).ravel()] = True
    mask[k] = False
    if not mask.any():
        return 1.0
    spk = v[k]
    c_hi, c_lo = float(spk.mean()), float(v[mask].mean())
    within = float(np.sum((spk - c_hi) ** 2))
    between = float(np.sum((spk - c_lo) ** 2))
    den = max(within, between)
    return (between - within) / den if den > 0 else 0.0


def pulse_to_noise(source: ArrayLike, spikes: ArrayLike) -> float:
    """PNR in dB of ``source`` (n,) with spike sample indices ``spikes``; -inf if no spike."""
    s = np.asarray(source, dtype=np.float64)
    k = np.asarray(spikes, dtype=np.int64)
    if k.size == 0 or k.size >= s.size:
        return -math.inf
    mask = np.ones(s.size, dtype=bool)
    mask[k] = False
    num = float(np.mean(s[k] ** 2))
    den = float(np.mean(s[mask] ** 2))
    if den <= 0:
        return math.inf
    if num <= 0:
        return -math.inf
    return 10.0 * math.log10(num / den)


def _isi(times: ArrayLike, max_isi: float) -> FloatArray:
    t = np.sort(np.asarray(times, dtype=np.float64).ravel())
    d = np.diff(t)
    return d[(d > 0) & (d < max_isi)]


def discharge_rate(times: ArrayLike, max_isi: float = 0.25) -> float:
    """Mean discharge rate in Hz, ``1 / mean(ISI)`` over ISIs < ``max_isi`` s (0 if none)."""
    d = _isi(times, max_isi)
    return float(1.0 / d.mean()) if d.size else 0.0


def isi_cov(times: ArrayLike, max_isi: float = 0.25) -> float:
    """Coefficient of variation of the ISIs < ``max_isi`` s (nan with fewer than 2)."""
    d = _isi(times, max_isi)
    return float(d.std() / d.mean()) if d.size >= 2 else math.nan
