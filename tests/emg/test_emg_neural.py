"""Spike trains → CST → filtered envelope, checked against direct computations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, filtfilt, freqz

from carpus.emg import (
    MotorUnitDischarges,
    cumulative_spike_train,
    envelope,
    lowpass,
    read_discharges,
    write_discharges,
)
from carpus.errors import CarpusError


def test_cst_is_the_sum_of_impulse_trains():
    fs, n = 2048.0, 4096
    rng = np.random.default_rng(0)
    units = [np.sort(rng.uniform(0, n / fs, 40)) for _ in range(5)]
    cst = cumulative_spike_train(units, fs, n)
    direct = np.zeros(n)
    for u in units:
        for t in u:
            direct[int(t * fs)] += 1
    np.testing.assert_array_equal(cst, direct)
    assert cst.sum() == 200


def test_spike_outside_trial_is_refused():
    with pytest.raises(CarpusError, match=r"unit 1: discharge at t = 2.5 s lies outside"):
        cumulative_spike_train([[0.1], [0.2, 2.5]], 1000.0, 2000)
    with pytest.raises(CarpusError, match="outside"):
        cumulative_spike_train([[-0.001]], 1000.0, 2000)


def test_filter_matches_transfer_function_filtfilt_and_gain():
    fs = 2048.0
    t = np.arange(int(20 * fs)) / fs
    rng = np.random.default_rng(1)
    x = rng.random(t.size)
    b, a = butter(4, 2.0, fs=fs)
    # the transfer-function form loses ~1e-7 to rounding at 2 Hz / 2048 Hz; SOS is the reference
    np.testing.assert_allclose(lowpass(x, fs), filtfilt(b, a, x, padlen=15), atol=1e-5)
    # zero-phase gain |H|^2: 1 at 0.2 Hz, 0.5 at the 2 Hz cut-off, ~0 at 20 Hz
    for f, want in ((0.2, abs(freqz(b, a, [0.2], fs=fs)[1][0]) ** 2), (2.0, 0.5), (20.0, 0.0)):
        y = lowpass(np.sin(2 * np.pi * f * t), fs)
        mid = slice(t.size // 4, 3 * t.size // 4)
        amp = np.sqrt(2 * np.mean(y[mid] ** 2))
        assert amp == pytest.approx(want, abs=2e-3)
    assert envelope(x, fs).min() >= 0.0


def test_discharge_file_round_trip(tmp_path):
    d = MotorUnitDischarges(units={"CST_FLE": (np.array([0.1, 0.2]), np.array([0.15])),
                                   "CST_EXT": (np.array([0.3]),)})
    path = write_discharges(d, tmp_path / "d.csv")
    back = read_discharges(path)
    assert back.groups == ("CST_FLE", "CST_EXT")
    np.testing.assert_array_equal(back.units["CST_FLE"][0], [0.1, 0.2])
    np.testing.assert_array_equal(back.cst("CST_FLE", 100.0, 50), d.cst("CST_FLE", 100.0, 50))
