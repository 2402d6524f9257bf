"""Yao 2012 FES tremor on the forward-dynamics core: physics, integrator order, batches, errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import carpus
from carpus.activation import ConstantTrain, SampledTrain, StimulationProtocol
from carpus.dynamics.tremor import tremor_metrics
from carpus.errors import CarpusError, SpecError
from carpus.models.yao2012 import Yao2012Parameters
from carpus.models.yao2012_tremor import simulate_yao2012 as simulate
from carpus.models.yao2012_tremor import yao2012_tremor_model
from carpus.muscles import yao2012_curves

NO_PASSIVE = {f"k{i}_{d}": (-700.0 if i in (1, 3) else 0.0)
              for d in ("FE", "RUD", "PS") for i in range(1, 6)}


def initial_state(angles=(0.0, 0.0, 0.0), velocities=(0.0, 0.0, 0.0)) -> carpus.State:
    return carpus.State(q=np.asarray(angles, float), qdot=np.asarray(velocities, float),
                        activation=np.zeros(4), fitness=np.ones(4))


def _alone(muscle: str, pw: float = 400e-6) -> StimulationProtocol:
    return StimulationProtocol(muscle_names=(muscle,), trains=(ConstantTrain(pulse_width=pw),),
                               frequency=(20.0,))


@pytest.fixture(scope="module")
def default_run():
    return simulate(Yao2012Parameters(), StimulationProtocol.yao2012(), (0.0, 5.0))


def test_sign_pattern_of_the_paper():
    no_gravity = Yao2012Parameters(g=0.0)
    rest = simulate(Yao2012Parameters(), None, (0.0, 1.0))
    for muscle, signs in (("ECRB", (-1, -1, 1)), ("FCU", (1, 1, 1))):
        tr = simulate(no_gravity, _alone(muscle), (0.0, 1.0))
        assert np.all(np.sign(tr.angles[-1]) == signs), muscle
        # with gravity too, relative to the unstimulated sag (RUD) and to neutral (FE, PS)
        tg = simulate(Yao2012Parameters(), _alone(muscle), (0.0, 1.0))
        assert np.all(np.sign(tg.angles[-1] - rest.angles[-1]) == signs), muscle


def test_default_protocol_oscillates_at_5_hz(default_run):
    m = tremor_metrics(default_run)
    assert abs(m.dominant_frequency[0] - 5.0) < 0.2
    assert abs(m.dominant_frequency[1] - 5.0) < 0.2
    # spec 4.1 trial run: FE -54..0 deg, RUD 0..31 deg, PS 0..43 deg
    deg = np.rad2deg(default_run.angles)
    assert -60 < deg[:, 0].min() < -45 and deg[:, 0].max() < 1
    assert 25 < deg[:, 1].max() < 35 and 35 < deg[:, 2].max() < 50
    assert default_run.fatigue.min() > 0.95


def test_outputs_agree_with_the_library(default_run):
    tr = default_run
    model = yao2012_tremor_model()
    p = Yao2012Parameters()
    k = slice(100, 5000, 97)
    q, qd = tr.angles[k], tr.velocities[k]
    lopt = np.asarray(model.optimal_fiber_length)
    # rigid tendons: the fibre is the MTU less the tendon slack length
    lt = (carpus.length(model, q) - np.asarray(model.tendon_slack_length)) / lopt
    vt = carpus.lengthening_speed(model, q, qd) / (p.vmax * lopt)
    c = yao2012_curves()
    f = (np.asarray(model.max_isometric_force) * c.active_force_length.value(lt)
         * np.maximum(c.force_velocity.value(vt), 0.0) * tr.activations[k] * tr.fatigue[k])
    np.testing.assert_allclose(tr.forces[k], f, rtol=1e-12, atol=1e-12)
    active = np.einsum("tmj,tm->tj", carpus.moment_arms(model, q), f)
    np.testing.assert_allclose(tr.active_moments[k], active, rtol=1e-12, atol=1e-12)
    # the decoupled model carries the hand's weight as a cosine moment on RUD
    passive = carpus.dynamics.passive_moments(model, q, qd)
    np.testing.assert_allclose(tr.passive_moments[k] + tr.gravity_moments[k], passive,
                               rtol=1e-12, atol=1e-12)
    # Yao's decoupled skeleton: J thdd = active + passive + gravity, per DoF
    total = tr.active_moments + tr.passive_moments + tr.gravity_moments
    np.testing.assert_allclose(tr.accelerations, total / p.inertia(), rtol=1e-9, atol=1e-9)
    gravity = p.m * p.g * p.d * np.cos(tr.angles[:, 1])
    np.testing.assert_allclose(tr.gravity_moments[:, 1], gravity, rtol=1e-12, atol=1e-12)


def _energy(p: Yao2012Parameters, th: np.ndarray, om: np.ndarray) -> np.ndarray:
    c = 180.0 / np.pi
    e = 0.5 * (p.inertia() * om**2).sum(-1)
    for j, d in enumerate(("FE", "RUD", "PS")):
        k1, k2, k3, k4, k5 = (getattr(p, f"k{i}_{d}") for i in range(1, 6))
        x = th[..., j]
        e -= np.exp(k1 + k2 * c * x) / (k2 * c) - np.exp(k3 + k4 * c * x) / (k4 * c) + k5 * x
    return e - p.m * p.g * p.d * np.sin(th[..., 1])


def test_energy_is_conserved_without_stimulation_and_damping():
    p = Yao2012Parameters(B_FE=0.0, B_RUD=0.0, B_PS=0.0)
    x0 = initial_state(angles=np.deg2rad([20.0, -10.0, 15.0]), velocities=[2.0, -1.0, 3.0])
    e = []
    for tol in (1e-7, 1e-10):
        tr = simulate(p, None, (0.0, 2.0), x0, rtol=tol, atol=tol, output_step=0.01,
                      max_step=0.0)
        energy = _energy(p, tr.angles, tr.velocities)
        assert np.ptp(tr.angles[:, 0]) > 0.3  # it really swings
        e.append(np.abs(energy - energy[0]).max() / np.abs(energy).max())
    assert e[0] < 1e-4 and e[1] < 1e-7 and e[1] < 1e-2 * e[0], e


def test_converges_at_fifth_order_on_a_damped_linear_oscillator():
    p = Yao2012Parameters(g=0.0, K_FE=1.0, K_RUD=0.5, K_PS=2.0, B_FE=0.002, B_RUD=0.0,
                          B_PS=0.001, **NO_PASSIVE)
    th0 = np.array([0.3, -0.2, 0.1])
    x0 = initial_state(angles=th0)
    t_out = np.linspace(0.0, 1.0, 21)
    J, K, B = p.inertia(), np.array([1.0, 0.5, 2.0]), np.array([0.002, 0.0, 0.001])
    w0 = np.sqrt(K / J)
    z = B / (2 * np.sqrt(K * J))
    wd = w0 * np.sqrt(1 - z**2)
    tt = t_out[:, None]
    exact = np.exp(-z * w0 * tt) * (th0 * np.cos(wd * tt) + z * w0 * th0 / wd * np.sin(wd * tt))
    errs = []
    steps = (1 / 100, 1 / 200, 1 / 400)
    for h in steps:
        tr = simulate(p, None, (0.0, 1.0), x0, t_eval=t_out, fixed_step=h)
        errs.append(np.abs(tr.angles - exact).max())
    order = np.polyfit(np.log(steps), np.log(errs), 1)[0]
    assert 4.6 < order < 5.6, (order, errs)
    # adaptive: the error follows the tolerance
    e_tol = [np.abs(simulate(p, None, (0.0, 1.0), x0, t_eval=t_out, rtol=tol,
                             atol=tol).angles - exact).max() for tol in (1e-5, 1e-9)]
    assert e_tol[1] < 1e-6 and e_tol[1] < 1e-2 * e_tol[0]


def test_batch_equals_single_runs():
    base = Yao2012Parameters()
    protocols = [StimulationProtocol.yao2012(burst_frequency=f) for f in (4.0, 5.0, 6.0)]
    # the third member has other moment arms and no fatigue: it runs in its own group
    overrides = [{"B_FE": 0.05}, {"Fmax_FCU": 90.0},
                 {"J_RUD": 1e-3, "fatigue": 0.0, "r_FE_FCU": 0.012}]
    batch = simulate(base, protocols, (0.0, 1.5), batch=overrides)
    assert batch.batch_size == 3 and batch.angles.shape == (3, 1501, 3) and batch.ok
    for i in range(3):
        single = simulate(dataclasses.replace(base, **overrides[i]), protocols[i], (0.0, 1.5))
        one = batch.member(i)
        for name in ("angles", "velocities", "accelerations", "activations", "fatigue",
                     "forces", "pulse_width"):
            np.testing.assert_array_equal(getattr(one, name), getattr(single, name), name)
    assert np.all(batch.fatigue[2] == 1.0) and batch.fatigue[0].min() < 1.0
    # a sequence of parameter records is a batch too; progress is reported per member
    calls = []
    simulate([base, base], protocols[1], (0.0, 0.2), progress=lambda d, n, info: calls.append((d, n)))
    assert calls[-1] == (2, 2)


def test_sampled_train_and_monsabert_geometry():
    t = np.linspace(0.0, 1.0, 11)
    pw = 300e-6 * (np.arange(11) % 2)
    prot = StimulationProtocol(muscle_names=("FCU",),
                               trains=(SampledTrain(times=tuple(t), pulse_widths=tuple(pw)),),
                               frequency=(20.0,))
    tr = simulate(Yao2012Parameters(), prot, (0.0, 1.0))
    np.testing.assert_array_equal(tr.pulse_width[:, 3], prot.pulse_width(tr.time)[:, 0])
    assert tr.activations[:, 3].max() > 0.1 and np.all(tr.activations[:, [0, 1, 2]] == 0)
    g = Yao2012Parameters(g=0.0)
    for muscle, signs in (("ECRB", (-1, -1, 1)), ("FCU", (1, 1, 1))):
        tm = simulate(g, _alone(muscle), (0.0, 0.5), moment_arms="monsabert2018")
        assert np.all(np.sign(tm.angles[-1]) == signs), muscle


def test_bad_input_and_divergence():
    p = Yao2012Parameters()
    with pytest.raises(CarpusError, match="t1 > t0"):
        simulate(p, None, (0.0, -1.0))
    with pytest.raises(CarpusError, match="stimulates 'PL'.*ECRB"):
        simulate(p, _alone("PL"), (0.0, 0.1))
    with pytest.raises(SpecError, match="batch sizes"):
        simulate([p, p], [None, None, None], (0.0, 0.1))
    with pytest.raises(SpecError, match="x0 must be a State"):
        simulate(p, None, (0.0, 0.1), np.zeros(5))
    with pytest.raises(SpecError, match="on_failure"):
        simulate(p, None, (0.0, 0.1), on_failure="ignore")
    runaway = Yao2012Parameters(Fmax_ECRB=1e5, ltilde0_ECRB=1.0, eps_FL=100.0, **NO_PASSIVE)
    with pytest.raises(CarpusError, match=r"diverged .* at t = [0-9.e-]+ s: angles \(deg\)"):
        simulate(runaway, _alone("ECRB", 500e-6), (0.0, 2.0))
    # reported per member: the runaway stops, its neighbour runs to the end
    both = simulate([runaway, p], _alone("ECRB", 500e-6), (0.0, 2.0), on_failure="report")
    assert both.status[0] != 0 and both.status[1] == 0 and not both.ok
    assert both.t_reached[0] < 2.0 and np.isnan(both.angles[0, -1]).all()
    assert np.isfinite(both.angles[1]).all() and both.message[0] != "ok"
