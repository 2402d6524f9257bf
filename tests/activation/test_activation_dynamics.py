"""First-order and De Groote activation laws and their integrator."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from carpus.activation import (
    AbstractActivation,
    DeGrooteActivation,
    FirstOrderActivation,
    integrate_activation,
    yao2012_value,
)
from carpus.errors import CarpusError, SpecError

LAWS = [FirstOrderActivation(), DeGrooteActivation(), DeGrooteActivation(b=10.0)]


def smooth_u(t):
    return 0.5 + 0.4 * np.sin(2 * np.pi * 3.0 * t) * np.cos(2 * np.pi * 0.7 * t)


def test_defaults_are_the_papers_values():
    fo = FirstOrderActivation()
    assert (fo.tau_act, fo.tau_deact) == (yao2012_value("tau_act"), yao2012_value("tau_deact"))
    dg = DeGrooteActivation()
    assert (dg.tau_act, dg.tau_deact, dg.b) == (0.015, 0.060, 0.1)


def test_first_order_derivative_is_the_yao_zhang_form():
    law = FirstOrderActivation(tau_act=0.03, tau_deact=0.08)
    a, u = np.meshgrid(np.linspace(0, 1, 7), np.linspace(0, 1, 5))
    expected = (u**2 - u * a) / 0.03 + (u - a) / 0.08
    np.testing.assert_allclose(law.derivative(a, u), expected, rtol=1e-14, atol=1e-12)


def test_de_groote_derivative_matches_the_paper_formula():
    law = DeGrooteActivation(b=3.0)
    a, u = np.meshgrid(np.linspace(0, 1, 7), np.linspace(0, 1, 5))
    f = 0.5 * np.tanh(3.0 * (u - a)) + 0.5
    expected = (f / (0.015 * (0.5 + 1.5 * a)) + (0.5 + 1.5 * a) / 0.060 * (1 - f)) * (u - a)
    np.testing.assert_allclose(law.derivative(a, u), expected, rtol=1e-14, atol=1e-12)


@pytest.mark.parametrize("law", LAWS, ids=repr)
def test_steady_state_activation_equals_excitation(law):
    t = np.linspace(0.0, 2.0, 401)
    levels = np.array([[0.0, 0.1, 0.35], [0.6, 0.9, 1.0]])
    u = np.broadcast_to(levels, (t.size, 2, 3))
    a = integrate_activation(law, u, t, a0=0.5).activation
    assert a.shape == u.shape
    np.testing.assert_allclose(a[-1], levels, atol=1e-9)
    np.testing.assert_allclose(law.derivative(levels, levels), 0.0, atol=0)


def test_first_order_step_is_exact_for_a_held_excitation():
    law = FirstOrderActivation()
    t = np.array([0.0, 0.013, 0.05, 0.2])
    u = np.full((4,), 0.8)
    a = integrate_activation(law, u, t, a0=0.1).activation
    k = 0.8 / 0.04 + 1 / 0.07
    np.testing.assert_allclose(a, 0.8 + (0.1 - 0.8) * np.exp(-k * t), rtol=1e-14)


@pytest.mark.parametrize("law", LAWS, ids=repr)
def test_integrator_converges_at_second_order(law):
    t_end = 0.5
    ref = solve_ivp(lambda t, a: law.derivative(a, smooth_u(t)), (0, t_end), [0.05],
                    rtol=1e-12, atol=1e-14, method="DOP853").y[0, -1]
    errors = []
    for n in (50, 100, 200, 400):
        t = np.linspace(0, t_end, n + 1)
        errors.append(abs(integrate_activation(law, smooth_u(t), t, a0=0.05).activation[-1] - ref))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.8), orders


@pytest.mark.parametrize("law", LAWS, ids=repr)
def test_huge_steps_stay_bounded(law):
    t = np.array([0.0, 1.0, 1.5, 10.0])
    u = np.array([0.0, 1.0, 0.0, 0.7])
    a = integrate_activation(law, u, t, a0=1.0).activation
    assert np.all((a >= 0) & (a <= 1))


def test_batch_equals_loop_and_nonuniform_grid():
    law = DeGrooteActivation(b=10.0)
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(1e-4, 2e-3, 300))
    u = rng.uniform(0, 1, (300, 3, 2))
    a0 = rng.uniform(0, 1, (3, 2))
    batch = integrate_activation(law, u, t, a0=a0).activation
    for i in range(3):
        for j in range(2):
            one = integrate_activation(law, u[:, i, j], t, a0=a0[i, j]).activation
            np.testing.assert_array_equal(batch[:, i, j], one)


def test_user_defined_law_uses_the_same_scheme():
    @dataclass(frozen=True, slots=True, kw_only=True)
    class Mine(AbstractActivation):
        tau_act: float = 0.04
        tau_deact: float = 0.07

        def rate(self, a, u):
            return np.asarray(u) / self.tau_act + 1 / self.tau_deact + 0 * np.asarray(a)

    t = np.linspace(0, 0.3, 101)
    u = smooth_u(t)[:, None] * np.ones(2)
    mine = integrate_activation(Mine(), u, t).activation
    compiled = integrate_activation(FirstOrderActivation(), u, t).activation
    np.testing.assert_allclose(mine, compiled, rtol=1e-13)


@pytest.mark.parametrize("cls", [FirstOrderActivation, DeGrooteActivation])
def test_laws_are_frozen_and_validated(cls):
    law = cls()
    with pytest.raises(dataclasses.FrozenInstanceError):
        law.tau_act = 1.0  # type: ignore[misc]
    for bad in (0.0, -0.01, np.nan):
        with pytest.raises(SpecError, match=rf"{cls.__name__}\.tau_act"):
            cls(tau_act=bad)
        with pytest.raises(SpecError, match=rf"{cls.__name__}\.tau_deact"):
            cls(tau_deact=bad)
    with pytest.raises(SpecError, match="DeGrooteActivation.b"):
        DeGrooteActivation(b=0.0)


def test_bad_excitation_and_grid_raise():
    law = FirstOrderActivation()
    t = np.linspace(0, 1, 5)
    u = np.full((5, 2), 0.5)
    u[3, 1] = np.nan
    with pytest.raises(CarpusError, match=r"sample 3, channel \(1,\)"):
        integrate_activation(law, u, t)
    with pytest.raises(CarpusError, match="in \\[0, 1\\]"):
        integrate_activation(law, np.full(5, 1.2), t)
    with pytest.raises(CarpusError, match="increase"):
        integrate_activation(law, np.zeros(5), t[::-1])
    with pytest.raises(CarpusError, match="shape"):
        integrate_activation(law, np.zeros(4), t)
    with pytest.raises(CarpusError, match="a0"):
        integrate_activation(law, np.zeros(5), t, a0=2.0)
