"""Activation laws against OpenSim 4.6's activation derivatives (needs ``opensim``).

One muscle on a one-DoF slider (MTU length = coordinate), a PrescribedController
with a Constant excitation ``u``; the activation state is set (also below the
minimum activation, where OpenSim clamps), the model is realised to Acceleration
and OpenSim's ``activation`` derivative is compared with the carpus law's
``derivative`` and with the compiled :func:`carpus.activation.activation_derivative`.

DeGrooteFregly2016Muscle keeps its time constants and smoothing in function-level
``static const`` variables (OpenSim 4.6, ``DeGrooteFregly2016Muscle.cpp``), so the
first muscle evaluated in a process fixes them for all: each De Groote case runs
in its own Python process.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from carpus.activation import (
    DeGrooteActivation,
    OpenSimFirstOrderActivation,
    Schutte1993Activation,
    activation_derivative,
    integrate_activation,
)

osim = pytest.importorskip("opensim", reason="opensim is not installed")

F_MAX, L_OPT, L_TS, PHI0 = 300.0, 0.06, 0.24, 0.15
ACTIVATIONS = np.array([0.0, 0.005, 0.02, 0.1, 0.4, 0.7, 1.0])
EXCITATIONS = np.array([0.0, 0.05, 0.3, 0.6, 1.0])

_SLIDER = '''
import math
import opensim as osim

def slider(mus, u):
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

def activation_derivatives(make, activations, excitations, l_opt, l_ts, phi0):
    """OpenSim's da/dt on the (u, a) grid; the fibre at l_opt, the tendon at slack."""
    out = []
    for u in excitations:
        model, state, coord, m = slider(make(), float(u))
        row = []
        for a in activations:
            coord.setValue(state, l_ts + l_opt * math.cos(phi0), False)
            coord.setSpeedValue(state, 0.0)
            m.setStateVariableValue(state, "activation", float(a))
            names = m.getStateVariableNames()
            if any(names.get(i).endswith("fiber_length") for i in range(names.getSize())):
                m.setStateVariableValue(state, "fiber_length", l_opt)
            model.realizeAcceleration(state)
            row.append(m.getStateVariableDerivativeValue(state, "activation"))
        out.append(row)
    return out
'''
_ns: dict = {}
exec(_SLIDER, _ns)  # noqa: S102 - the harness, shared with the De Groote subprocess
_activation_derivatives = _ns["activation_derivatives"]


def _set_double(obj, name: str, value: float) -> None:
    osim.PropertyHelper.setValueDouble(float(value), obj.updPropertyByName(name))


def _opensim(make) -> np.ndarray:
    """(n_u, n_a) OpenSim activation derivatives (1/s)."""
    return np.array(_activation_derivatives(make, ACTIVATIONS, EXCITATIONS, L_OPT, L_TS, PHI0))


def _check(law, ref: np.ndarray) -> float:
    u = EXCITATIONS[:, None]
    a = ACTIVATIONS[None, :]
    ours = law.derivative(a, u)
    kind, p = law.kernel
    compiled = np.array([[activation_derivative(kind, p, float(ai), float(ui))
                          for ai in ACTIVATIONS] for ui in EXCITATIONS])
    err = float(np.max(np.abs(ours - ref) / np.maximum(np.abs(ref), 1.0)))
    err_c = float(np.max(np.abs(compiled - ref) / np.maximum(np.abs(ref), 1.0)))
    assert err < 1e-12 and err_c < 1e-12, (err, err_c)
    assert np.any(ref > 0) and np.any(ref < 0)
    return max(err, err_c)


def test_thelen2003_activation_matches_opensim():
    def make():
        mus = osim.Thelen2003Muscle("m", F_MAX, L_OPT, L_TS, PHI0)
        mus.set_activation_time_constant(0.02)
        mus.set_deactivation_time_constant(0.07)
        mus.set_minimum_activation(0.03)
        mus.setMinControl(0.03)
        return mus

    # measured: 2e-16 relative over the grid (a below and above a_min, u below and above a);
    # Millard 2e-16, Schutte 2e-16, De Groote 2e-16
    _check(OpenSimFirstOrderActivation(tau_act=0.02, tau_deact=0.07, min_activation=0.03),
           _opensim(make))


def test_thelen2003_defaults():
    mus = osim.Thelen2003Muscle()
    law = OpenSimFirstOrderActivation.thelen2003()
    assert (law.tau_act, law.tau_deact, law.min_activation) == (
        mus.get_activation_time_constant(), mus.get_deactivation_time_constant(),
        mus.get_minimum_activation())


@pytest.mark.parametrize("custom", [False, True], ids=["defaults", "custom"])
def test_millard2012_activation_matches_opensim(custom):
    law = OpenSimFirstOrderActivation.millard2012()
    if custom:
        law = OpenSimFirstOrderActivation(tau_act=0.025, tau_deact=0.05, min_activation=0.04)

    def make():
        mus = osim.Millard2012EquilibriumMuscle("m", F_MAX, L_OPT, L_TS, PHI0)
        if custom:
            mus.set_activation_time_constant(law.tau_act)
            mus.set_deactivation_time_constant(law.tau_deact)
            mus.set_minimum_activation(law.min_activation)
            mus.setMinControl(law.min_activation)
        else:
            assert (mus.get_activation_time_constant(), mus.get_deactivation_time_constant(),
                    mus.get_minimum_activation()) == (law.tau_act, law.tau_deact,
                                                      law.min_activation)
        return mus

    _check(law, _opensim(make))


def _schutte(**props):
    def make():
        mus = osim.Muscle.safeDownCast(
            osim.OpenSimObject.newInstanceOfType("Schutte1993Muscle_Deprecated"))
        mus.setName("m")
        mus.setMaxIsometricForce(F_MAX)
        mus.setOptimalFiberLength(L_OPT)
        mus.setTendonSlackLength(L_TS)
        mus.setPennationAngleAtOptimalFiberLength(PHI0)
        for name, value in props.items():
            _set_double(mus, name, value)
        return mus
    return make


def test_schutte1993_activation_matches_opensim():
    make = _schutte()
    mus = make()
    law = Schutte1993Activation()
    # OpenSim 4.6's defaults, as carpus's
    for name in ("activation1", "activation2", "time_scale"):
        assert osim.PropertyHelper.getValueDouble(mus.getPropertyByName(name)) == getattr(
            law, name)
    _check(law, _opensim(make))
    custom = {"activation1": 5.0, "activation2": 2.5, "time_scale": 0.2}
    _check(Schutte1993Activation(**custom), _opensim(_schutte(**custom)))


_DEGROOTE = _SLIDER + textwrap.dedent('''
    import json, sys
    tau_act, tau_deact, b = (float(x) for x in sys.argv[1:4])
    acts = json.loads(sys.argv[4])
    exc = json.loads(sys.argv[5])

    def make():
        mus = osim.DeGrooteFregly2016Muscle()
        mus.setName("m")
        mus.set_max_isometric_force(300.0)
        mus.set_optimal_fiber_length(0.06)
        mus.set_tendon_slack_length(0.24)
        mus.set_pennation_angle_at_optimal(0.15)
        mus.set_activation_time_constant(tau_act)
        mus.set_deactivation_time_constant(tau_deact)
        mus.set_activation_dynamics_smoothing(b)
        return mus

    print(json.dumps(activation_derivatives(make, acts, exc, 0.06, 0.24, 0.15)))
