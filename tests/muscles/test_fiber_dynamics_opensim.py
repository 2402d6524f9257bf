"""Fibre-velocity rules against OpenSim 4.6's own state derivatives (needs ``opensim``).

A one-DoF slider model (ground origin, body insertion, so the MTU length is the
coordinate), one muscle, a PrescribedController with a Constant excitation. For
each (fibre length, tendon strain, activation) the fibre-length and activation
states and the slider speed (0.25 m/s) are set, the model is realised to Acceleration and OpenSim's
``fiber_length`` derivative and tendon force are compared with
:func:`carpus.muscles.fiber_dynamics.fiber_velocity`.

Curves on the carpus side are built from the OpenSim muscle's properties:
Thelen's from its five curve properties (all expressible in carpus), Millard's by
:func:`carpus.muscles.millard2012_curves` (OpenSim's defaults, adjusted as OpenSim
adjusts them for the damped and undamped models), Schutte's from the muscle's own
SimmSpline curves, injected as cubic pieces through OpenSim's values and slopes at
the knots (a SimmSpline is a cubic between knots, so these are the same curves;
carpus has no SimmSpline class, and its NaturalSplineCurve has other end
conditions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from carpus.errors import CarpusError, SpecError
from carpus.muscles import (
    CurveSet,
    InverseForceVelocity,
    Millard2012FiberVelocity,
    MillardForceVelocity,
    MuscleTendonParameters,
    RigidTendon,
    Schutte1993FiberVelocity,
    Thelen2003FiberVelocity,
    ThelenActiveForceLength,
    ThelenForceVelocity,
    ThelenPassiveForceLength,
    ThelenTendonForceStrain,
    fiber_length_derivative,
    millard2012_curves,
    rigid_tendon,
    thelen2003_curves,
)
from carpus.muscles import _kernels as K
from carpus.muscles import fiber_dynamics as FD
from carpus.muscles.curves import AbstractCurve

try:
    import opensim as osim
except ImportError:  # pragma: no cover - the test extra installs it
    osim = None
needs_opensim = pytest.mark.skipif(osim is None, reason="opensim is not installed")

F_MAX, L_OPT, L_TS, PHI0, V_MAX = 300.0, 0.06, 0.24, 0.15, 10.0
NORM_LENGTHS = np.array([0.3, 0.4441, 0.6, 0.75, 0.9, 1.0, 1.1, 1.25, 1.4, 1.5])
STRAINS = np.array([-0.005, 0.0, 0.004, 0.012, 0.025, 0.04])
ACTIVATIONS = np.array([0.02, 0.1, 0.4, 0.7, 1.0])
VMT = 0.25  # m/s, MTU lengthening speed: only Schutte's stiff-tendon branch reads it


def _slider(mus, u: float):
    model = osim.Model()
    model.setGravity(osim.Vec3(0))
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
    model.addBody(body)
    model.addJoint(osim.SliderJoint("s", model.getGround(), osim.Vec3(0), osim.Vec3(0),
                                    body, osim.Vec3(0), osim.Vec3(0)))
    mus.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    mus.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(mus)
    ctrl = osim.PrescribedController()
    ctrl.addActuator(mus)
    ctrl.prescribeControlForActuator(mus.getName(), osim.Constant(u))
    model.addController(ctrl)
    state = model.initSystem()
    return model, state, model.getCoordinateSet().get(0), model.getMuscles().get(0)


def _set_double(obj, name: str, value: float) -> None:
    osim.PropertyHelper.setValueDouble(float(value), obj.updPropertyByName(name))


def _mtu_lengths(lm: np.ndarray, strains: np.ndarray) -> np.ndarray:
    """(n_lm, n_strain) MTU lengths giving these tendon strains (constant-height pennation)."""
    h = L_OPT * math.sin(PHI0)
    along = np.sqrt(np.maximum(lm**2 - h**2, 0.0))
    return L_TS * (1.0 + strains[None, :]) + along[:, None]


def _opensim_states(mus, lm: np.ndarray, lmt: np.ndarray, act: np.ndarray, u: float,
                    vmt: float = VMT):
    """OpenSim's fibre-length derivative, tendon force and activation derivative.

    ``lm`` (n_lm,), ``lmt`` (n_lm, n_s), ``act`` (n_a,): returns three arrays
    (n_a, n_lm, n_s); NaN where OpenSim threw (a failed Newton iteration).
    """
    model, state, coord, m = _slider(mus, u)
    out = np.full((3, act.size, lm.size, lmt.shape[1]), np.nan)
    for k, a in enumerate(act):
        for i, x in enumerate(lm):
            for j in range(lmt.shape[1]):
                coord.setValue(state, float(lmt[i, j]), False)
                coord.setSpeedValue(state, vmt)
                m.setStateVariableValue(state, "activation", float(a))
                m.setStateVariableValue(state, "fiber_length", float(x))
                try:
                    model.realizeAcceleration(state)
                    out[0, k, i, j] = m.getStateVariableDerivativeValue(state, "fiber_length")
                    out[1, k, i, j] = m.getTendonForce(state)
                    out[2, k, i, j] = m.getStateVariableDerivativeValue(state, "activation")
                except RuntimeError:
                    pass
    return out


def _params(curves: CurveSet) -> MuscleTendonParameters:
    return MuscleTendonParameters(max_isometric_force=[F_MAX], optimal_fiber_length=[L_OPT],
                                  tendon_slack_length=[L_TS], pennation_angle=[PHI0],
                                  max_contraction_velocity=V_MAX, curves=(curves,))


def _carpus(rule, curves: CurveSet, lm, lmt, act, vmt: float = VMT):
    """carpus's (dl_m/dt, F_tendon, status) on the grid of :func:`_opensim_states`."""
    kinds, cp, mp = _params(curves)._packed
    code, fp = rule.kernel
    out = np.empty((3, act.size, lm.size, lmt.shape[1]))
    for k, a in enumerate(act):
        for i, x in enumerate(lm):
            for j in range(lmt.shape[1]):
                out[:, k, i, j] = FD.fiber_state(code, fp, kinds[0], cp[0], mp[0], float(x),
                                                 float(lmt[i, j]), vmt, float(a))
    return out


