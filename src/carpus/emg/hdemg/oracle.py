"""Which generated motor units are *detectable*: the minimum-variance oracle (HDEMG spec).

Not every active unit can be found: deep, small or lateral units hide under the
noise or under bigger units. The oracle gives each true unit its best linear
filter on the extended signal, ``w = C⁻¹ h`` with ``h`` the unit's extended MUAP
(the minimum-variance, or matched, filter; Holobar & Zazula 2007). In the whitened
space ``z = W x̃`` of the decomposition that filter is ``W h``, the spike-triggered
average of ``z`` at the true discharges, at the delay where its norm is largest.
The filter's source then goes through the same peak detection and |s| two-class
clustering as the decomposition; the unit is *detectable* if the result reaches
RoA ≥ ``min_roa`` (0.9) against the truth. The decomposition is scored against this
set, not against every active unit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from carpus.emg.hdemg.accuracy import rate_of_agreement
from carpus.emg.hdemg.decompose import (
    DecompositionSettings,
    _orient,
    detect_spikes,
    extend,
    preprocess,
    whiten,
)
from carpus.emg.hdemg.generator import SyntheticHDEMG
from carpus.emg.hdemg.quality import pulse_to_noise

__all__ = ["OracleUnit", "detectable_units"]


@dataclass(frozen=True, slots=True, kw_only=True)
class OracleUnit:
    """The oracle's result for one true unit.

    Attributes
    ----------
    unit : index in the pool.  n_discharges : true discharges.
    roa : RoA of the oracle filter's discharges with the truth.
    sil : SIL of the oracle source.  pnr : dB, PNR of the oracle source at the true
    discharges (how far its spikes stand above the background).
    detectable : ``roa >= min_roa``.
    """

    unit: int
    n_discharges: int
    roa: float
    sil: float
    pnr: float
    detectable: bool


def detectable_units(synthetic: SyntheticHDEMG, group: str,
                     settings: DecompositionSettings | None = None, *, min_roa: float = 0.9,
                     min_discharges: int = 10) -> tuple[OracleUnit, ...]:
    """Run the oracle on every active unit of ``group`` (pre-processing as ``decompose``).

    Returns one :class:`OracleUnit` per unit with at least ``min_discharges``
    discharges.
    """
    import warnings

    s = settings or DecompositionSettings()
    rec = synthetic.recording
    fs = rec.sample_rate
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        y, _ = preprocess(rec.grid_data(group), fs, s, group, rec.layout(group))
    scale = float(np.std(y))
    z = whiten(extend(y / (scale if scale > 0 else 1.0), s.extension)).z
    n = z.shape[1]
    window = synthetic.muaps[group].shape[1]
    lags = np.arange(-synthetic.pre, window - synthetic.pre + s.extension)
    out = []
    for j, times in enumerate(synthetic.discharges.units[group]):
        if times.size < min_discharges:
            continue
        k = np.round((times - rec.t0) * fs).astype(np.int64)
        best, h, at = -1.0, None, k
        for lag in lags:
            kk = k + lag
            kk = kk[(kk >= 0) & (kk < n)]
            if kk.size == 0:
                continue
            v = z[:, kk].mean(axis=1)
            nv = float(v @ v)
            if nv > best:
                best, h, at = nv, v, kk
        src = h @ z
        src = _orient(src) * src
        spikes, sil, _, _ = detect_spikes(src, fs, s.min_interval, s.sil_method)
        roa = rate_of_agreement(times, spikes / fs + rec.t0, fs).roa
        pnr = pulse_to_noise(src, at)
        out.append(OracleUnit(unit=j, n_discharges=int(times.size), roa=roa, sil=sil, pnr=pnr,
                              detectable=roa >= min_roa))
    return tuple(out)