''')


@pytest.mark.parametrize("law", [DeGrooteActivation(tau_act=0.02, tau_deact=0.07, b=10.0),
                                 DeGrooteActivation()], ids=["b10", "defaults"])
def test_degroote2016_activation_matches_opensim(law):
    """``DeGrooteActivation(b=...)`` is OpenSim's law with ``activation_dynamics_smoothing = b``.

    OpenSim 4.6's default smoothing is the paper's 0.1 (10 is recommended there).
    """
    assert osim.DeGrooteFregly2016Muscle().get_activation_dynamics_smoothing() == 0.1
    run = subprocess.run(
        [sys.executable, "-c", _DEGROOTE, str(law.tau_act), str(law.tau_deact), str(law.b),
         json.dumps(ACTIVATIONS.tolist()), json.dumps(EXCITATIONS.tolist())],
        capture_output=True, text=True, check=True, timeout=120)
    ref = np.array(json.loads(run.stdout.strip().splitlines()[-1]))
    # measured: 2e-16 relative (tanh rounding)
    _check(law, ref)


def test_integrator_accepts_the_opensim_laws():
    """The compiled exponential integrator follows scipy's RK45 on the OpenSim laws."""
    from scipy.integrate import solve_ivp

    t = np.linspace(0.0, 0.3, 3001)
    u = np.where(t < 0.15, 0.8, 0.1)
    for law in (OpenSimFirstOrderActivation.thelen2003(), Schutte1993Activation()):
        a = integrate_activation(law, u[:, None], t, a0=0.05).activation[:, 0]
        ref = np.empty_like(t)
        a0 = 0.05
        for lo, hi, uu in ((0.0, 0.15, 0.8), (0.15, 0.3, 0.1)):
            sel = (t >= lo) & (t <= hi)
            sol = solve_ivp(lambda tt, y, law=law, uu=uu: law.derivative(y, uu), (lo, hi), [a0],
                            rtol=1e-11, atol=1e-13, t_eval=t[sel])
            ref[sel] = sol.y[0]
            a0 = float(sol.y[0, -1])
        # before the excitation step (held u): measured 7e-6 (Thelen), 2e-12 (Schutte,
        # exact for a rate that does not depend on a); over the whole run 1.2e-3, from
        # the step interval, which holds the mean of its end samples
        before = t < 0.1495
        assert np.max(np.abs(a - ref)[before]) < 5e-5
        assert np.max(np.abs(a - ref)) < 1e-2