def _relative_error(ours: np.ndarray, ref: np.ndarray, scale: float) -> float:
    return float(np.max(np.abs(ours - ref) / (np.abs(ref) + scale)))


# ----------------------------------------------------------------------------------------
# Thelen 2003
# ----------------------------------------------------------------------------------------
THELEN = {"FmaxTendonStrain": 0.05, "FmaxMuscleStrain": 0.5, "KshapeActive": 0.5,
          "KshapePassive": 4.0, "Af": 0.3, "Flen": 1.6, "fv_linear_extrap_threshold": 0.9,
          "activation_time_constant": 0.02, "deactivation_time_constant": 0.06,
          "minimum_activation": 0.02}


@needs_opensim
def test_thelen2003_matches_opensim():
    mus = osim.Thelen2003Muscle("m", F_MAX, L_OPT, L_TS, PHI0)
    for name, value in THELEN.items():
        _set_double(mus, name, value)
    mus.setMinControl(THELEN["minimum_activation"])  # OpenSim requires >= minimum_activation
    mus.setMaxContractionVelocity(V_MAX)
    curves = CurveSet(active_force_length=ThelenActiveForceLength(shape=THELEN["KshapeActive"]),
                      passive_force_length=ThelenPassiveForceLength(
                          shape=THELEN["KshapePassive"],
                          strain_at_one=THELEN["FmaxMuscleStrain"]),
                      force_velocity=ThelenForceVelocity(af=THELEN["Af"], flen=THELEN["Flen"]),
                      tendon_force_strain=ThelenTendonForceStrain(
                          strain_at_one=THELEN["FmaxTendonStrain"]))
    rule = Thelen2003FiberVelocity(Af=THELEN["Af"], Flen=THELEN["Flen"],
                                   fv_linear_extrap_threshold=THELEN[
                                       "fv_linear_extrap_threshold"],
                                   minimum_activation=THELEN["minimum_activation"])
    lm = np.concatenate([[0.005], NORM_LENGTHS * L_OPT])  # 0.005 m is below h / sin(phi_max)
    lmt = _mtu_lengths(lm, STRAINS)
    ref = _opensim_states(mus, lm, lmt, ACTIVATIONS, 0.5)
    ours = _carpus(rule, curves, lm, lmt, ACTIVATIONS)
    assert np.all(np.isfinite(ref))
    # measured: 9e-15 (derivative, scale 1e-3 m/s), 6e-16 (force, scale 1e-6 F_max)
    assert _relative_error(ours[0], ref[0], 1e-3) < 1e-9
    assert _relative_error(ours[1], ref[1], 1e-6 * F_MAX) < 1e-9
    # the extrapolated branches (F < 0, F > threshold) and the clamp are on the grid
    assert np.any(ours[2] == FD.STATUS_CLAMPED) and np.all(ours[2] <= FD.STATUS_CLAMPED)
    assert np.any(ref[0] > 0) and np.any(ref[0] < 0)


