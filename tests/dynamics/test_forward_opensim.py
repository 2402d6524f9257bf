"""Forward dynamics against OpenSim 4.6's Manager on wrist_hand_wrist6.osim (needs opensim)."""

from __future__ import annotations

import numpy as np
import pytest

import carpus
from carpus.dynamics import integrators as I
from carpus.dynamics.controls import ConstantControls, TableControls
from carpus.dynamics.forward import simulate

TIGHT = I.ExplicitSettings(rtol=1e-10, atol=1e-12)
TIGHT_IMPLICIT = I.ImplicitSettings(rtol=1e-10, atol=1e-12)
JOB = {"ECRB": 0.2, "FCU": 0.2}  # the issue's reference job; 0.01 on the other muscles

osim = pytest.importorskip("opensim", reason="opensim is not installed")


@pytest.fixture(scope="module")
def wrist6(opensim_dir):
    return opensim_dir / "wrist_hand_wrist6.osim"


def _flexion_deviation(model, run, ref_names):
    return np.rad2deg(run.q[0][:, [model.coordinate(n) for n in ref_names]])


def test_skeleton_matches_opensim_manager(wrist6):
    from dynamics.opensim_forward import opensim_forward
    ref = opensim_forward(wrist6, excitations={}, remove_muscles=True,
                          q0_deg={"flexion": 30, "deviation": 10}, accuracy=1e-10)
    spec = carpus.read_osim(wrist6)
    spec.muscles = []
    model = carpus.compile(spec)
    q0 = np.array(model.coordinate_default)
    q0[model.coordinate("flexion")] = np.deg2rad(30)
    q0[model.coordinate("deviation")] = np.deg2rad(10)
    r = simulate(model, None, (0.0, 1.0), carpus.State(q=q0, qdot=np.zeros(model.n_dof)),
                 settings=TIGHT)
    err = np.abs(_flexion_deviation(model, r, ref.coordinate_names) - ref.q).max()
    assert np.ptp(ref.q[:, 1]) > 40  # a real swing
    assert err < 4e-5  # measured 4.1e-6 deg (the carpal couplers' SimmSplines, linear to 1e-7)


@pytest.mark.parametrize("muscle_class", ["Thelen2003Muscle", "Millard2012EquilibriumMuscle"])
def test_muscle_driven_wrist_matches_opensim_manager(wrist6, muscle_class, tmp_path):
    """The issue's job: 0.2 on ECRB and FCU, 0.01 elsewhere, 1 s from rest, equilibrated."""
    from dynamics.opensim_forward import opensim_forward
    ref = opensim_forward(wrist6, excitations=JOB, accuracy=1e-8, muscle_class=muscle_class,
                          workdir=tmp_path)
    model = carpus.load_model(str(ref.model_file))
    ctl = ConstantControls(values=JOB, default=0.01)
    runs = [simulate(model, ctl, (0.0, 1.0), settings=s) for s in (TIGHT, TIGHT_IMPLICIT)]
    for r in runs:
        assert r.ok, r.message
        err = np.abs(_flexion_deviation(model, r, ref.coordinate_names) - ref.q).max()
        # measured 5.2e-6 (Thelen) and 1.5e-6 deg (Millard) against OpenSim at accuracy 1e-8
        # (its own error there: 5e-6 and 2e-7); the issue asks for 0.05 deg
        assert err < (5e-5 if muscle_class == "Thelen2003Muscle" else 1.5e-5), \
            f"{muscle_class} {r.method}: {err:.2e} deg"
    np.testing.assert_allclose(runs[0].q, runs[1].q, rtol=0, atol=1e-6)  # integrators agree




