"""Synthetic HD-EMG generator: shapes, ground truth, SNR, volume conduction, propagation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from carpus.emg.hdemg import GeneratorSettings, generate, grid_layout
from carpus.emg.hdemg.generator import MotorUnitGeometry, muaps_for_pool
from carpus.emg.neural import MotorUnitDischarges
from carpus.errors import CarpusError
from hdemg_helpers import short


def test_shapes_truth_and_determinism():
    s = GeneratorSettings(duration=2.0, n_units=10, seed=5)
    a, b = generate(s), generate(s)
    assert a.recording.data.shape == (4096, 128)
    assert a.recording.grids == ("CST_FLE", "CST_EXT")
    assert a.recording.layouts[0].n_channels == 64
    assert isinstance(a.discharges, MotorUnitDischarges)
    np.testing.assert_array_equal(a.recording.data, b.recording.data)
    for g in a.recording.grids:
        assert a.muaps[g].shape[0] == 10 and a.muaps[g].shape[2] == 64
        for t in a.discharges.units[g]:
            assert np.all(np.diff(t) > 0) and (t.size == 0 or t[-1] < 2.0)
            np.testing.assert_allclose(t * 2048, np.round(t * 2048), atol=1e-6)
    assert not np.array_equal(generate(dataclasses.replace(s, seed=6)).recording.data,
                              a.recording.data)


def test_signal_is_sum_of_muap_trains_plus_noise_at_snr():
    syn = short()
    g = "CST_FLE"
    x = syn.recording.grid_data(g)
    clean = np.zeros_like(x)
    h = syn.muaps[g]
    n = x.shape[0]
    for j, t in enumerate(syn.discharges.units[g]):
        for k in np.round(t * 2048).astype(int):
            lo, hi = k - syn.pre, k - syn.pre + h.shape[1]
            a, b = max(lo, 0), min(hi, n)
            clean[a:b] += h[j, a - lo:b - lo]
    noise = x - clean
    assert noise.std() == pytest.approx(syn.noise_sd[g], rel=0.02)
    snr = 10 * np.log10(np.mean(clean ** 2) / np.mean(noise ** 2))
    assert snr == pytest.approx(20.0, abs=0.2)


def _one(depth: float, lateral: float = 16e-3) -> MotorUnitGeometry:
    return MotorUnitGeometry(size=np.ones(1), iz=np.array([48e-3]), lateral=np.array([lateral]),
                             depth=np.array([depth]), velocity=np.array([4.0]),
                             semi_length_minus=np.array([50e-3]),
                             semi_length_plus=np.array([50e-3]))


def test_volume_conduction_and_propagation():
    lay = grid_layout("GR08MM1305")
    s = GeneratorSettings()
    shallow, _ = muaps_for_pool(_one(3e-3), lay, 2048.0, s)
    deep, _ = muaps_for_pool(_one(12e-3), lay, 2048.0, s)
    assert np.abs(deep).max() < 0.5 * np.abs(shallow).max()
    # deeper: wider (energy spread over a larger fraction of the grid)
    def spread(h):
        e = (h[0] ** 2).sum(axis=0)
        return e.mean() / e.max()
    assert spread(deep) > spread(shallow)
    # propagation: on the column over the unit, the peak time grows with |x - x_IZ|
    pos = lay.positions()
    col = np.flatnonzero(np.isclose(pos[:, 1], 16e-3))
    dist = np.abs(pos[col, 0] - 48e-3)
    t_peak = np.argmax(np.abs(shallow[0][:, col]), axis=0)
    far, near = dist > 24e-3, dist < 8e-3
    assert t_peak[far].mean() > t_peak[near].mean() + 8   # ≥ 8 samples ≈ 4 ms later
    # lateral: units beside the grid are smaller on it
    side, _ = muaps_for_pool(_one(3e-3, lateral=40e-3), lay, 2048.0, s)
    assert np.abs(side).max() < np.abs(shallow).max()


def test_recruitment_follows_excitation():
    syn = short()
    trains = syn.discharges.units["CST_FLE"]
    counts = np.array([t.size for t in trains])
    assert counts[0] > 0 and counts[-1] <= counts[0]      # later units recruited later
    assert all(t.size == 0 or t[0] > 0.05 for t in trains)  # nothing before the ramp starts


def test_bad_settings():
    with pytest.raises(CarpusError, match="unknown grid layout"):
        GeneratorSettings(layout="XX99")
    with pytest.raises(CarpusError, match="level"):
        GeneratorSettings(level=1.5)
    with pytest.raises(CarpusError, match="excitation must have shape"):
        generate(GeneratorSettings(duration=1.0, groups=("A",)), excitation=np.zeros(10))