# ----------------------------------------------------------------------------------------
# Millard 2012
# ----------------------------------------------------------------------------------------
@needs_opensim
@pytest.mark.parametrize("damping", [0.1, 0.0], ids=["damped", "undamped"])
def test_millard2012_matches_opensim(damping):
    mus = osim.Millard2012EquilibriumMuscle("m", F_MAX, L_OPT, L_TS, PHI0)
    mus.set_fiber_damping(damping)
    mus.setMaxContractionVelocity(V_MAX)
    curves = millard2012_curves("damped" if damping else "classic")
    rule = Millard2012FiberVelocity.from_force_velocity(MillardForceVelocity(),
                                                        fiber_damping=damping)
    lm = NORM_LENGTHS * L_OPT
    lmt = _mtu_lengths(lm, STRAINS)
    ref = _opensim_states(mus, lm, lmt, ACTIVATIONS, 0.5)
    ours = _carpus(rule, curves, lm, lmt, ACTIVATIONS)
    threw = ~np.isfinite(ref[0])
    # where OpenSim's Newton iteration fails (it throws), carpus reports it
    assert np.all((ours[2] == FD.STATUS_NOT_CONVERGED) == threw)
    ok = ~threw
    assert ok.sum() > 0.9 * ok.size
    # measured: damped 2.8e-12, undamped 5.3e-12 (derivative); forces 9e-13 (both
    # from the Bezier curves: carpus solves for the Bezier parameter by Newton to
    # machine precision, OpenSim seeds Newton from a spline fit)
    assert _relative_error(ours[0][ok], ref[0][ok], 1e-3) < 1e-9
    assert _relative_error(ours[1][ok], ref[1][ok], 1e-6 * F_MAX) < 1e-9
    assert np.any(ours[2] == FD.STATUS_CLAMPED)  # 0.3 l_opt is below 0.4441 l_opt


def test_millard2012_damped_newton_satisfies_its_force_balance():
    """The damped velocity zeroes ``(a f_A f_V(v) + f_P + beta v) cos(phi) - f_T`` (1e-10 F_max).

    The balance is evaluated independently of the Newton iteration, with the
    curves' public ``evaluate`` and the pennation angle from the constant-height
    rule; its slope in v is checked by a central difference against the
    analytic derivative the iteration uses.
    """
    curves = millard2012_curves("damped")
    rule = Millard2012FiberVelocity()
    params = _params(curves)
    lm = NORM_LENGTHS[2:] * L_OPT
    lmt = _mtu_lengths(lm, STRAINS[1:])
    lm_b = np.broadcast_to(lm[:, None], lmt.shape)
    for a in ACTIVATIONS:
        dlm, ft = FD.fiber_velocity(rule, params, lm_b[..., None], lmt[..., None], a)
        v = dlm[..., 0] / (V_MAX * L_OPT)
        h = L_OPT * math.sin(PHI0)
        cphi = np.sqrt(lm_b**2 - h**2) / lm_b
        fse = curves.tendon_force_strain.value((lmt - lm_b * cphi) / L_TS - 1.0)
        fal = curves.active_force_length.value(lm_b / L_OPT)
        fpe = curves.passive_force_length.value(lm_b / L_OPT)

        def balance(vel, fal=fal, fpe=fpe, cphi=cphi, fse=fse, a=a):
            fv = curves.force_velocity.value(vel)
            return F_MAX * ((a * fal * fv + fpe + 0.1 * vel) * cphi - fse)

        # measured: 2.4e-8 N at most: the iteration stops once |err| <= 1e-10 F_max = 3e-8 N
        assert np.max(np.abs(balance(v))) < 1e-10 * F_MAX
        # measured: 9e-14 relative (cos phi from asin here, from the square root there)
        np.testing.assert_allclose(ft[..., 0], F_MAX * fse, rtol=1e-12, atol=1e-12 * F_MAX)
        step = 1e-6
        slope_fd = (balance(v + step) - balance(v - step)) / (2 * step)
        slope = F_MAX * (a * fal * curves.force_velocity.derivative(v) + 0.1) * cphi
        # measured: 9e-10 relative (central difference, step 1e-6)
        np.testing.assert_allclose(slope_fd, slope, rtol=1e-8)
        assert np.all(slope > 0)


