"""Mains notch, bad-channel flags, the field's SIL and the new settings (issue 19)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.signal import welch

from carpus.emg.hdemg import DecompositionSettings, as_recording, decompose
from carpus.emg.hdemg.decompose import (
    BadChannelWarning,
    bad_channels,
    detect_mains,
    detect_spikes,
    preprocess_grid,
)
from carpus.emg.hdemg.quality import silhouette_squared
from carpus.errors import CarpusError
from hdemg_helpers import short


def test_silhouette_squared_closed_forms():
    q = np.zeros(100)
    q[[10, 30]] = [1.0, 3.0]
    q[[50, 70]] = [0.0, 0.0]
    peaks = np.array([10, 30, 50, 70])
    # c_spike = 2, c_noise = 0: W = 1 + 1, B = 1 + 9 -> SIL = (10 - 2) / 10
    assert silhouette_squared(q, [10, 30], peaks) == pytest.approx(0.8)
    # noise over every other sample (openhdemg < 0.2): c_noise = 0 as well here
    assert silhouette_squared(q, [10, 30], None) == pytest.approx(0.8)
    assert silhouette_squared(q, [], peaks) == 0.0
    assert silhouette_squared(q[[10, 30]], [0, 1], np.array([0, 1])) == 1.0


def test_detect_spikes_squared_finds_a_clean_train():
    rng = np.random.default_rng(0)
    s = rng.standard_normal(20000) * 0.05
    k = np.arange(100, 20000, 200)
    s[k] += rng.uniform(0.9, 1.1, k.size)
    for method in ("squared", "squared_all", "abs"):
        spikes, sil, _, _ = detect_spikes(s, 2048.0, 0.01, method)
        np.testing.assert_array_equal(spikes, k)
        assert sil > 0.9


def _mains(x, fs, f0, amp):
    t = np.arange(x.shape[0]) / fs
    return x + amp * (np.sin(2 * np.pi * f0 * t + 0.4) + 0.5 * np.sin(2 * np.pi * 3 * f0 * t))[:, None]


@pytest.mark.parametrize("f0", [50.0, 60.0])
def test_mains_detected_and_removed(f0):
    rec = short().recording
    x = np.array(rec.data)
    rms = float(np.sqrt(np.mean(x ** 2)))
    noisy = _mains(x, 2048.0, f0, 0.5 * rms)
    found, ratios = detect_mains(noisy, 2048.0)
    assert found == f0 and ratios[f0] > 5
    assert detect_mains(x, 2048.0)[0] is None           # the clean recording: no notch
    s = DecompositionSettings()
    clean = preprocess_grid(x, 2048.0, s, "g", rec.layouts[0])
    pre = preprocess_grid(noisy, 2048.0, s, "g", rec.layouts[0])
    assert pre.mains == f0 and clean.mains is None
    f, p_noisy = welch(noisy, fs=2048.0, nperseg=4096, axis=0)
    _, p_out = welch(pre.y, fs=2048.0, nperseg=4096, axis=0)
    _, p_ref = welch(clean.y, fs=2048.0, nperseg=4096, axis=0)
    for h in (1, 3):
        k = int(np.argmin(np.abs(f - h * f0)))
        # the line is gone: at most 3x the clean recording's power there (measured 0.9-1.1x)
        assert p_out[k].mean() < 3 * p_ref[k].mean() < p_noisy[k].mean()
    # between the 2nd and 3rd notches the power is kept (measured -1 % at 50 Hz,
    # -5 % at 60 Hz: the skirts of the Q = 30 notches, applied forward and back)
    band = (f > 2 * f0 + 10) & (f < 3 * f0 - 10)
    np.testing.assert_allclose(p_out[band].mean(), p_ref[band].mean(), rtol=0.1)
    given = preprocess_grid(noisy, 2048.0, DecompositionSettings(notch=f0), "g", rec.layouts[0])
    assert given.mains == f0
    off = preprocess_grid(noisy, 2048.0, DecompositionSettings(notch=None), "g", rec.layouts[0])
    assert off.mains is None


def test_bad_channel_by_amplitude_is_excluded_and_reported():
    rec = short().recording
    x = np.array(rec.data)
    x[:, 5] *= 10.0                      # a noisy electrode
    x[:, 33] *= 0.05                     # a nearly disconnected one
    with pytest.warns(BadChannelWarning, match="5 \\(amplitude\\), 33 \\(amplitude\\)"):
        # extension 4 (not 16): the flags come from the channels, before the extension;
        # the smaller whitening (256 rows, not 1024) keeps the test short
        dec = decompose(as_recording(x, 2048.0), DecompositionSettings(
            iterations=16, patience=0, extension=4))
    assert dec.excluded_channels["grid1"] == (5, 33)
    assert dec.channel_flags["grid1"] == {5: "amplitude", 33: "amplitude"}
    with warnings.catch_warnings():
        warnings.simplefilter("error", BadChannelWarning)
        keep = preprocess_grid(x, 2048.0, DecompositionSettings(bad_channels=False), "g",
                               rec.layouts[0])
    assert keep.excluded == ()


def test_bad_channel_by_correlation():
    # a grid whose neighbours correlate (a common smooth signal) with one electrode
    # replaced by independent noise of the same RMS
    rng = np.random.default_rng(3)
    n = 8192
    common = np.cumsum(rng.standard_normal((n, 1)), axis=0)
    common -= common.mean()
    x = common + 0.3 * np.std(common) * rng.standard_normal((n, 64))
    x[:, 20] = np.std(x[:, 21]) * rng.standard_normal(n)
    lay = short().recording.layouts[0]
    flags = bad_channels(x, lay)
    assert flags == {20: "correlation"}
    # a grid of uncorrelated noise (like the generator's at 20 dB) is not judged by correlation
    assert bad_channels(rng.standard_normal((n, 64)), lay) == {}


def test_new_settings_validation():
    for bad in ({"sil_method": "nope"}, {"accept": "x"}, {"restart": "y"}, {"deflation": "z"}):
        with pytest.raises(CarpusError, match=next(iter(bad))):
            DecompositionSettings(**bad)
    with pytest.raises(CarpusError, match="notch"):
        DecompositionSettings(notch="fifty")
    with pytest.raises(CarpusError, match="notch"):
        DecompositionSettings(notch=-50.0)
    with pytest.raises(CarpusError, match="patience"):
        DecompositionSettings(patience=-1)
    with pytest.raises(CarpusError, match="bad_rms_ratio"):
        DecompositionSettings(bad_rms_ratio=0.5)
    assert DecompositionSettings(notch="50").notch == 50.0
    assert DecompositionSettings(notch="none").notch is None
    assert math.isclose(DecompositionSettings().sil_threshold, 0.9)
