"""The forward-dynamics core against closed forms, energy, OpenSim 4.6 and itself (batches)."""

from __future__ import annotations

import numpy as np
import pytest

import carpus
from carpus.dynamics import integrators as I
from carpus.dynamics.controls import CallbackControls, TableControls
from carpus.dynamics.forward import ControlClampWarning, simulate
from carpus.dynamics.gravity import gravity_potential
from carpus.dynamics.multibody import mass_matrix
from carpus.errors import CarpusError, SpecError

TIGHT = I.ExplicitSettings(rtol=1e-10, atol=1e-12)
TIGHT_IMPLICIT = I.ImplicitSettings(rtol=1e-10, atol=1e-12)
TIGHT_8 = I.ExplicitSettings(rtol=1e-10, atol=1e-12, order=8)


@pytest.fixture(scope="module")
def skeleton_only():
    spec = carpus.model_spec("monsabert2018")
    spec.muscles = []
    spec.passive_moments = []
    return carpus.compile(spec)


def _energy(model, q, qd):
    ke = 0.5 * np.einsum("...i,...ij,...j->...", qd, mass_matrix(model, q), qd)
    return ke + gravity_potential(model, q)


@pytest.mark.parametrize("settings", [TIGHT, TIGHT_8, TIGHT_IMPLICIT],
                         ids=["dopri5", "dop853", "radau5"])
def test_energy_is_conserved_without_muscles(skeleton_only, settings):
    x0 = carpus.State(q=np.deg2rad([40.0, 10.0]), qdot=np.array([1.0, -2.0]))
    r = simulate(skeleton_only, None, (0.0, 2.0), x0, settings=settings)
    assert r.ok, r.message
    e = _energy(skeleton_only, r.q[0], r.qdot[0])
    assert np.ptp(r.q[0, :, 0]) > 1.0  # it swings
    # measured drift 9e-11 J (dopri5), 6e-12 J (dop853) and 8e-12 J (radau5) on ~0.6 J
    assert np.abs(e - e[0]).max() < 9e-10
    assert r.method == settings.method


def test_batch_equals_single_runs(skeleton_only):
    x0s = [carpus.State(q=np.deg2rad([a, 0.0]), qdot=np.zeros(2)) for a in (10.0, 30.0, -20.0)]
    batch = simulate(skeleton_only, None, (0.0, 0.5), x0s, settings=TIGHT, threads=2)
    for i, x0 in enumerate(x0s):
        one = simulate(skeleton_only, None, (0.0, 0.5), x0, settings=TIGHT)
        np.testing.assert_array_equal(batch.q[i], one.q[0])
        assert batch.n_steps[i] == one.n_steps[0]


def test_gravity_pendulum_period_small_angle():
    """A compound pendulum's small-angle period 2 pi sqrt(I_o / (m g l))."""
    from carpus.spec import CoordinateSpec, HingeSpec, ModelSpec, SegmentSpec
    m, l, i_c = 1.5, 0.2, 0.004
    spec = ModelSpec(name="pendulum", coordinates=[CoordinateSpec(name="theta")],
                     segments=[SegmentSpec(name="bob", hinges=[HingeSpec("theta", (0, 0, 1))],
                                           mass=m, com=(0.0, -l, 0.0),
                                           inertia=((i_c, 0, 0), (0, i_c, 0), (0, 0, i_c)))],
                     gravity=(0.0, -9.81, 0.0))
    model = carpus.compile(spec)
    period = 2 * np.pi * np.sqrt((i_c + m * l * l) / (m * 9.81 * l))
    x0 = carpus.State(q=np.array([1e-4]), qdot=np.zeros(1))
    r = simulate(model, None, (0.0, period), x0, settings=TIGHT, t_out=np.linspace(0, period, 5))
    # after one period the angle is back (to the small-angle error, ~1e-12 of amplitude here)
    assert r.q[0, -1, 0] == pytest.approx(1e-4, rel=1e-6)
    assert r.q[0, 2, 0] == pytest.approx(-1e-4, rel=1e-6)


# ----------------------------------------------------------------------------- errors
def test_massless_chain_is_named(opensim_dir):
    model = carpus.load_model(str(opensim_dir / "wrist.osim"))
    with pytest.raises(SpecError, match="massless"):
        simulate(model, None, (0.0, 0.1))


def test_unknown_muscle_and_uncovered_table(monsabert):
    with pytest.raises(CarpusError, match="unknown muscle 'XYZ'"):
        simulate(monsabert, {"XYZ": 0.3}, (0.0, 0.1), curves="thelen2003")
    table = TableControls(time=[0.0, 0.05], values=[[0.1], [0.2]], names=("ECRB",),
                          source="u.sto")
    with pytest.raises(CarpusError, match="u.sto: the table covers t = 0..0.05 s"):
        simulate(monsabert, table, (0.0, 0.1), curves="thelen2003")


def test_controls_outside_limits_are_clamped_with_one_warning(monsabert):
    with pytest.warns(ControlClampWarning, match="ECRB"):
        r = simulate(monsabert, {"ECRB": 1.5}, (0.0, 0.02), curves="thelen2003",
                     tendon="rigid")
    assert r.excitation[0, :, monsabert.muscle("ECRB")].max() == 1.0


def test_hold_table_equals_piecewise_constant_runs(monsabert):
    """A held table restarts at each knot; the same as running each piece in turn."""
    table = TableControls(time=[0.0, 0.05], values=[[0.1], [0.4]], names=("ECRB",), hold=True)
    whole = simulate(monsabert, table, (0.0, 0.1), curves="thelen2003", settings=TIGHT)
    first = simulate(monsabert, {"ECRB": 0.1}, (0.0, 0.05), curves="thelen2003", settings=TIGHT)
    second = simulate(monsabert, {"ECRB": 0.4}, (0.05, 0.1), first.state(-1),
                      curves="thelen2003", settings=TIGHT)
    # the same integration up to the step-size history: measured 4e-12 rad (rtol 1e-10)
    np.testing.assert_allclose(whole.q[0, -1], second.q[0, -1], rtol=0, atol=1e-9)


