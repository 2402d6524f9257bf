"""RoA / sensitivity / precision with the lag search, matching, and the quality metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from carpus.emg.hdemg import discharge_rate, isi_cov, match_units, pulse_to_noise, rate_of_agreement
from carpus.emg.hdemg.quality import silhouette, two_class_split

FS = 2048.0


def _train(rng, n=100, rate=12.0):
    return np.cumsum(rng.uniform(0.6, 1.4, n) / rate)


def test_constant_lag_is_found_and_counts_are_exact():
    rng = np.random.default_rng(0)
    t = np.round(_train(rng) * FS) / FS
    shifted = t + 0.0171                     # a 17.1 ms unit-specific delay
    keep = np.ones(t.size, bool)
    keep[:10] = False                        # 10 missed
    extra = np.round(rng.uniform(0.1, 8, 5) * FS) / FS + 0.0003
    est = np.sort(np.concatenate([shifted[keep], extra]))
    a = rate_of_agreement(t, est, FS)
    assert a.lag == pytest.approx(0.0171, abs=0.6e-3)
    assert a.n_common == 90 and a.n_missed == 10 and a.n_false == 5
    assert a.roa == pytest.approx(90 / 105)
    assert a.sensitivity == pytest.approx(0.9) and a.precision == pytest.approx(90 / 95)
    # without the lag search nothing agrees
    assert rate_of_agreement(t, est, FS, max_lag=0.0).roa < 0.1


def test_tolerance_half_millisecond():
    t = np.arange(1, 50) * 0.1
    assert rate_of_agreement(t, t + 1 / FS, FS, max_lag=0).roa == 1.0        # 0.49 ms
    assert rate_of_agreement(t, t + 2 / FS, FS, max_lag=0).roa == 0.0        # 0.98 ms
    assert rate_of_agreement(t, [], FS).roa == 0.0
    assert rate_of_agreement([], [], FS).roa == 0.0


def test_match_units_one_to_one():
    rng = np.random.default_rng(1)
    true = [np.round(_train(rng) * FS) / FS for _ in range(3)]
    est = [true[2] + 0.01, true[0] - 0.005, np.round(_train(rng) * FS) / FS]
    m = match_units(true, est, FS)
    assert m.true_index.tolist() == [2, 0, -1]
    assert m.n_matched == 2 and m.roa.shape == (3, 3)
    assert m.agreements[0].roa == 1.0
    empty = match_units([], est, FS)
    assert empty.n_matched == 0 and empty.agreements == (None, None, None)


def test_two_class_split_is_the_global_optimum():
    rng = np.random.default_rng(2)
    a = np.concatenate([rng.normal(0.2, 0.05, 300), rng.normal(1.0, 0.1, 40)])
    thr, lo, hi = two_class_split(a)
    s = np.sort(a)
    best = min(((s[:i] - s[:i].mean()) ** 2).sum() + ((s[i:] - s[i:].mean()) ** 2).sum()
               for i in range(1, s.size))
    got = ((a[a <= thr] - lo) ** 2).sum() + ((a[a > thr] - hi) ** 2).sum()
    assert got == pytest.approx(best)
    assert np.sum(a > thr) == 40
    assert two_class_split([1.0, 1.0])[0] == math.inf


def test_sil_pnr_rate_cov():
    amp = np.r_[np.full(50, 0.1), np.full(10, 1.0)]
    thr, lo, hi = two_class_split(amp)
    assert silhouette(amp, thr, lo, hi) == pytest.approx(1.0)
    noisy = np.r_[np.linspace(0.0, 0.6, 50), np.linspace(0.5, 1.0, 10)]
    assert 0 < silhouette(noisy, *two_class_split(noisy)) < 1
    s = np.full(1000, 0.1)
    s[::100] = 1.0
    assert pulse_to_noise(s, np.arange(0, 1000, 100)) == pytest.approx(20.0)
    t = np.arange(0, 5, 0.1)
    assert discharge_rate(t) == pytest.approx(10.0)
    assert isi_cov(t) == pytest.approx(0.0, abs=1e-9)
    assert discharge_rate(np.r_[t, 10.0]) == pytest.approx(10.0)   # pauses are left out
    assert math.isnan(isi_cov([1.0]))
