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


def _strict(text):
    import json

    def fail(token):
        raise AssertionError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=fail)


def test_a_trial_without_a_complete_cycle_is_excluded_with_its_reason():
    from carpus.errors import CarpusError
    from carpus.io.outputs import json_text
    from carpus.plot.emg import CycleTorqueDisplay

    t = np.arange(0, 2.0, 0.01)
    m = np.sin(2 * np.pi * 0.5 * t)  # one minimum (1.5 s): no minimum-to-minimum cycle
    ev = evaluate_trial(t, m, 0.9 * m, name="short")
    assert ev.excluded and ev.n_cycles == 0 and np.isnan(ev.r)
    assert "1 prominent minimum" in ev.reason
    d = _strict(json_text(ev.to_dict()))
    assert d["status"] == "excluded" and d["r"] is None and d["r_status"] == ev.reason
    assert d["r_time_series"] == pytest.approx(1.0)  # the raw series is still scored
    with pytest.raises(CarpusError, match="no cycle figure: no complete cycle"):
        CycleTorqueDisplay(ev).plot()


def test_participant_means_use_held_out_trials_only_unless_asked():
    from carpus.emg import participant_summary

    t = np.arange(0, 10, 0.01)
    m = np.sin(2 * np.pi * 0.5 * t)
    held = evaluate_trial(t, m, m + 0.1 * np.cos(2 * np.pi * 0.5 * t), name="trial1")
    cal = evaluate_trial(t, m, m, name="trial2")  # perfect: would raise the mean
    short = evaluate_trial(t[:200], m[:200], m[:200], name="trial3")
    s = participant_summary([held, cal, short], calibration_trials=["trial2"])
    assert s["trials"] == ["trial1"] and s["r_mean"] == pytest.approx(held.r)
    assert set(s["left_out"]) == {"trial2", "trial3"}
    assert "calibration" in s["left_out"]["trial2"] and "no complete cycle" in s["left_out"]["trial3"]
    both = participant_summary([held, cal, short], calibration_trials=["trial2"],
                               include_calibration=True)
    assert both["n_trials"] == 2 and both["r_mean"] == pytest.approx((held.r + 1.0) / 2)
    none = participant_summary([short])
    assert none["r_mean"] is None and "no held-out trial" in none["r_mean_status"]


def test_trial_evaluation_status():
    """issue 14 (carpus.status): 0 scored; EXCLUDED without a cycle (the reason is the
    message); NOT_FINITE when R does not exist (a constant estimate: 0/0)."""
    from carpus.status import StatusCode

    t = np.arange(0, 10, 0.01)
    m = np.sin(2 * np.pi * 0.5 * t)
    ok = evaluate_trial(t, m, 0.8 * m, name="ok")
    assert ok.status == 0 and ok.ok and ok.message == "ok"
    short = evaluate_trial(t[:200], m[:200], m[:200], name="short")
    assert short.status == StatusCode.EXCLUDED and not short.ok
    assert short.message == f"excluded: {short.reason}"
    flat = evaluate_trial(t, m, np.zeros_like(m), name="flat")
    assert np.isnan(flat.r) and flat.status == StatusCode.NOT_FINITE
    assert "R not computed" in flat.message
