"""Rigid and elastic tendons: geometry, equilibrium residual, limits, ODE form."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from muscle_helpers import FAMILIES, mtu_grid, wrist_params

from carpus.errors import CarpusError, SpecError
from carpus.muscles import (
    CurveSet,
    EquilibriumTendonSolver,
    MuscleTendonParameters,
    ThelenTendonForceStrain,
    equilibrium_elastic_tendon,
    fiber_length_derivative,
    pennation_angle,
    rigid_tendon,
)


def _activation_grid(n_len: int, n_mus: int = 3) -> np.ndarray:
    return np.linspace(0.0, 1.0, 6)[:, None, None] * np.ones((1, n_len, n_mus))


@pytest.mark.parametrize("family", FAMILIES)
def test_equilibrium_residual_below_1e9_newton(family):
    p = wrist_params(family)
    lmt = mtu_grid(p, 15)
    a = _activation_grid(15)
    st = equilibrium_elastic_tendon(p, lmt, np.zeros_like(lmt), a)
    assert st.converged.all()
    assert np.max(np.abs(st.residual)) <= 1e-9
    # the returned record is consistent: recompute the balance from its fields
    ft = st.tendon_force
    fm_along = st.fiber_force * np.cos(st.pennation_angle)
    np.testing.assert_allclose(ft - fm_along, st.residual, atol=1e-9)
    # geometry: l_MT = l_t + l_m cos(phi), constant thickness
    np.testing.assert_allclose(st.tendon_length + st.fiber_length * np.cos(st.pennation_angle),
                               np.broadcast_to(lmt, st.fiber_length.shape), atol=1e-15)
    np.testing.assert_allclose(st.fiber_length * np.sin(st.pennation_angle),
                               np.broadcast_to(p.fiber_height, st.fiber_length.shape), rtol=1e-12)
    np.testing.assert_allclose(st.tendon_strain,
                               (st.tendon_length - p.tendon_slack_length) / p.tendon_slack_length,
                               atol=1e-12)


def test_rigid_tendon_geometry_and_velocity():
    p = wrist_params("degroote2016")
    lmt = mtu_grid(p, 7)
    v = np.full_like(lmt, 0.05)
    st = rigid_tendon(p, lmt, v, 0.7)
    h = p.fiber_height
    np.testing.assert_allclose(st.fiber_length, np.sqrt((lmt - p.tendon_slack_length) ** 2 + h**2))
    np.testing.assert_allclose(st.tendon_length, np.broadcast_to(p.tendon_slack_length, lmt.shape))
    np.testing.assert_allclose(st.fiber_velocity, v * np.cos(st.pennation_angle))
    # velocity = d l_m / d t along l_MT(t) = lmt + v t
    dt = 1e-7
    st2 = rigid_tendon(p, lmt + v * dt, v, 0.7)
    np.testing.assert_allclose((st2.fiber_length - st.fiber_length) / dt, st.fiber_velocity,
                               rtol=1e-5)
    np.testing.assert_allclose(st.tendon_force, st.fiber_force * np.cos(st.pennation_angle))
    assert st.converged.all() and np.all(st.residual == 0) and np.all(st.tendon_strain == 0)
    # force law: F = s F_max [a f_A f_V + f_P] along the fibre
    cs = p.curves[0]
    lt = st.normalized_fiber_length
    vt = st.normalized_fiber_velocity
    expect = p.max_isometric_force * (0.7 * cs.active_force_length.value(lt)
                                      * cs.force_velocity.value(vt)
                                      + cs.passive_force_length.value(lt))
    np.testing.assert_allclose(st.fiber_force, expect, rtol=1e-12)


def test_rigid_flags_impossible_geometry():
    p = wrist_params()
    lmt = p.tendon_slack_length * np.array([[0.9], [1.1]])
    st = rigid_tendon(p, lmt, 0.0, 0.5)
    assert not st.converged[0].any() and st.converged[1].all()


@pytest.mark.parametrize("family", ["thelen2003", "degroote2016", "millard2012"])
def test_elastic_tends_to_rigid_as_tendon_stiffens(family):
    base = wrist_params(family)
    lmt = mtu_grid(base, 7, 0.8, 1.2)
    errors = []
    for e0 in (4e-2, 4e-3, 4e-4, 4e-5):
        cs = dataclasses.replace(base.curves[0],
                                 tendon_force_strain=ThelenTendonForceStrain(strain_at_one=e0))
        p = dataclasses.replace(base, curves=(cs,) * 3)
        el = equilibrium_elastic_tendon(p, lmt, 0.0, 0.8)
        ri = rigid_tendon(p, lmt, 0.0, 0.8)
        assert el.converged.all()
        assert np.all(np.abs(el.residual) <= 1e-9 * np.maximum(1.0, el.tendon_force * 1e3))
        errors.append(np.max(np.abs(el.fiber_length - ri.fiber_length) / p.optimal_fiber_length))
        ferr = np.max(np.abs(el.tendon_force - ri.tendon_force)) / p.max_isometric_force.max()
    assert all(b < a / 5 for a, b in zip(errors, errors[1:], strict=False))
    assert errors[-1] < 1e-3 and ferr < 5e-3


def test_unbracketed_elements_fall_back_to_rigid_and_are_flagged():
    p = wrist_params("ceinms")
    # far too long: the fibre would need > 2 l_opt even with a slack tendon
    lmt = (p.tendon_slack_length + 3.0 * p.optimal_fiber_length)[None, :]
    lmt = np.concatenate([lmt, mtu_grid(p, 1, 1.0, 1.0)])
    st = equilibrium_elastic_tendon(p, lmt, 0.0, 0.5)
    assert not st.converged[0].any() and st.converged[1].all()
    ri = rigid_tendon(p, lmt, 0.0, 0.5)
    np.testing.assert_array_equal(st.fiber_length[0], ri.fiber_length[0])
    assert np.all(np.isfinite(st.tendon_force)) and np.all(np.isfinite(st.fiber_force))


def test_solver_bounds_validated():
    with pytest.raises(SpecError, match="EquilibriumTendonSolver: force_tolerance must be > 0"):
        EquilibriumTendonSolver(force_tolerance=0.0)
    with pytest.raises(SpecError, match="lower_bound < upper_bound"):
        EquilibriumTendonSolver(lower_bound=2.0, upper_bound=1.0)
    with pytest.raises(SpecError, match="velocity must be"):
        EquilibriumTendonSolver(velocity="millard")
    with pytest.raises(SpecError, match="max_iterations"):
        EquilibriumTendonSolver(max_iterations=0)


def test_velocity_choices():
    p = wrist_params("degroote2016")
    lmt = mtu_grid(p, 5)
    v = np.full_like(lmt, -0.1)
    rigid_v = equilibrium_elastic_tendon(p, lmt, v, 0.5)
    zero_v = equilibrium_elastic_tendon(p, lmt, v, 0.5,
                                        solver=EquilibriumTendonSolver(velocity="zero"))
    static = equilibrium_elastic_tendon(p, lmt, 0.0, 0.5)
    np.testing.assert_array_equal(zero_v.fiber_length, static.fiber_length)
    np.testing.assert_allclose(rigid_v.fiber_velocity, rigid_tendon(p, lmt, v, 0.5).fiber_velocity)
    assert np.all(rigid_v.tendon_force < static.tendon_force)  # shortening lowers force
    assert np.max(np.abs(rigid_v.residual)) <= 1e-9


def test_gamma_shifts_active_optimum():
    base = wrist_params("thelen2003")
    p = dataclasses.replace(base, gamma=0.15)
    lopt = base.optimal_fiber_length
    # rigid tendon at l_m = l_opt(a): the active force-length multiplier is 1
    a = 0.4
    lm = lopt * (0.15 * (1 - a) + 1)
    lmt = base.tendon_slack_length + np.sqrt(lm**2 - base.fiber_height**2)
    st = rigid_tendon(p, lmt[None], 0.0, a)
    np.testing.assert_allclose(st.active_fiber_force[0], a * base.max_isometric_force, rtol=1e-9)


def test_strength_scales_forces():
    base = wrist_params("degroote2016")
    lmt = mtu_grid(base, 5)
    s1 = equilibrium_elastic_tendon(base, lmt, 0.0, 0.6)
    p2 = dataclasses.replace(base, strength=2.0, max_isometric_force=base.max_isometric_force / 2)
    s2 = equilibrium_elastic_tendon(p2, lmt, 0.0, 0.6)
    np.testing.assert_allclose(s1.tendon_force, s2.tendon_force, rtol=1e-9)


def test_pennation_angle_rule():
    p = wrist_params()
    np.testing.assert_allclose(pennation_angle(p, p.optimal_fiber_length), p.pennation_angle)
    assert np.all(pennation_angle(p, 0.5 * p.fiber_height) == np.pi / 2)


@pytest.mark.parametrize("family", FAMILIES)
def test_ode_consistent_with_force_balance(family):
    p = wrist_params(family, damping=0.1)
    lmt = mtu_grid(p, 7, 0.85, 1.15)
    a = 0.6
    eq = equilibrium_elastic_tendon(p, lmt, 0.0, a)
    # at the static equilibrium the fibre does not move
    np.testing.assert_allclose(fiber_length_derivative(p, eq.fiber_length, lmt, a), 0.0,
                               atol=1e-9)
    # off equilibrium: the returned velocity balances the forces
    lm = eq.fiber_length * 1.01
    v = fiber_length_derivative(p, lm, lmt, a)
    vt = v / (p.optimal_fiber_length * p.max_contraction_velocity)
    inside = np.abs(vt) < 1 - 1e-9
    assert inside.mean() > 0.5
    cphi = np.cos(pennation_angle(p, lm))
    sf = p.max_isometric_force
    for i, cs in enumerate(p.curves):
        lt = lm[:, i] / p.optimal_fiber_length[i]
        ft = cs.tendon_force_strain.value(
            (lmt[:, i] - lm[:, i] * cphi[:, i] - p.tendon_slack_length[i])
            / p.tendon_slack_length[i])
        fm = (a * cs.active_force_length.value(lt) * cs.force_velocity.value(vt[:, i])
              + cs.passive_force_length.value(lt) + 0.1 * vt[:, i])
        bal = sf[i] * (ft - fm * cphi[:, i])
        assert np.all(np.abs(bal[inside[:, i]]) < 1e-8)


def test_ode_integrates_to_equilibrium():
    p = wrist_params("degroote2016", damping=0.1)
    lmt = mtu_grid(p, 1, 1.0, 1.0)[0]
    a = 0.5
    target = equilibrium_elastic_tendon(p, lmt, 0.0, a).fiber_length
    lm = p.optimal_fiber_length.copy()
    dt = 1e-4
    for _ in range(3000):
        k1 = fiber_length_derivative(p, lm, lmt, a)
        k2 = fiber_length_derivative(p, lm + 0.5 * dt * k1, lmt, a)
        lm = lm + dt * k2
    np.testing.assert_allclose(lm, target, rtol=1e-6)


def test_bad_inputs():
    p = wrist_params()
    lmt = mtu_grid(p, 3)
    with pytest.raises(CarpusError, match="activation must lie in"):
        equilibrium_elastic_tendon(p, lmt, 0.0, 1.5)
    with pytest.raises(CarpusError, match="finite"):
        rigid_tendon(p, np.where(lmt > 0.25, np.nan, lmt), 0.0, 0.5)
    with pytest.raises(CarpusError, match="broadcast|last axis"):
        rigid_tendon(p, lmt[:, :2], 0.0, 0.5)
    with pytest.raises(CarpusError, match="fiber_length must exceed"):
        fiber_length_derivative(p, np.full(3, 1e-4), lmt[0], 0.5)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("max_isometric_force", [-1.0, 1.0, 1.0], "max_isometric_force must be > 0; got -1"),
    ("optimal_fiber_length", [0.06, -0.08, 0.05], "optimal_fiber_length must be > 0; got -0.08"),
    ("tendon_slack_length", [0.2, 0.2, 0.0], "tendon_slack_length must be > 0"),
    ("pennation_angle", [0.0, 0.0, 2.0], "pennation_angle must be in"),
    ("strength", -1.0, "strength must be > 0"),
    ("gamma", 1.5, "gamma must be in"),
    ("damping", -0.1, "damping must be >= 0"),
    ("max_contraction_velocity", 0.0, "max_contraction_velocity must be > 0"),
    ("max_isometric_force", [1.0, 2.0], "optimal_fiber_length must have shape"),
])
def test_parameter_bounds(field, value, message):
    with pytest.raises(SpecError, match="MuscleTendonParameters: " + message):
        wrist_params(**{field: value})


def test_from_model(monsabert):
    with pytest.raises(SpecError, match="monsabert2018.*curves="):
        MuscleTendonParameters.from_model(monsabert)
    p = MuscleTendonParameters.from_model(monsabert, curves="thelen2003", gamma=0.15)
    assert p.n_muscles == monsabert.n_muscles and p.names == monsabert.muscle_names
    np.testing.assert_array_equal(p.max_isometric_force, monsabert.max_isometric_force)
    assert np.all(p.gamma == 0.15) and all(isinstance(c, CurveSet) for c in p.curves)
    assert not p.max_isometric_force.flags.writeable
