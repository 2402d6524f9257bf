"""Issue 19's goal on the real recording: OTB's reference units found with default settings.

The recording (vastus lateralis, 64 channels, 2048 Hz, 32.5 s; OTBioLab+ export shipped
with openhdemg, see ../shared/data/README.md) comes with a reference decomposition by
OTBioLab+ of 5 units, a subset of the active ones, so units not in the reference are
extras, not false units. To keep the suite fast the test decomposes a documented
12-s window of the plateau, 17–29 s on the recording's clock (5 s CPU per 2 s of
recording; all 5 reference units fire in it: 56, 82, 97, 134 and 128 discharges).
The full-file figures come from ``benchmarks/bench_hdemg.py``.

Measured on this window (commit of this file): reference units 1–4 at RoA 1.000,
0.969, 0.949, 0.954, unit 0 (the irregular, CoV 0.35 one whose best source, OTB's own
discharges refined in carpus's whitened space, has SIL 0.895 < 0.9) at 0.655;
mean RoA of the four 0.968; 12 units accepted, 23.6 s CPU.
"""

from __future__ import annotations

import functools

import numpy as np

from carpus.emg.hdemg import DecompositionSettings, HDEMGRecording, decompose, rate_of_agreement
from carpus.emg.hdemg.otb_mat import read_otb_mat
from hdemg_helpers import real_file

#: The window (s, recording clock) and the reference units' discharges in it.
WINDOW = (17.0, 29.0)


@functools.cache
def _run():
    old = np.seterr(all="raise", under="ignore")
    try:
        exp = read_otb_mat(real_file())
        r = exp.recording
        fs = r.sample_rate
        i0, i1 = (int(round((t - r.t0) * fs)) for t in WINDOW)
        rec = HDEMGRecording(data=r.data[i0:i1], sample_rate=fs, grids=r.grids,
                             layouts=r.layouts, t0=WINDOW[0])
        ref = [t[(t >= WINDOW[0]) & (t < WINDOW[1])] for t in exp.reference.units[r.grids[0]]]
        dec = decompose(rec, DecompositionSettings())
        roa = np.array([[rate_of_agreement(t, u.times, fs).roa for t in ref] for u in dec.units])
        return ref, dec, roa
    finally:
        np.seterr(**old)


def test_reference_units_found_with_default_settings():
    ref, _, roa = _run()
    assert [t.size for t in ref] == [56, 82, 97, 134, 128]
    best = roa.max(axis=0)
    found = best >= 0.8
    assert found.sum() >= 4, f"best RoA per reference unit: {np.round(best, 3)}"
    # measured mean RoA of the found units 0.968; each >= 0.949
    assert best[found].mean() >= 0.9
    # one decomposed unit per reference unit (no duplicates among the matches)
    rows = roa.argmax(axis=0)[found]
    assert len(set(rows.tolist())) == rows.size


def test_extras_are_listed_with_quality():
    _, dec, roa = _run()
    extras = [u for u, r in zip(dec.units, roa, strict=True) if r.max() < 0.8]
    # the reference is a subset of the active units: extras are expected; every unit
    # (extras included) passed the acceptance rule and has a finite PNR
    assert dec.n_units >= 5
    for u in dec.units:
        assert u.sil >= 0.9 and np.isfinite(u.pnr) and u.pnr > 10
        assert 3 < u.rate < 40
    summary = [(u.n_discharges, round(u.sil, 3), round(u.pnr, 1)) for u in extras]
    assert len(summary) == dec.n_units - int((roa.max(axis=1) >= 0.8).sum())
    assert dec.channel_flags["Vastus Lateralis"] == {} and dec.mains["Vastus Lateralis"] is None
