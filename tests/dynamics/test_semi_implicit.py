"""Fixed-step semi-implicit Euler (MuJoCo's integrator): order, symplecticity, MuJoCo.

Truths: the closed-form solution of a damped linear oscillator (first-order
convergence), the exact invariant of the symplectic Euler map on the harmonic
oscillator (``v^2 + w x^2 - h w x v``, conserved to rounding: no energy drift), and
MuJoCo's own ``mj_step`` loop (integrator 0) on the Monsabert wrist exported with
``write_mjcf``: the passive chain under gravity (the same equations, so the same
trajectory to rounding) and the muscle-driven job of ``benchmarks/bench_forward.py``
(different muscle curves: the difference is measured, not zero).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import carpus
from carpus.cli.simulate import INTEGRATORS
from carpus.dynamics import integrators as I
from carpus.dynamics.controls import ConstantControls
from carpus.dynamics.forward import simulate
from carpus.errors import CarpusError, SpecError

OMEGA2, DAMPING = 4.0, 0.3  # x'' = -OMEGA2 x - DAMPING x'
# measured: observed orders 1.004, 1.002, 1.001 (h = 1/100 ... 1/800), error 9.1e-3 at h = 1/100
MEASURED_ERROR_H100 = 9.1e-3
# measured: the invariant's relative change over 10^5 steps, 3.4e-14 (rounding)
MEASURED_INVARIANT = 3.4e-14
# measured: passive Monsabert chain, carpus vs MuJoCo, 500 steps of 2 ms: 8.7e-14 rad
# (the hand swings over 4 rad; semi-implicit vs an exact solution differs by 0.07 rad)
MEASURED_PASSIVE_VS_MUJOCO = 8.7e-14
# measured: the muscle-driven job, carpus (Thelen 2003 curves) vs MuJoCo (its own), deg
MEASURED_DRIVEN_VS_MUJOCO_DEG = 27.4


@numba.njit(cache=True)
def _oscillator(t, y, dy, data):  # pragma: no cover
    dy[0] = y[1]
    dy[1] = -data[0][0] * y[0] - data[0][1] * y[1]
    return 0


def _closed_form(t: np.ndarray) -> np.ndarray:
    """x(t) of x'' + c x' + w x = 0 from x = 1, x' = 0 (underdamped)."""
    a = DAMPING / 2
    wd = math.sqrt(OMEGA2 - a * a)
    return np.exp(-a * t) * (np.cos(wd * t) + a / wd * np.sin(wd * t))


def _solve(h: float, n_pos: int, t_end: float, omega2: float = OMEGA2,
           damping: float = DAMPING) -> I.IntegrationResult:
    t = np.linspace(0.0, t_end, 11)
    return I.solve_ivp_compiled(_oscillator, (np.array([omega2, damping]),), [1.0, 0.0], t,
                                I.SemiImplicitSettings(step=h), n_positions=n_pos)


def test_first_order_convergence_against_the_closed_form():
    errors = []
    for k in range(4):
        h = 0.01 / 2 ** k
        res = _solve(h, 1, 5.0)
        assert res.ok and res.n_steps == round(5.0 / h) and res.n_rhs == res.n_steps
        errors.append(np.abs(res.y[:, 0] - _closed_form(res.t)).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 1.0, atol=0.04)  # measured within 0.004
    assert errors[0] <= 10 * MEASURED_ERROR_H100


def test_symplectic_invariant_is_conserved_and_explicit_euler_drifts():
    h, w = 0.01, OMEGA2
    t = np.arange(0.0, 1000.0 + h / 2, 1.0)  # outputs on the step grid: no interpolation
    args = (_oscillator, (np.array([w, 0.0]),), [1.0, 0.0], t)
    sym = I.solve_ivp_compiled(*args, I.SemiImplicitSettings(step=h), n_positions=1)
    x, v = sym.y[:, 0], sym.y[:, 1]
    invariant = v * v + w * x * x - h * w * x * v
    assert np.abs(invariant / invariant[0] - 1).max() <= 10 * MEASURED_INVARIANT
    energy = 0.5 * (v * v + w * x * x)
    # so the energy stays in a band of O(h), without drift: |h w x v| <= d (v^2 + w x^2)
    # with d = h sqrt(w) / 2 gives |E/E0 - 1| <= d / (1 - d) at every step
    d = h * math.sqrt(w) / 2
    band = np.abs(energy / energy[0] - 1)
    assert band.max() <= d / (1 - d)
    assert band[-100:].max() <= 1.01 * band[:100].max()  # the last 100 s: no wider
    # explicit Euler (no positions): energy grows by (1 + h^2 w) per step
    exp = I.solve_ivp_compiled(*args, I.SemiImplicitSettings(step=h), n_positions=0)
    e_exp = 0.5 * (exp.y[-1, 1] ** 2 + w * exp.y[-1, 0] ** 2)
    np.testing.assert_allclose(e_exp / 0.5 / w, (1 + h * h * w) ** round(1000.0 / h), rtol=1e-9)


def test_names_settings_and_bad_input():
    assert INTEGRATORS == I.INTEGRATOR_NAMES
    s = I.settings_for("semi-implicit", rtol=1e-6, atol=1e-8)
    assert isinstance(s, I.SemiImplicitSettings) and s.step == 0.002
    assert I.settings_for("semi-implicit", max_step=0.001).step == 0.001
    assert I.integrator_function(s) is I.semi_implicit_euler
    with pytest.raises(SpecError, match="SemiImplicitSettings.step must be > 0; got 0"):
        I.SemiImplicitSettings(step=0)
    with pytest.raises(CarpusError, match="no field 'order'"):
        I.settings_for("semi-implicit", order=5)
    with pytest.raises(CarpusError, match=r"n_positions must be an integer in \[0, 1\]; got 2"):
        I.solve_ivp_compiled(_oscillator, (np.array([1.0, 0.0]),), [1.0, 0.0], [0.0, 1.0],
                             I.SemiImplicitSettings(), n_positions=2)


def _monsabert(passive_only: bool):
    from carpus.models import model_spec
    from carpus.models.variants import with_cylinders

    spec = with_cylinders(model_spec("monsabert2018"), "_flex")
    if passive_only:
        spec = dataclasses.replace(spec, muscles=(), wrap_cylinders=(), passive_moments=())
    return spec, carpus.compile(spec)


def _mujoco_run(mujoco, xml: str, u: np.ndarray, n_step: int) -> np.ndarray:
    mm = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(mm)
    assert mm.opt.integrator == 0 and mm.opt.timestep == 0.002
    d.ctrl[:] = u
    d.act[:] = u
    qs = [d.qpos.copy()]
    for _ in range(n_step):
        mujoco.mj_step(mm, d)
        qs.append(d.qpos.copy())
    return np.array(qs)


def test_passive_chain_equals_mujocos_euler_step_for_step():
    mujoco = pytest.importorskip("mujoco")
    from carpus.io.mjcf_write import mjcf_document

    spec, model = _monsabert(passive_only=True)
    q_mj = _mujoco_run(mujoco, mjcf_document(spec).decode(), np.zeros(0), 500)
    sim = simulate(model, None, (0.0, 1.0), settings=I.SemiImplicitSettings(step=0.002),
                   report_interval=0.002)
    assert sim.ok and int(sim.n_steps[0]) == 500
    diff = np.abs(sim.q[0] - q_mj).max()
    assert np.ptp(q_mj[:, 0]) > 1.0  # the hand swings: a real test of the dynamics
    assert diff <= 10 * MEASURED_PASSIVE_VS_MUJOCO


def test_muscle_driven_monsabert_against_mujoco():
    mujoco = pytest.importorskip("mujoco")
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    try:
        from bench_forward import DEFAULT_EXCITATION, JOB, mujoco_model
    finally:
        sys.path.pop(0)
    spec, model = _monsabert(passive_only=False)
    xml, _ = mujoco_model(spec, model)
    u = np.full(model.n_muscles, DEFAULT_EXCITATION)
    for name, v in JOB.items():
        u[model.muscle(name)] = v
    q_mj = _mujoco_run(mujoco, xml.decode(), u, 500)
    ctl = ConstantControls(values=JOB, default=DEFAULT_EXCITATION)
    sim = simulate(model, ctl, (0.0, 1.0), settings=I.SemiImplicitSettings(step=0.002),
                   report_interval=0.002, tendon="rigid", curves="thelen2003")
    assert sim.ok
    diff = float(np.rad2deg(np.abs(sim.q[0] - q_mj)).max())
    # both flex under gravity to 50-65 deg; the muscle curves and passive moments differ
    assert 40 < np.rad2deg(q_mj[-1, 0]) < 70 and 40 < np.rad2deg(sim.q[0, -1, 0]) < 70
    assert diff <= 10 * MEASURED_DRIVEN_VS_MUJOCO_DEG
