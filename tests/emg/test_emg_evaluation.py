"""Cycle extraction, time normalisation, R and RMSE on signals with known cycles."""

from __future__ import annotations

import numpy as np
import pytest

from carpus.emg import cycle_average, evaluate_trial, extract_cycles, pearson_r, rmse


def test_cycles_of_a_noisy_sine_run_minimum_to_minimum():
    fs, f = 100.0, 0.4
    t = np.arange(0, 10, 1 / fs)
    x = np.sin(2 * np.pi * f * t) + 0.02 * np.random.default_rng(0).standard_normal(t.size)
    cycles = extract_cycles(x)
    assert len(cycles) == 3  # minima at 1.875, 4.375, 6.875, 9.375 s
    starts = t[[a for a, _ in cycles]]
    np.testing.assert_allclose(starts, [1.875, 4.375, 6.875], atol=0.06)
    for a, b in cycles:
        assert (b - a) / fs == pytest.approx(1 / f, abs=0.1)
    c, mean, sd = cycle_average(t, x, cycles)
    assert c.shape == (3, 101)
    assert mean[50] == pytest.approx(1.0, abs=0.05) and mean[0] == pytest.approx(-1.0, abs=0.05)


def test_scores_of_known_signals():
    t = np.arange(0, 10, 0.01)
    m = np.sin(2 * np.pi * 0.5 * t)
    ev = evaluate_trial(t, m, 2 * m + 1, name="x")
    assert ev.n_cycles == 4 and ev.r == pytest.approx(1.0)
    assert pearson_r(m, -m) == pytest.approx(-1.0)
    assert rmse(m, m + 0.5) == pytest.approx(0.5)
    assert extract_cycles(np.zeros(50)) == []