# ----------------------------------------------------------------------------------------
# Schutte 1993 (deprecated)
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class _InjectedCurve(AbstractCurve):
    """A packed curve given by its kernel (test-local)."""

    kind: int
    params: tuple[float, ...]
    _p: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_p", np.asarray(self.params, dtype=np.float64))

    @property
    def kernel(self):
        return self.kind, self._p


def _simm_spline_curve(fn, zero_below: float = -np.inf) -> _InjectedCurve:
    """The cubic pieces of an OpenSim SimmSpline, through its values and slopes at the knots."""
    spline = osim.SimmSpline.safeDownCast(fn)
    n = spline.getSize()
    x = np.array([spline.getX(i) for i in range(n)])
    y = np.array([spline.calcValue(osim.Vector(1, float(xi))) for xi in x])
    d = [0]  # a plain list: after ezc3d (SWIG too) has run, SWIG refuses opensim's StdVectorInt
    s = np.array([spline.calcDerivative(d, osim.Vector(1, float(xi))) for xi in x])
    hh = np.diff(x)
    dy = np.diff(y) / hh
    c3 = (s[:-1] + s[1:] - 2.0 * dy) / hh**2
    c2 = (3.0 * dy - 2.0 * s[:-1] - s[1:]) / hh
    coef = np.stack([c3, c2, s[:-1], y[:-1]], axis=1).reshape(-1)
    return _InjectedCurve(kind=K.SPLINE, params=tuple(np.concatenate([[n, zero_below], x, coef])))


def _schutte_muscle():
    mus = osim.Muscle.safeDownCast(
        osim.OpenSimObject.newInstanceOfType("Schutte1993Muscle_Deprecated"))
    mus.setName("m")
    mus.setMaxIsometricForce(F_MAX)
    mus.setOptimalFiberLength(L_OPT)
    mus.setTendonSlackLength(L_TS)
    mus.setPennationAngleAtOptimalFiberLength(PHI0)
    return mus


def _schutte_curves(mus) -> CurveSet:
    get = mus.getPropertyByName
    return CurveSet(
        active_force_length=_simm_spline_curve(get("active_force_length_curve").getValueAsObject()),
        # OpenSim ignores the default passive spline: exp(8 (l~ - 1)) / exp(4)
        passive_force_length=_InjectedCurve(kind=K.EXP_PASSIVE, params=(4.0, 0.5, 0.0, -np.inf)),
        force_velocity=ThelenForceVelocity(),  # not used by the Schutte rule
        tendon_force_strain=_simm_spline_curve(
            get("tendon_force_length_curve").getValueAsObject(), zero_below=0.0))


@pytest.mark.parametrize("custom", [False, True], ids=["defaults", "damping-time-scale"])
@needs_opensim
def test_schutte1993_matches_opensim(custom):
    mus = _schutte_muscle()
    rule = Schutte1993FiberVelocity()
    if custom:
        _set_double(mus, "damping", 0.05)
        _set_double(mus, "time_scale", 0.2)
        rule = Schutte1993FiberVelocity(damping=0.05, time_scale=0.2)
    curves = _schutte_curves(mus)
    lm = np.concatenate([NORM_LENGTHS * L_OPT, [L_OPT * math.sin(PHI0)]])  # last: phi = 90 deg
    lmt = _mtu_lengths(lm, STRAINS)
    ref = _opensim_states(mus, lm, lmt, ACTIVATIONS, 0.5)
    ours = _carpus(rule, curves, lm, lmt, ACTIVATIONS)
    assert np.all(np.isfinite(ref)) and np.all(ours[2] == FD.STATUS_OK)
    # measured: 5e-15 (derivative), 1.1e-13 (force)
    assert _relative_error(ours[0], ref[0], 1e-3) < 1e-9
    assert _relative_error(ours[1], ref[1], 1e-6 * F_MAX) < 1e-9


# ----------------------------------------------------------------------------------------
# Without OpenSim: the generic and rigid rules, broadcasting, errors
# ----------------------------------------------------------------------------------------
def _two_muscles(damping: float = 0.0) -> MuscleTendonParameters:
    return MuscleTendonParameters(
        max_isometric_force=[F_MAX, 500.0], optimal_fiber_length=[L_OPT, 0.08],
        tendon_slack_length=[L_TS, 0.2], pennation_angle=[PHI0, 0.0],
        curves=(thelen2003_curves(), millard2012_curves("damped")), damping=damping,
        names=("m0", "m1"))


