"""MoBL-ARMS 4.1 (Saul et al. 2015) against OpenSim 4.6: tori, couplers, moving points.

Every muscle's length agrees with OpenSim's at random poses inside the coordinate
ranges (the 13 coordinate couplers evaluated as OpenSim evaluates them: its own
coupler functions, set without assembly). Moment arms agree with
``computeMomentArm`` wherever OpenSim's formula is exact, i.e. for the 33 muscles
without a ``MovingPathPoint``, tori included. For the 17 with one, OpenSim's
``computeMomentArm`` leaves out a moving point's sliding on pieces whose two ends
are on one body, so it is not ``-dL/dq`` there (up to 2.4 cm off, measured); carpus
gives ``-dL/dq``, checked here by central differences on the one whose path has no
wrap (APL); beside a wrap in ``test_osim_mobl_moment_arms.py`` (500 poses). Lines of
action (``muscle_wrenches_on``) over tori and the other wraps do the moment arms' virtual
work about the elbow and the forearm.

Measured (seed 0, 100 poses for lengths, 24 for moment arms): lengths within
2.3e-11 m of OpenSim (TMIN; the torus muscles within 6e-14 m); moment arms of the
muscles without moving points within 3.3e-14 m; APL (moving points, no wrap) within
1.8e-10 m of the central difference (h = 1e-6 rad).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import carpus
from carpus.geometry.osim_wrap import TORUS, OsimWrappedPathSet
from carpus.io.osim import OsimWarning, read_osim
from carpus.spec import MovingPathPointSpec
from opensim_couplers import coupler_table, set_coupled

N_LENGTH_POSES = 100
N_ARM_POSES = 24


@pytest.fixture(scope="module")
def mobl(opensim_dir):
    path = opensim_dir / "MOBL_ARMS_41.osim"
    if not path.exists():
        pytest.skip(f"{path} not present")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        spec = read_osim(path)
    return path, spec, carpus.compile(spec)


def _poses(model, n, seed=0):
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    return lo + (hi - lo) * np.random.default_rng(seed).random((n, model.n_dof))


def _opensim(path, model, poses, with_arms):
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("error")
    om = osim.Model(str(path))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    couplers = coupler_table(osim, om)
    names = model.coordinate_names
    lengths = np.empty((len(poses), model.n_muscles))
    arms = np.empty((len(poses), model.n_muscles, model.n_dof))
    for k, q in enumerate(poses):
        values = dict(zip(names, map(float, q), strict=True))
        for n, v in values.items():
            cs.get(n).setValue(state, v, False)
        set_coupled(osim, cs, state, couplers, values)  # the couplers' own functions
        om.realizePosition(state)
        for i, name in enumerate(model.muscle_names):
            mus = ms.get(name)
            lengths[k, i] = mus.getLength(state)
            if with_arms:
                arms[k, i] = [mus.computeMomentArm(state, cs.get(n)) for n in names]
    return lengths, arms


def test_mobl_reads_its_tori(mobl):
    _, spec, model = mobl
    tori = [w for w in spec.osim_wrap_objects if type(w).__name__ == "OsimWrapTorusSpec"]
    assert len(tori) == 11
    s = [p for p in model.paths if isinstance(p, OsimWrappedPathSet)][0]
    assert int(np.sum(s.object_kind == TORUS)) == 11


def test_mobl_lengths_match_opensim_for_every_muscle(mobl, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path, _, model = mobl
    poses = _poses(model, N_LENGTH_POSES)
    ref, _ = _opensim(path, model, poses, with_arms=False)
    got = carpus.length(model, poses)
    assert np.max(np.abs(got - ref)) <= 5e-10  # measured 7.6e-11 m


def test_mobl_moment_arms_match_opensim_where_its_formula_is_exact(mobl, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path, spec, model = mobl
    poses = _poses(model, N_ARM_POSES, seed=1)
    ref_len, ref_arm = _opensim(path, model, poses, with_arms=True)
    g = carpus.path_geometry(model, poses)
    assert np.max(np.abs(g.length - ref_len)) <= 1e-9
    moving = {m.name for m in spec.muscles
              if any(isinstance(p, MovingPathPointSpec) for p in m.path.points)}
    assert len(moving) == 17
    exact = [model.muscle(n) for n in model.muscle_names if n not in moving]
    # measured 7.0e-14 m, the torus muscles (ECRL, ECRB, ECU, FCR, DELT3, INFSP) included
    assert np.max(np.abs(g.moment_arms[:, exact] - ref_arm[:, exact])) <= 5e-13
    # moving points: OpenSim's formula misses their sliding on same-body pieces
    rows = [model.muscle(n) for n in sorted(moving)]
    assert np.max(np.abs(g.moment_arms[:, rows] - ref_arm[:, rows])) > 1e-3
    plain = [model.muscle(m.name) for m in spec.muscles
             if m.name in moving and not m.path.osim_wraps]
    assert plain
    h = 1e-6
    fd = np.empty((len(poses), len(plain), model.n_dof))
    for j in range(model.n_dof):
        dq = np.zeros(model.n_dof)
        dq[j] = h
        fd[..., j] = -(carpus.length(model, poses + dq)[:, plain]
                       - carpus.length(model, poses - dq)[:, plain]) / (2 * h)
    err = np.max(np.abs(g.moment_arms[:, plain] - fd))
    assert err <= 1.8e-9, err  # measured 1.8e-10


@pytest.mark.parametrize(("segment", "coordinate"), [("ulna", "elbow_flexion"), ("radius", "pro_sup")])
def test_mobl_lines_of_action_do_the_moment_arms_work(mobl, segment, coordinate):
    """Lines of action over tori (and the other wraps): the wrench of a unit tension on
    the subtree a coordinate turns rigidly (no coupler follows elbow_flexion or pro_sup),
    dotted with that subtree's twist per unit speed, is the generalised force, i.e. the
    moment arm (checked against OpenSim's computeMomentArm above). Exactly so for the
    muscles without moving points (a sliding point's generalised force has no wrench)
    and with one path wrap: with several, OpenSim's directions are those of the contact
    points first seen in a pose, which a later pass may move, and a piece inside the
    subtree then does work (ECRL 1.3e-5 m, PQ 3.3e-6 m, measured; as in OpenSim)."""
    from carpus.geometry.kinematics import kinematics
    from carpus.geometry.paths import muscle_wrenches_on

    _, spec, model = mobl
    poses = _poses(model, 30, seed=2)
    force, moment = muscle_wrenches_on(model, poses, segment)
    kin = kinematics(model, poses)
    k, j = model.segment(segment), model.coordinate(coordinate)
    work = (np.einsum("pmi,pi->pm", force, kin.linear_jacobian[:, k, :, j])
            + np.einsum("pmi,pi->pm", moment, kin.angular_jacobian[:, k, :, j]))
    arms = carpus.path_geometry(model, poses).moment_arms[..., j]
    single = [model.muscle(m.name) for m in spec.muscles if len(m.path.osim_wraps) <= 1
              and not any(isinstance(p, MovingPathPointSpec) for p in m.path.points)]
    assert {"ECRB", "ECU"} <= {model.muscle_names[i] for i in single}  # one torus each
    assert np.max(np.abs(arms[:, single])) > 0.01
    err = np.max(np.abs(work[:, single] - arms[:, single]))
    assert err <= 1e-15, err  # measured 1.6e-16 m (elbow_flexion), 8.3e-17 m (pro_sup)
