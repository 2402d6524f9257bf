"""Decomposition on the issue's synthetic case (10 s, 64 channels, 20 dB) and bad input."""

from __future__ import annotations

import dataclasses
import functools
import itertools

import numpy as np
import pytest

from carpus.emg.hdemg import (
    DecompositionSettings,
    NoMotorUnitsWarning,
    SaturatedChannelWarning,
    as_recording,
    decompose,
    detectable_units,
    match_units,
    rate_of_agreement,
)
from carpus.emg.hdemg.decompose import extend, whiten
from carpus.emg.processing import lowpass
from carpus.errors import CarpusError
from carpus.status import StatusCode
from hdemg_helpers import short, ten_seconds

#: Fewer candidates than the default 200 (test time); the benchmark uses the full size.
TEST_SETTINGS = DecompositionSettings(iterations=112)


@functools.cache
def _run():
    old = np.seterr(all="raise", under="ignore")
    try:
        syn = ten_seconds()
        dec = decompose(syn.recording, TEST_SETTINGS)
        oracle = detectable_units(syn, "CST_FLE", TEST_SETTINGS)
        truth = syn.discharges.units["CST_FLE"]
        m = match_units(truth, [u.times for u in dec.units], 2048.0)
        return syn, dec, oracle, m
    finally:
        np.seterr(**old)


def test_finds_most_detectable_units():
    syn, dec, oracle, m = _run()
    active = syn.active_units("CST_FLE")
    detectable = {o.unit for o in oracle if o.detectable}
    strong = {o.unit for o in oracle if o.detectable and o.pnr >= 18.0}
    found = set(int(j) for j in m.true_index if j >= 0)
    assert len(active) >= 25 and len(detectable) >= len(active) // 2
    # spec: a plain method finds ~90 % of the units whose oracle spikes stand >= 18 dB
    # above the background and 60-70 % of all detectable ones (with 150-300 iterations)
    assert len(found & strong) >= 0.8 * len(strong)
    assert len(found & detectable) >= 0.4 * len(detectable)
    assert found <= detectable | strong


def test_high_sil_units_agree_with_truth_and_are_real():
    _, dec, _, m = _run()
    assert dec.n_units >= 10
    assert np.all(m.true_index >= 0)                       # every reported unit is real
    for u, a in zip(dec.units, m.agreements, strict=True):
        assert u.sil >= 0.9
        assert a.roa >= 0.9 and a.precision >= 0.9
        assert 0.0 <= a.lag <= 0.04                        # MU-specific delay, found by the search
        assert u.pnr > 10 and 5 < u.rate < 40 and 0 < u.cov < 0.5


def test_no_duplicates():
    _, dec, _, m = _run()
    idx = m.true_index[m.true_index >= 0]
    assert len(set(idx.tolist())) == idx.size
    for a, b in itertools.combinations(dec.units, 2):
        assert rate_of_agreement(a.times, b.times, 2048.0).roa < 0.3


def test_cst_correlates_with_true_cst():
    syn, dec, _, _ = _run()
    n = syn.recording.n_samples
    true = lowpass(syn.discharges.cst("CST_FLE", 2048.0, n), 2048.0)
    ours = lowpass(dec.cst("CST_FLE"), 2048.0)
    assert np.corrcoef(true, ours)[0, 1] >= 0.9
    d = dec.discharges()
    assert d.groups == ("CST_FLE",) and d.n_units("CST_FLE") == dec.n_units


def test_whitening_and_extension():
    x = np.random.default_rng(0).standard_normal((3000, 4))
    xe = extend(x, 3)
    assert xe.shape == (12, 3000)
    np.testing.assert_allclose(xe[2 * 4 + 1, 2:], x[:-2, 1], rtol=1e-6)
    z = whiten(xe).z.astype(np.float64)
    cov = z @ z.T / z.shape[1]
    np.testing.assert_allclose(cov, np.eye(cov.shape[0]), atol=2e-3)


