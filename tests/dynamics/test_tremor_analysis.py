"""Tremor measures on signals with known frequency, amplitude and acceleration."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from carpus.dynamics.tremor import tremor_metrics
from carpus.errors import CarpusError


def _trajectory(freqs=(5.0, 7.3, 4.1), amps=(0.1, 0.05, 0.02), n_batch=None, fs=1000.0, T=5.0):
    t = np.arange(int(T * fs) + 1) / fs
    w = 2 * np.pi * np.asarray(freqs)
    a = np.asarray(amps)
    ang = a * np.sin(w * t[:, None]) + np.array([0.3, 0.2, 0.0]) + 0.01 * t[:, None]
    acc = -a * w**2 * np.sin(w * t[:, None])
    if n_batch:
        ang = np.broadcast_to(ang, (n_batch, *ang.shape))
        acc = np.broadcast_to(acc, (n_batch, *acc.shape))
    return SimpleNamespace(time=t, angles=ang, accelerations=acc,
                           coordinate_names=("flexion", "deviation", "pro_sup"))


def test_known_sines():
    freqs, amps = (5.0, 7.3, 4.1), (0.1, 0.05, 0.02)
    m = tremor_metrics(_trajectory(freqs, amps), hand_point=0.1)
    np.testing.assert_allclose(m.dominant_frequency, freqs, atol=0.05)
    np.testing.assert_allclose(m.rms, np.asarray(amps) / np.sqrt(2), rtol=0.02)
    np.testing.assert_allclose(m.peak_to_peak, 2 * np.asarray(amps), rtol=0.06)
    rms_acc = np.asarray(amps) * (2 * np.pi * np.asarray(freqs)) ** 2 / np.sqrt(2)
    np.testing.assert_allclose(m.rms_acceleration, rms_acc, rtol=0.01)
    np.testing.assert_allclose(m.rms_acceleration_g, 0.1 * rms_acc / 9.81, rtol=0.01)
    s = m.summary()
    assert s["flexion"]["rms_deg"] == pytest.approx(np.rad2deg(m.rms[0]))
    assert set(s["pro_sup"]) == {"dominant_frequency_hz", "rms_deg", "peak_to_peak_deg",
                                 "rms_acc_deg_s2", "rms_acc_g"}


def test_batch_shapes_and_errors():
    m = tremor_metrics(_trajectory(n_batch=4))
    assert m.dominant_frequency.shape == (4, 3)
    with pytest.raises(CarpusError, match="single run"):
        m.summary()
    with pytest.raises(CarpusError, match="band"):
        tremor_metrics(_trajectory(), band=(10.0, 5.0))
    tr = _trajectory()
    tr.time = tr.time ** 1.01
    with pytest.raises(CarpusError, match="uniform"):
        tremor_metrics(tr)