def test_degroote_wrist_matches_opensim_manager_to_the_issue_bound(wrist6, tmp_path):
    """DeGrooteFregly2016Muscle (OpenSim's explicit tendon-compliance mode) on the same job.

    The issue's bound, 0.05 deg, holds; the agreement is much looser than Thelen's and
    Millard's (measured 1.3e-2 deg, peak near t = 0.1 s, tendon forces within 2.2e-4 of
    OpenSim's): OpenSim integrates the normalised tendon force, carpus the fibre length,
    and the source of the difference is not yet found (the static equilibrium agrees to
    1.7e-7 of the force, tests/io/test_osim_muscles.py)."""
    from dynamics.opensim_forward import opensim_forward
    ref = opensim_forward(wrist6, excitations=JOB, accuracy=1e-8,
                          muscle_class="DeGrooteFregly2016Muscle", workdir=tmp_path)
    model = carpus.load_model(str(ref.model_file))
    r = simulate(model, ConstantControls(values=JOB, default=0.01), (0.0, 1.0), settings=TIGHT)
    assert r.ok, r.message
    err = np.abs(_flexion_deviation(model, r, ref.coordinate_names) - ref.q).max()
    assert np.ptp(ref.q, axis=0).min() > 10  # the wrist really moves
    assert err < 0.05, f"{err:.2e} deg"


def test_schutte_wrist_matches_opensim_manager(wrist6):
    """The file's own Schutte1993 muscles (dynamic curves unclipped, as computeActuation).

    OpenSim's equilibrateMuscles stops at a 0.01 N force error, so its initial fibres
    differ from carpus's exact equilibrium by up to 9e-6 m: that alone sets the
    measured 1.0e-3 deg (with OpenSim's own initial fibres: 5.7e-6 deg).
    """
    from dynamics.opensim_forward import opensim_forward
    ref = opensim_forward(wrist6, excitations=JOB, accuracy=1e-8)
    model = carpus.load_model(str(wrist6))
    ctl = ConstantControls(values=JOB, default=0.01)
    r = simulate(model, ctl, (0.0, 1.0), settings=TIGHT)
    assert r.ok, r.message
    assert np.abs(_flexion_deviation(model, r, ref.coordinate_names) - ref.q).max() < 0.01
    x0 = carpus.State(q=np.array(model.coordinate_default), qdot=np.zeros(model.n_dof),
                      activation=ref.activation[0], fiber_length=ref.fiber_length[0])
    r = simulate(model, ctl, (0.0, 1.0), x0, settings=TIGHT)
    # measured 1.2e-5 deg (OpenSim's own error at accuracy 1e-8 is 1.3e-5 deg)
    assert np.abs(_flexion_deviation(model, r, ref.coordinate_names) - ref.q).max() < 1.2e-4
    # DOP853 at rtol 1e-8: measured 1.7e-5 deg from OpenSim, 6.2e-6 deg from DP5 at 1e-10
    r8 = simulate(model, ctl, (0.0, 1.0), x0, settings=I.ExplicitSettings(rtol=1e-8, atol=1e-8, order=8))
    assert r8.ok and r8.method == "dop853"
    assert np.abs(_flexion_deviation(model, r8, ref.coordinate_names) - ref.q).max() < 1.2e-4
    assert np.abs(np.rad2deg(r8.q - r.q)).max() < 5e-5


@pytest.mark.parametrize("muscle_class", ["Thelen2003Muscle", "Millard2012EquilibriumMuscle"])
def test_activation_dynamics_over_an_excitation_ramp(wrist6, muscle_class, tmp_path):
    """ECRB's excitation ramps 0.01 -> 0.6 over 0.10-0.12 s (a PiecewiseLinearFunction in
    OpenSim, a linear TableControls in carpus): activations and angles against OpenSim's
    Manager at accuracy 1e-10, sampled every 50 ms by continuing the integration."""
    from dynamics.opensim_forward import write_muscle_variant
    path = write_muscle_variant(wrist6, muscle_class, tmp_path / "variant.osim")
    knots_t = [0.0, 0.10, 0.12, 0.4]
    knots_u = [0.01, 0.01, 0.6, 0.6]
    om = osim.Model(str(path))
    ctrl = osim.PrescribedController()
    muscles = [om.getMuscles().get(i) for i in range(om.getMuscles().getSize())]
    for mus in muscles:
        ctrl.addActuator(mus)
        if mus.getName() == "ECRB":
            f = osim.PiecewiseLinearFunction()
            for t, u in zip(knots_t, knots_u, strict=True):
                f.addPoint(t, u)
            ctrl.prescribeControlForActuator("ECRB", f)
        else:
            ctrl.prescribeControlForActuator(mus.getName(), osim.Constant(0.01))
    om.addController(ctrl)
    state = om.initSystem()
    for mus in muscles:
        mus.setActivation(state, 0.01)
    om.equilibrateMuscles(state)
    manager = osim.Manager(om)
    manager.setIntegratorAccuracy(1e-10)
    manager.initialize(state)
    times = np.arange(1, 9) * 0.05
    ref_act, ref_q = [], []
    flex = om.getCoordinateSet().get("flexion")
    for t in times:
        state = manager.integrate(float(t))
        om.realizeVelocity(state)
        ref_act.append([m.getActivation(state) for m in muscles])
        ref_q.append(np.rad2deg(flex.getValue(state)))
    model = carpus.load_model(str(path))
    table = TableControls(time=knots_t, values=np.array(knots_u)[:, None], names=("ECRB",),
                          default=0.01)
    r = simulate(model, table, (0.0, 0.4), settings=TIGHT, t_out=np.concatenate([[0], times]))
    assert r.ok, r.message
    act = r.activation[0, 1:]
    assert np.ptp(act[:, model.muscle("ECRB")]) > 0.5  # the ramp is followed
    # measured 8.6e-11 / 9.0e-11 (activations) and 5.3e-7 / 7.8e-7 deg (flexion), Thelen /
    # Millard (OpenSim restarts its integrator at each 50 ms sample)
    np.testing.assert_allclose(act, np.array(ref_act), rtol=0, atol=9e-10)
    np.testing.assert_allclose(np.rad2deg(r.q[0, 1:, model.coordinate("flexion")]), ref_q,
                               rtol=0, atol=7e-6)


