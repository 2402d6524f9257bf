"""carpus muscles against OpenSim 4 muscles in static equilibrium (needs ``opensim``).

A one-DoF model: a body on a slider, the muscle from the ground origin to the
body origin, so the MTU length equals the slider coordinate. For each (MTU
length, activation) the coordinate is set, the speed is 0, ``equilibrateMuscles``
is called and the fibre length, fibre force and tendon force are compared.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from lxml import etree

from carpus.io.osim_muscles import opensim_muscle
from carpus.muscles import (
    MuscleTendonParameters,
    degroote2016_curves,
    equilibrium_elastic_tendon,
    millard2012_curves,
    thelen2003_curves,
)

osim = pytest.importorskip("opensim", reason="opensim is not installed")

F_MAX, L_OPT, L_TS, PHI0 = 300.0, 0.06, 0.24, 0.15
LENGTHS = L_TS + L_OPT * math.cos(PHI0) * np.linspace(0.75, 1.35, 9)
ACTIVATIONS = np.array([0.05, 0.2, 0.5, 0.8, 1.0])
KT = 35.0


def _opensim_muscle(kind: str):
    if kind.endswith("_defaults"):  # every property at OpenSim 4.6's default
        cls = {"thelen2003": "Thelen2003Muscle", "millard2012": "Millard2012EquilibriumMuscle",
               "degroote2016": "DeGrooteFregly2016Muscle"}[kind[:-len("_defaults")]]
        mus = getattr(osim, cls)()
        mus.setName("m")
        mus.set_max_isometric_force(F_MAX)
        mus.set_optimal_fiber_length(L_OPT)
        mus.set_tendon_slack_length(L_TS)
        mus.set_pennation_angle_at_optimal(PHI0)
    elif kind == "thelen2003":
        mus = osim.Thelen2003Muscle("m", F_MAX, L_OPT, L_TS, PHI0)
        # the Thelen 2003 paper's constants (OpenSim's defaults differ)
        mus.set_FmaxTendonStrain(0.04)
        mus.set_KshapePassive(4.0)
        mus.set_Flen(1.4)
    elif kind == "degroote2016":
        mus = osim.DeGrooteFregly2016Muscle()
        mus.setName("m")
        mus.set_max_isometric_force(F_MAX)
        mus.set_optimal_fiber_length(L_OPT)
        mus.set_tendon_slack_length(L_TS)
        mus.set_pennation_angle_at_optimal(PHI0)
        mus.set_ignore_tendon_compliance(False)
        mus.set_tendon_strain_at_one_norm_force(math.log(6.0) / KT)
    elif kind == "millard2012":
        # the classic Hill formulation (no fibre damping)
        mus = osim.Millard2012EquilibriumMuscle("m", F_MAX, L_OPT, L_TS, PHI0)
        mus.set_fiber_damping(0.0)
    elif kind == "millard2012_damped":
        # OpenSim's default: fibre damping 0.1 (no force at zero fibre velocity)
        mus = osim.Millard2012EquilibriumMuscle("m", F_MAX, L_OPT, L_TS, PHI0)
        assert mus.get_fiber_damping() == pytest.approx(0.1)
    else:
        raise ValueError(kind)
    return mus


def _opensim_grid(kind: str) -> np.ndarray:
    """(n_len, n_act, 3): fibre length, fibre force, tendon force from OpenSim."""
    model = osim.Model()
    model.setGravity(osim.Vec3(0))
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
    model.addBody(body)
    model.addJoint(osim.SliderJoint("s", model.getGround(), osim.Vec3(0), osim.Vec3(0),
                                    body, osim.Vec3(0), osim.Vec3(0)))
    mus = _opensim_muscle(kind)
    mus.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    mus.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(mus)
    state = model.initSystem()
    coord = model.getCoordinateSet().get(0)
    out = np.empty((LENGTHS.size, ACTIVATIONS.size, 3))
    for i, length in enumerate(LENGTHS):
        for j, a in enumerate(ACTIVATIONS):
            coord.setValue(state, float(length))
            coord.setSpeedValue(state, 0.0)
            mus.setActivation(state, float(a))
            model.equilibrateMuscles(state)
            model.realizeDynamics(state)
            assert mus.getLength(state) == pytest.approx(length, rel=1e-12)
            out[i, j] = (mus.getFiberLength(state), mus.getFiberForce(state),
                         mus.getTendonForce(state))
    return out


def _carpus_grid(curves) -> np.ndarray:
    p = MuscleTendonParameters(max_isometric_force=[F_MAX], optimal_fiber_length=[L_OPT],
                               tendon_slack_length=[L_TS], pennation_angle=[PHI0],
                               curves=(curves,))
    lmt = np.broadcast_to(LENGTHS[:, None, None], (LENGTHS.size, ACTIVATIONS.size, 1))
    act = np.broadcast_to(ACTIVATIONS[None, :, None], lmt.shape)
    st = equilibrium_elastic_tendon(p, lmt, 0.0, act)
    assert st.converged.all()
    return np.stack([st.fiber_length[..., 0], st.fiber_force[..., 0], st.tendon_force[..., 0]],
                    axis=-1)


def _relative_error(ours: np.ndarray, ref: np.ndarray) -> float:
    # fibre length relative to l_opt, forces relative to max(|F|, 1e-3 F_max)
    err_l = np.abs(ours[..., 0] - ref[..., 0]) / np.abs(ref[..., 0])
    err_f = np.abs(ours[..., 1:] - ref[..., 1:]) / np.maximum(np.abs(ref[..., 1:]), 1e-3 * F_MAX)
    return float(max(err_l.max(), err_f.max()))


def _defaults(cls: str):
    """The curves :mod:`carpus.io.osim_muscles` gives a muscle whose file omits every property."""
    def fail(el, msg):
        return AssertionError(msg)
    return opensim_muscle(etree.Element(cls), fail).curves


# bounds: 10x the measured relative error, at most 1e-6 (measured: Thelen 2.3e-8,
# De Groote 1.6e-9, Millard 1.05e-7 undamped and damped; with OpenSim's defaults
# Thelen 2.2e-8, De Groote 9.6e-10, Millard (damped) 1.05e-7)
@pytest.mark.parametrize(("kind", "curves", "bound"), [
    ("thelen2003", thelen2003_curves(), 2.3e-7),
    ("degroote2016", degroote2016_curves("opensim"), 1.6e-8),
    ("millard2012", millard2012_curves(), 1e-6),
    ("millard2012_damped", millard2012_curves("damped"), 1e-6),
    ("thelen2003_defaults", _defaults("Thelen2003Muscle"), 2.2e-7),
    ("degroote2016_defaults", _defaults("DeGrooteFregly2016Muscle"), 9.6e-9),
    ("millard2012_defaults", _defaults("Millard2012EquilibriumMuscle"), 1e-6),
])
def test_matches_opensim(kind, curves, bound):
    err = _relative_error(_carpus_grid(curves), _opensim_grid(kind))
    assert err <= bound, f"{kind}: max relative error {err:.2e}"


def test_millard2012_curve_set_is_the_muscles_own():
    """The curves OpenSim's muscle uses after finalising equal carpus's set, per variant."""
    v = np.linspace(-1.2, 1.2, 97)
    lce = np.linspace(0.2, 2.0, 97)
    for damping, variant in ((0.0, "classic"), (0.1, "damped")):
        mus = osim.Millard2012EquilibriumMuscle("m", F_MAX, L_OPT, L_TS, PHI0)
        mus.set_fiber_damping(damping)
        mus.finalizeFromProperties()
        cs = millard2012_curves(variant)
        fv, fal = mus.getForceVelocityCurve(), mus.getActiveForceLengthCurve()
        np.testing.assert_allclose(cs.force_velocity.value(v),
                                   [fv.calcValue(float(x)) for x in v], atol=1e-12)
        np.testing.assert_allclose(cs.active_force_length.value(lce),
                                   [fal.calcValue(float(x)) for x in lce], atol=1e-12)