def test_each_member_keeps_its_own_control_interpolation(monsabert):
    """An interpolated table and held constants in one batch: each member as alone."""
    ramp = TableControls(time=[0.0, 0.1], values=[[0.0], [0.5]], names=("ECRB",))
    kw = {"curves": "thelen2003", "settings": TIGHT}
    batch = simulate(monsabert, [ramp, {"ECRB": 0.2}], (0.0, 0.1), **kw)
    for i, ctl in enumerate((ramp, {"ECRB": 0.2})):
        alone = simulate(monsabert, ctl, (0.0, 0.1), **kw)
        np.testing.assert_array_equal(batch.q[i], alone.q[0])
        np.testing.assert_array_equal(batch.excitation[i], alone.excitation[0])
    e = batch.excitation[0, :, monsabert.muscle("ECRB")]
    np.testing.assert_allclose(e, 5.0 * batch.t, rtol=0, atol=1e-12)  # interpolated, not held


def test_closed_loop_callback_holds_a_posture(monsabert):
    """A PD law on the extensors and flexors brings flexion to a target."""
    target = np.deg2rad(-20.0)
    flex = monsabert.coordinate("flexion")
    ext = [monsabert.muscle(n) for n in ("ECRB", "ECRL", "ECU")]
    fle = [monsabert.muscle(n) for n in ("FCR", "FCU")]

    def pd(t, states):
        e = states.q[:, flex] - target
        u = np.full((states.q.shape[0], monsabert.n_muscles), 0.02)
        drive = np.clip(4.0 * e + 0.3 * states.qdot[:, flex], -1, 1)
        u[:, ext] += np.clip(drive, 0, None)[:, None]
        u[:, fle] += np.clip(-drive, 0, None)[:, None]
        return np.clip(u, 0, 1)

    r = simulate(monsabert, CallbackControls(function=pd, rate=200.0), (0.0, 1.5),
                 curves="thelen2003")
    assert r.ok
    assert abs(np.rad2deg(r.q[0, -1, flex] - target)) < 3.0


def test_a_failing_member_is_reported_and_the_others_go_on(monsabert):
    """Member 1 is pushed by 5 kN m into its passive stop: it needs ~9,000 steps, more
    than the 1,000 allowed; member 0 finishes in ~50."""
    gen = np.array([[0.0, 0.0], [5000.0, 0.0]])
    r = simulate([monsabert, monsabert], {"ECRB": 0.1}, (0.0, 0.5), curves="thelen2003",
                 generalized_forces=gen,
                 settings=I.ExplicitSettings(rtol=1e-6, atol=1e-8, max_steps=1000))
    assert r.status.tolist() == [0, 3]
    assert r.message[0] == "ok" and "too many steps" in r.message[1] and "flexion=" in r.message[1]
    assert 0 < r.t_reached[1] < 0.5
    assert np.all(np.isfinite(r.q[0])) and np.isnan(r.q[1, -1]).all()
    after = r.t > r.t_reached[1]
    assert np.isnan(r.tendon_force[1, after]).all()


def test_members_with_other_geometry_are_refused():
    """Members share member 0's paths and joints: another geometry is an error, not
    a silent run on member 0's."""
    from carpus.models.yao2012 import Yao2012Parameters, yao2012_spec

    a = carpus.compile(yao2012_spec(Yao2012Parameters(), skeleton="decoupled"))
    b = carpus.compile(yao2012_spec(Yao2012Parameters(r_FE_FCU=0.012), skeleton="decoupled"))
    heavier = carpus.compile(yao2012_spec(Yao2012Parameters(J_FE=2e-3), skeleton="decoupled"))
    with pytest.raises(SpecError, match="member 1's model 'yao2012' has other muscle paths"):
        simulate([a, b], {"FCU": 0.3}, (0.0, 0.05))
    sim = simulate([a, heavier], {"FCU": 0.3}, (0.0, 0.05))  # inertia may differ
    assert sim.ok and abs(sim.q[1, -1, 0]) < abs(sim.q[0, -1, 0])


def test_states_only_run_has_the_same_states_and_no_derived_fields(monsabert):
    """``derived=False`` skips the per-output evaluations; the integration is the same."""
    ramp = TableControls(time=[0.0, 0.1], values=[[0.0], [0.5]], names=("ECRB",))
    kw = {"curves": "thelen2003", "settings": TIGHT}
    full = simulate(monsabert, ramp, (0.0, 0.1), **kw)
    states = simulate(monsabert, ramp, (0.0, 0.1), derived=False, **kw)
    np.testing.assert_array_equal(states.q, full.q)
    np.testing.assert_array_equal(states.activation, full.activation)
    np.testing.assert_array_equal(states.n_rhs, full.n_rhs)
    assert states.tendon_force is None and states.mtu_length is None
    assert states.qddot is None and states.excitation is None
    # no fibre is a state here (rigid/equilibrium tendons): not computed, NaN as documented
    assert np.isnan(states.fiber_length).all()
    pd = CallbackControls(function=lambda t, s: np.full((s.q.shape[0], monsabert.n_muscles), 0.1),
                          rate=100.0)
    closed = simulate(monsabert, pd, (0.0, 0.05), derived=False, **kw)
    assert closed.ok and closed.tendon_force is None
    np.testing.assert_array_equal(closed.q, simulate(monsabert, pd, (0.0, 0.05), **kw).q)