def test_nan_samples_are_refused():
    x = np.array(short().recording.data)
    x[100, 7] = np.nan
    with pytest.raises(CarpusError, match="NaN .* channel\\(s\\) 7"):
        decompose(as_recording(x, 2048.0), DecompositionSettings(iterations=16))


def test_saturated_channel_is_excluded_with_warning():
    x = np.array(short().recording.data)
    lim = 0.3 * np.abs(x[:, 12]).max()
    x[:, 12] = np.clip(x[:, 12], -lim, lim)
    with pytest.warns(SaturatedChannelWarning, match="channel\\(s\\) 12 saturated"):
        # extension factor 8 (default 16): a smaller whitening keeps the test short
        dec = decompose(as_recording(x, 2048.0), DecompositionSettings(iterations=32,
                                                                       extension=8))
    assert dec.excluded_channels["grid1"] == (12,) and dec.ok and dec.message == ("ok",)
    assert dec.n_units >= 1 and all(np.all(u.muap[:, 12] == 0) for u in dec.units)


def test_too_short_for_the_extension_factor():
    x = short().recording.data[:1500]
    with pytest.raises(CarpusError, match="too short for the extension factor"):
        decompose(as_recording(x, 2048.0), DecompositionSettings(extension=16))


def test_no_units_gives_empty_valid_result():
    noise = np.random.default_rng(2).standard_normal((8192, 64)) * 1e-6
    with pytest.warns(NoMotorUnitsWarning):
        # extension factor 4 (default 16): noise has no unit at any R, and the run is short
        dec = decompose(as_recording(noise, 2048.0), DecompositionSettings(iterations=16,
                                                                           extension=4))
    assert dec.n_units == 0
    assert dec.discharges().n_units("grid1") == 0
    assert np.all(dec.cst("grid1") == 0) and dec.cst("grid1").shape == (8192,)
    # the result's status says so per grid (issue 14, carpus.status)
    assert dec.status.tolist() == [StatusCode.EMPTY] and not dec.ok
    assert dec.message[0].startswith("no motor unit accepted") and "grid 'grid1'" in dec.message[0]


def test_progress_and_status_per_grid():
    """``progress(done, total, info)``: ``done`` of all grids' candidates, and
    ``info["accepted"]`` counts the earlier grids' units too (issue 16: the CLI's bar fell
    back to 0 when a grid without units followed one with units); ``status`` per grid."""
    x = np.concatenate([short().recording.data,
                        np.random.default_rng(2).standard_normal((short().recording.n_samples, 64))
                        * 1e-6], axis=1)
    seen = []
    with pytest.warns(NoMotorUnitsWarning, match="grid 'grid2'"):
        # extension factor 8 (default 16): what is checked is the counting, not the units
        dec = decompose(as_recording(x, 2048.0), DecompositionSettings(iterations=32, extension=8),
                        progress=lambda done, total, info: seen.append((done, total, dict(info))))
    n1 = len(dec.grid_units("grid1"))
    assert n1 >= 1 and dec.status.tolist() == [0, StatusCode.EMPTY]
    assert dec.message[0] == "ok" and not dec.ok
    assert all(t == 64 for _, t, _ in seen) and [d for d, _, _ in seen] == sorted(d for d, _, _ in seen)
    second = [i for _, _, i in seen if i["grid"] == "grid2"]
    assert second and all(i["found"] == 0 and i["accepted"] == n1 for i in second)
    first = [i["accepted"] for _, _, i in seen if i["grid"] == "grid1"]
    assert first == sorted(first) and first[-1] >= n1


def test_decomposition_is_a_deprecated_name():
    from carpus.emg.hdemg import DecompositionResult

    with pytest.warns(DeprecationWarning, match="use DecompositionResult"):
        from carpus.emg.hdemg import Decomposition
    assert Decomposition is DecompositionResult


def test_settings_validation():
    with pytest.raises(CarpusError, match="extension"):
        DecompositionSettings(extension=0)
    with pytest.raises(ValueError):
        DecompositionSettings(contrast="nope")
    s = dataclasses.replace(DecompositionSettings(), contrast="logcosh")
    assert s.contrast == "logcosh"
