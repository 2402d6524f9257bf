"""FES recruitment, force-frequency, calcium, fatigue and stimulation protocols (spec 1.5-1.6)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from carpus.activation import (
    ConstantTrain,
    FatigueModel,
    FESActivation,
    ForceFrequencyCurve,
    RecruitmentCurve,
    SampledTrain,
    SquareBurstTrain,
    StimulationProtocol,
    yao2012_value,
)
from carpus.errors import CarpusError, SpecError, UnknownNameError


def test_defaults_equal_the_yao2012_table():
    r, f, fat = RecruitmentCurve(), ForceFrequencyCurve(), FatigueModel()
    assert r.pw_threshold == yao2012_value("PWd") and r.pw_saturation == yao2012_value("PWs")
    assert f.q == yao2012_value("q")
    assert (fat.beta, fat.p_min, fat.t_fat, fat.t_rec, fat.f_ref) == tuple(
        yao2012_value(s) for s in ("beta", "p_min", "T_fat", "T_rec", "f_ref"))
    p = StimulationProtocol.yao2012()
    ecrb, fcu = p.trains[p.muscle("ECRB")], p.trains[p.muscle("FCU")]
    assert ecrb.pulse_width == yao2012_value("PW_ECRB")
    assert fcu.pulse_width == yao2012_value("PW_FCU")
    assert ecrb.burst_frequency == yao2012_value("f_burst")
    assert p.frequency == (yao2012_value("f_pulse"),) * 4 and p.duration == yao2012_value("T_sim")


def test_recruitment_and_force_frequency_at_the_spec_check_points():
    r = RecruitmentCurve()
    np.testing.assert_allclose(r(np.array([0.0, 100e-6, 300e-6, 400e-6, 500e-6, 800e-6])),
                               [0, 0, 0.5, 0.75, 1, 1], atol=1e-12)
    assert ForceFrequencyCurve()(20.0) == pytest.approx(0.8)
    assert ForceFrequencyCurve()(0.0) == 0.0
    assert FESActivation().excitation(300e-6, 20.0) == pytest.approx(0.4)


def test_bad_fes_parameters_raise():
    with pytest.raises(SpecError, match=r"RecruitmentCurve\.pw_saturation .*0\.0001"):
        RecruitmentCurve(pw_threshold=100e-6, pw_saturation=100e-6)
    with pytest.raises(SpecError, match="pw_saturation"):
        RecruitmentCurve(pw_threshold=500e-6, pw_saturation=100e-6)
    with pytest.raises(SpecError, match="pw_threshold"):
        RecruitmentCurve(pw_threshold=-1e-6)
    with pytest.raises(SpecError, match=r"ForceFrequencyCurve\.q"):
        ForceFrequencyCurve(q=0.0)
    bad_values = (("t_fat", 0.0), ("t_rec", -1.0), ("p_min", 1.0), ("beta", 1.5), ("f_ref", 0.0))
    for field, bad in bad_values:
        with pytest.raises(SpecError, match=rf"FatigueModel\.{field}"):
            FatigueModel(**{field: bad})
    with pytest.raises(SpecError, match="calcium"):
        FESActivation(calcium=None)  # type: ignore[arg-type]
    with pytest.raises(dataclasses.FrozenInstanceError):
        RecruitmentCurve().pw_threshold = 0.0  # type: ignore[misc]


@pytest.mark.parametrize("frequency", [20.0, 100.0, 250.0])
@pytest.mark.parametrize("p0", [1.0, 0.2, 0.6])
def test_fatigue_state_stays_in_pmin_1_under_long_stimulation(frequency, p0):
    fes = FESActivation()
    protocol = StimulationProtocol(muscle_names=("m",), trains=(ConstantTrain(pulse_width=600e-6),),
                                   frequency=frequency)
    t = np.linspace(0.0, 600.0, 60001)
    traj = fes.simulate(protocol, t, p0=p0)
    p = traj.fitness
    assert np.all(p >= fes.fatigue.p_min) and np.all(p <= 1.0)
    # equilibrium of dp/dt = 0 for the final activation
    x = fes.fatigue.load(traj.activation[-1], frequency)
    p_star = (0.2 * x / 18 + (1 - x) / 30) / (x / 18 + (1 - x) / 30)
    assert p[-1, 0] == pytest.approx(p_star[0], rel=1e-6)


def test_fitness_stays_above_097_over_the_yao_protocol():
    p = StimulationProtocol.yao2012()
    traj = FESActivation().simulate(p, p.time_grid())
    assert traj.fitness.min() > 0.96  # spec 1.5: "p stays above about 0.97"
    assert traj.fitness[:, [p.muscle("ECU"), p.muscle("FCR")]].min() == 1.0
    assert np.all(traj.effective_activation <= traj.activation)


def test_simulation_matches_an_accurate_ode_solution():
    fes = FESActivation(fatigue=FatigueModel(t_fat=0.5, t_rec=1.0))  # fast, to see fatigue
    protocol = StimulationProtocol(muscle_names=("a", "b"),
                                   trains=(ConstantTrain(pulse_width=400e-6),
                                           ConstantTrain(pulse_width=250e-6)),
                                   frequency=(30.0, 60.0))
    t = np.linspace(0, 2.0, 4001)
    traj = fes.simulate(protocol, t)

    def rhs(_t, y):
        da, dp = fes.derivative(y[:2], y[2:], np.array([400e-6, 250e-6]), np.array([30.0, 60.0]))
        return np.r_[da, dp]

    ref = solve_ivp(rhs, (0, 2.0), [0, 0, 1, 1], t_eval=t, rtol=1e-11, atol=1e-13,
                    method="DOP853").y
    np.testing.assert_allclose(traj.activation, ref[:2].T, atol=1e-12)  # exact calcium step
    np.testing.assert_allclose(traj.fitness, ref[2:].T, atol=1e-6)


def test_without_fatigue_fitness_is_one():
    protocol = StimulationProtocol.yao2012()
    traj = FESActivation(fatigue=None).simulate(protocol, np.linspace(0, 1, 1001))
    np.testing.assert_array_equal(traj.fitness, 1.0)
    da, dp = FESActivation(fatigue=None).derivative(np.zeros(3), np.ones(3), 300e-6, 20.0)
    np.testing.assert_array_equal(dp, 0.0)


def test_yao_protocol_is_anti_phase_square_bursts():
    p = StimulationProtocol.yao2012(("ECRB", "ECU", "FCR", "FCU"))
    t = np.array([0.0, 0.05, 0.0999, 0.1, 0.15, 0.2, 4.95, 5.0, 6.0])
    pw = p.pulse_width(t)
    assert pw.shape == (9, 4)
    np.testing.assert_allclose(pw[:, 0], [300e-6, 300e-6, 300e-6, 0, 0, 300e-6, 0, 0, 0])
    np.testing.assert_allclose(pw[:, 3], [0, 0, 0, 400e-6, 400e-6, 0, 400e-6, 0, 0])
    np.testing.assert_array_equal(pw[:, 1:3], 0.0)
    np.testing.assert_array_equal(p.pulse_frequency(t), 20.0)
    on = p.pulse_width(np.arange(5000) * 1e-3)
    assert np.mean(on[:, 0] > 0) == pytest.approx(0.5)
    assert not np.any((on[:, 0] > 0) & (on[:, 3] > 0))
    stim = p(np.zeros((2, 3)))
    assert stim.pulse_width.shape == (2, 3, 4) and stim.frequency.shape == (2, 3, 4)
    with pytest.raises(SpecError, match="FCU"):
        StimulationProtocol.yao2012(("ECRB", "ECU"))
    with pytest.raises(UnknownNameError):
        p.muscle("PL")


def test_trains():
    burst = SquareBurstTrain(pulse_width=2e-4, burst_frequency=2.0, duty_cycle=0.25,
                             phase=np.pi / 2, baseline=1e-4)
    np.testing.assert_allclose(burst(np.array([0.0, 0.125, 0.2, 0.25, 0.3])),
                               [1e-4, 2e-4, 2e-4, 1e-4, 1e-4])
    times, values = (0.0, 0.1, 0.3), (1e-4, 3e-4, 2e-4)
    prev = SampledTrain(times=times, pulse_widths=values)
    lin = SampledTrain(times=times, pulse_widths=values, interpolation="linear")
    t = np.array([-0.1, 0.0, 0.05, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(prev(t), [0, 1e-4, 1e-4, 3e-4, 2e-4, 0])
    np.testing.assert_allclose(lin(t), [0, 1e-4, 2e-4, 2.5e-4, 2e-4, 0])
    with pytest.raises(SpecError, match="increasing"):
        SampledTrain(times=(0.0, 0.0), pulse_widths=(0.0, 0.0))
    with pytest.raises(SpecError, match="pulse_widths"):
        SampledTrain(times=(0.0, 1.0), pulse_widths=(0.0, -1e-4))
    with pytest.raises(SpecError, match="interpolation"):
        SampledTrain(times=(0.0,), pulse_widths=(0.0,),
                     interpolation="cubic")  # type: ignore[arg-type]
    with pytest.raises(SpecError, match="duty_cycle"):
        SquareBurstTrain(pulse_width=1e-4, burst_frequency=5.0, duty_cycle=0.0)


def test_protocol_validation():
    c = ConstantTrain(pulse_width=1e-4)
    with pytest.raises(SpecError, match="2 trains for 1 muscles"):
        StimulationProtocol(muscle_names=("a",), trains=(c, c), frequency=20.0)
    with pytest.raises(SpecError, match="duplicates"):
        StimulationProtocol(muscle_names=("a", "a"), trains=(c, c), frequency=20.0)
    with pytest.raises(SpecError, match=r"frequency\['b'\]"):
        StimulationProtocol(muscle_names=("a", "b"), trains=(c, c), frequency=(20.0, -1.0))
    with pytest.raises(SpecError, match="ConstantTrain.pulse_width"):
        ConstantTrain(pulse_width=-1e-4)
    p = StimulationProtocol(muscle_names=("a",), trains=(c,), frequency=20.0)
    with pytest.raises(CarpusError, match="p0"):
        FESActivation().simulate(p, np.linspace(0, 1, 11), p0=0.1)
    with pytest.raises(CarpusError, match="duration"):
        p.time_grid()