def test_inverse_rule_is_fiber_length_derivative():
    params = _two_muscles(damping=0.05)
    rng = np.random.default_rng(3)
    lm = params.optimal_fiber_length * rng.uniform(0.6, 1.4, (7, 2))
    lmt = params.tendon_slack_length * 1.01 + lm * 0.98
    a = rng.uniform(0.0, 1.0, (7, 2))
    dlm, ft = FD.fiber_velocity(InverseForceVelocity(damping=0.05), params, lm, lmt, a)
    np.testing.assert_array_equal(dlm, fiber_length_derivative(params, lm, lmt, a))
    assert np.all(ft >= 0)


def test_rigid_rule_gives_the_rigid_tendon_force():
    params = _two_muscles()
    lmt = params.tendon_slack_length + params.optimal_fiber_length * np.array([[0.8], [1.1]])
    vmt = np.array([[-0.1], [0.2]])
    dlm, ft = FD.fiber_velocity(RigidTendon(), params, 0.0, lmt, 0.5, vmt=vmt)
    np.testing.assert_array_equal(dlm, 0.0)
    np.testing.assert_array_equal(ft, rigid_tendon(params, lmt, vmt, 0.5).tendon_force)
    assert not RigidTendon().has_fiber_state and InverseForceVelocity().has_fiber_state


def test_fiber_velocity_broadcasts_mixes_rules_and_equals_the_kernel():
    params = _two_muscles(damping=0.1)
    rules = (Thelen2003FiberVelocity(), Millard2012FiberVelocity())
    lm = params.optimal_fiber_length * np.linspace(0.7, 1.3, 4)[:, None, None]
    lmt = (params.tendon_slack_length * np.array([1.0, 1.02, 1.04])[None, :, None]
           + params.optimal_fiber_length)
    a = 0.3
    dlm, ft = FD.fiber_velocity(rules, params, lm, lmt, a)
    assert dlm.shape == ft.shape == (4, 3, 2)
    kinds, cp, mp = params._packed
    for i, j, m in np.ndindex(dlm.shape):
        code, fp = rules[m].kernel
        ref = FD.fiber_state(code, fp, kinds[m], cp[m], mp[m], lm[i, 0, m], lmt[0, j, m], 0.0, a)
        assert (dlm[i, j, m], ft[i, j, m]) == ref[:2]


def test_invalid_states_raise_named_errors():
    params = _two_muscles()
    h = params.fiber_height
    with pytest.raises(CarpusError, match="'m0'.*invalid state"):
        FD.fiber_velocity(InverseForceVelocity(), params, [h[0], 0.08], [0.3, 0.3], 0.5)
    with pytest.raises(CarpusError, match="activation"):
        FD.fiber_velocity(InverseForceVelocity(), params, 0.06, 0.3, 1.5)
    with pytest.raises(CarpusError, match="broadcast"):
        FD.fiber_velocity(InverseForceVelocity(), params, np.ones(3), 0.3, 0.5)
    with pytest.raises(CarpusError, match="2 of them"):
        FD.fiber_velocity((RigidTendon(),), params, 0.06, 0.3, 0.5)
    code, fp = InverseForceVelocity().kernel
    kinds, cp, mp = params._packed
    assert FD.fiber_state(code, fp, kinds[0], cp[0], mp[0], math.nan, 0.3, 0.0, 0.5)[2] == (
        FD.STATUS_INVALID)
    assert FD.fiber_state(99, fp, kinds[0], cp[0], mp[0], 0.06, 0.3, 0.0, 0.5)[2] == (
        FD.STATUS_UNKNOWN_RULE)


def test_rule_classes_check_their_fields():
    with pytest.raises(SpecError, match="Flen"):
        Thelen2003FiberVelocity(Flen=1.0)
    with pytest.raises(SpecError, match="minimum_activation"):
        Millard2012FiberVelocity(fiber_damping=0.0, minimum_activation=0.0)
    with pytest.raises(SpecError, match="time_scale"):
        Schutte1993FiberVelocity(time_scale=0.0)
    with pytest.raises(SpecError, match="damping"):
        InverseForceVelocity(damping=-1.0)
    rule = Millard2012FiberVelocity()
    assert rule == Millard2012FiberVelocity.from_force_velocity(MillardForceVelocity())
    assert rule.damped and not Millard2012FiberVelocity(fiber_damping=0.0005).damped