def test_arm26_with_opensim_wrap_cylinders_matches_opensim_manager(opensim_dir):
    """arm26.osim: five of its six Thelen2003 muscles wrap over OpenSim wrap cylinders
    (computed by carpus's OpenSim wrap kernels inside the right-hand side). BIClong 0.3,
    TRIlong 0.1, 0.02 elsewhere, 0.5 s from rest: the shoulder and elbow move 6 deg and
    32 deg. Measured 1.1e-6 deg from carpus's own initial equilibrium, 5.3e-8 deg from
    OpenSim's initial fibres."""
    from dynamics.opensim_forward import opensim_forward
    path = opensim_dir / "arm26.osim"
    job = {"BIClong": 0.3, "TRIlong": 0.1}
    ref = opensim_forward(path, excitations=job, default_excitation=0.02, duration=0.5,
                          accuracy=1e-8)
    model = carpus.load_model(str(path))
    ctl = ConstantControls(values=job, default=0.02)
    r = simulate(model, ctl, (0.0, 0.5), settings=TIGHT_IMPLICIT)
    assert r.ok, r.message
    q = _flexion_deviation(model, r, ref.coordinate_names)
    assert np.ptp(ref.q, axis=0).min() > 5
    assert np.abs(q - ref.q).max() < 1e-5
    x0 = carpus.State(q=np.array(model.coordinate_default), qdot=np.zeros(model.n_dof),
                      activation=ref.activation[0], fiber_length=ref.fiber_length[0])
    r = simulate(model, ctl, (0.0, 0.5), x0, settings=TIGHT_IMPLICIT)
    assert np.abs(_flexion_deviation(model, r, ref.coordinate_names) - ref.q).max() < 5e-7


def test_arm26_explicit_run_through_failing_trial_states(opensim_dir):
    """Trial states of a tight explicit run where a muscle cannot be evaluated (a division
    by zero in a fibre's balance) reject the step instead of raising (they raised
    ZeroDivisionError before); measured: DP5 and DOP853 at rtol 1e-10 reach 1 s (108 deg
    of elbow flexion) and agree to 5.4e-7 deg (Radau at rtol 1e-10: 6.0e-7 deg)."""
    model = carpus.load_model(str(opensim_dir / "arm26.osim"))
    ctl = ConstantControls(values={"BIClong": 0.3, "TRIlong": 0.1}, default=0.02)
    runs = [simulate(model, ctl, (0.0, 1.0), settings=s, report_interval=0.01)
            for s in (TIGHT, I.ExplicitSettings(rtol=1e-10, atol=1e-12, order=8))]
    assert all(r.ok for r in runs), [r.message for r in runs]
    np.testing.assert_allclose(np.rad2deg(runs[0].q[0]), np.rad2deg(runs[1].q[0]), atol=5e-6)
