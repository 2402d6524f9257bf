"""Forward pipeline: activation recursion, mapping, torque sum, stiffness, parameters I/O."""

from __future__ import annotations

import numpy as np
import pytest
from emg_helpers import small_subject

from carpus.emg import GroupMapping, default_parameters, forward, load_parameters, save_parameters
from carpus.emg.forward import activations
from carpus.errors import CarpusError


def test_activation_matches_hand_recursion():
    p = default_parameters(c1=-0.6, c2=-0.3, shape=-1.0, delay=0.02)
    fs = 100.0
    e = np.clip(np.sin(np.linspace(0, 6, 300)) ** 2, 0, 1)[:, None] * np.ones((1, 6))
    u, a = activations(p, e, fs)
    b1, b2 = -0.9, 0.18
    al = 1 + b1 + b2
    ref = np.zeros(300)
    u1 = u2 = 0.0
    for k in range(300):
        if k == 2:
            u1 = u2 = 0.5 * (e[0, 0] + e[1, 0])
        ref[k] = al * e[k, 0] - b1 * u1 - b2 * u2
        u2, u1 = u1, ref[k]
    delayed = np.concatenate([[0.0, 0.0], ref[:-2]])  # 0.02 s = 2 samples
    np.testing.assert_allclose(u[:, 0], delayed, atol=1e-12)
    np.testing.assert_allclose(a[:, 0], np.expm1(-1.0 * delayed) / np.expm1(-1.0), atol=1e-12)


def test_torque_is_sum_of_moments_and_outputs_are_consistent():
    sub = small_subject()
    tr = sub.trials[0]
    r = forward(sub.truth, tr)
    kin = tr.kinematics.select(r.muscles)
    np.testing.assert_allclose(r.torque, (kin.moment_arm * r.force).sum(axis=1), rtol=1e-12)
    assert r.converged.all() and r.penalty.max() == 0.0
    # flexors get CST_FLE, extensors CST_EXT
    np.testing.assert_array_equal(r.excitation[:, 3], tr.excitation[:, 0])
    np.testing.assert_array_equal(r.excitation[:, 0], tr.excitation[:, 1])
    # joint stiffness = sum r^2 K_mtu - dr F
    k = (kin.moment_arm ** 2 * r.mtu_stiffness - kin.moment_arm_derivative * r.force).sum(axis=1)
    np.testing.assert_allclose(r.joint_stiffness, k, rtol=1e-12)
    assert np.all(np.isfinite(r.joint_stiffness)) and r.joint_stiffness.mean() > 0


def test_rigid_and_elastic_tendon_agree_for_short_stiff_tendons():
    sub = small_subject()
    tr = sub.trials[0]
    p = sub.truth
    short = p.replace(tendon_slack_length=p.muscles.tendon_slack_length * 0.2)
    # shift lengths so the fibres keep their operating range with the short tendon
    import dataclasses

    kin = tr.kinematics
    dl = (p.muscles.tendon_slack_length * 0.8)
    kin2 = dataclasses.replace(kin, length=kin.length - dl)
    tr2 = dataclasses.replace(tr, kinematics=kin2)
    fe = forward(short, tr2, tendon="elastic", stiffness=False).torque
    fr = forward(short, tr2, tendon="rigid", stiffness=False).torque
    assert np.max(np.abs(fe - fr)) < 0.05 * np.ptp(fr)


def test_unknown_muscle_in_mapping():
    sub = small_subject()
    m = GroupMapping(groups={"CST_FLE": ("FCR", "FCU", "FDP"), "CST_EXT": ("ECRL", "ECRB", "ECU")})
    with pytest.raises(CarpusError, match="unknown muscle 'FDP' in group 'CST_FLE'"):
        forward(sub.truth, sub.trials[0], mapping=m)
    with pytest.raises(CarpusError, match="is in groups"):
        GroupMapping(groups={"a": ("FCR",), "b": ("FCR",)})


def test_parameters_json_round_trip(tmp_path):
    p = small_subject().truth
    q = load_parameters(save_parameters(p, tmp_path / "p.json"))
    for f in ("c1", "c2", "shape"):
        np.testing.assert_array_equal(getattr(q, f), getattr(p, f))
    np.testing.assert_array_equal(q.muscles.strength, p.muscles.strength)
    np.testing.assert_array_equal(q.muscles.tendon_slack_length, p.muscles.tendon_slack_length)
    assert q.names == p.names and q.delay == p.delay


def test_status_per_frame_reports_the_tendon_equilibrium():
    """issue 14 (carpus.status): 0 where every MTU's EET equilibrium was found; a solver
    allowed one iteration cannot converge (its own ``converged`` flags say where), and
    those frames are NOT_CONVERGED with the MTUs named."""
    from carpus.muscles import EquilibriumTendonSolver, equilibrium_elastic_tendon
    from carpus.status import StatusCode

    sub = small_subject()
    tr = sub.trials[0]
    r = forward(sub.truth, tr, stiffness=False)
    assert r.status.shape == r.time.shape and r.ok and set(r.message) == {"ok"}
    one = EquilibriumTendonSolver(max_iterations=1, force_tolerance=1e-12)
    bad = forward(sub.truth, tr, stiffness=False, solver=one)
    kin = tr.kinematics.select(bad.muscles)
    st = equilibrium_elastic_tendon(sub.truth.muscles, kin.length, kin.velocity, bad.activation,
                                    solver=one)
    expect = np.where(st.converged.all(axis=1), 0, StatusCode.NOT_CONVERGED)
    assert not bad.ok and (expect != 0).any()
    np.testing.assert_array_equal(bad.status, expect)
    k = int(np.flatnonzero(bad.status)[0])
    names = [m for m, c in zip(bad.muscles, st.converged[k], strict=True) if not c]
    assert bad.message[k].startswith("not converged: t = ")
    assert f"no tendon equilibrium for {', '.join(names)}" in bad.message[k]
