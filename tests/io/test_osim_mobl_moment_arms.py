"""MoBL-ARMS 4.1 against OpenSim 4.6 on 500 random poses: lengths, and moment arms beside
moving points, where OpenSim's ``computeMomentArm`` skips a moving point's motion.

OpenSim's formula (``MomentArmSolver::solve`` with the path's ``addInEquivalentForces``,
i.e. ``GeometryPath::produceForces``, OpenSim 4.5+): a unit tension along each path piece
whose two ends are on *different* bodies, applied at the ends as station forces (a wrap's
contact points as stations fixed on the wrap object's body), plus, for a
``MovingPathPoint`` at the end of such a piece, the generalised force ``dP/dq . u`` on its
coordinate. A piece with both ends on one body contributes nothing, so the sliding of a
moving point along it is skipped, and so is the way the wraps' contact points follow a
moving point. carpus gives OpenSim's formula for the motion of the bodies and the exact
``-dL/dq`` of the moving points' sliding (central differences through OpenSim's wrap
rules, ``OsimWrappedPathSet``).

The independent truth for the sliding: a copy of MoBL-ARMS written here with the opensim
API, where each moving point follows a new coordinate ``<c>__slide`` (a pin of a dummy
body, same range) instead of ``c``. At ``<c>__slide = c`` it is the same model; OpenSim's
``computeMomentArm`` about ``c`` is then the bodies' part alone, and the central
difference of OpenSim's length over ``<c>__slide`` the sliding's part, ``-dL/dq`` computed
by OpenSim.

At a few poses OpenSim's own length is chaotic (its multi-wrap passes and loose
tolerances amplify rounding): a perturbation of 1e-12 rad moves it by 4e-7 to 3.5e-4 m
(TMIN, INFSP, measured). No implementation can agree with it there to 1e-9 m; the test
checks that carpus's difference stays within OpenSim's own spread at those poses, and
that they are rare.

Measured (seed 0, 500 poses): lengths within 1e-9 m of OpenSim at all but 1 of 25,000
muscle·poses (TMIN at pose 216, 1.7e-7 m, where 1e-12 rad moves OpenSim's own length by
5.5e-7 m; both NaN at one DELT3 pose); moment arms within 3.3e-14 m of
``computeMomentArm`` wherever no moving point moves (24 poses, all 50 muscles, 7
coordinates); beside moving points (17 muscles, their coordinate, 500 poses) within 1e-9 m
of OpenSim's ``-dL/dq`` in 99.1 % of the entries (median 1.4e-11 m), and in the others
within 5.3e-15 m of what the two lengths' own difference at q +- h allows (up to 3.9e-8
m over 2h = 2e-6). carpus's own central difference (slide copy, h = 2e-6, where it agrees
with h = 1e-6 to 1e-9: 98.8 % to 100 % of the entries) within 9.0e-10 m.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from opensim_couplers import coupler_table, set_coupled

import carpus
from carpus.io.osim import OsimWarning, read_osim
from carpus.spec import MovingPathPointSpec

N_POSES = 500  # lengths and moving-point arms
N_ARM_POSES = 24  # every muscle about every coordinate
H = 1e-6  # rad, OpenSim's central difference over a slide coordinate
CHAOS_STEP = 1e-12  # rad, the perturbation that shows OpenSim's length chaotic


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        spec = read_osim(path)
    return spec, carpus.compile(spec)


def _slide_model(osim, src, dst, sockets: int | None = 69) -> list[str]:
    """Write ``src`` (MoBL-ARMS) with every moving point following ``<c>__slide``; the
    coordinates. ``sockets``: how many coordinate sockets that rewrites (None: any)."""
    om = osim.Model(str(src))
    om.initSystem()
    coords = set()
    for m in range(om.getMuscles().getSize()):
        pps = osim.GeometryPath.safeDownCast(om.getMuscles().get(m).getGeometryPath()).getPathPointSet()
        for i in range(pps.getSize()):
            mp = osim.MovingPathPoint.safeDownCast(pps.get(i))
            if mp is not None:
                coords.add(mp.getXCoordinate().getName())
    for c in sorted(coords):
        orig = om.getCoordinateSet().get(c)
        body = osim.Body(f"{c}__slider", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
        om.addBody(body)
        joint = osim.PinJoint(f"{c}__slide_joint", om.getGround(), body)
        q = joint.updCoordinate()
        q.setName(f"{c}__slide")
        q.setRangeMin(orig.getRangeMin())
        q.setRangeMax(orig.getRangeMax())
        q.setDefaultValue(orig.getDefaultValue())
        om.addJoint(joint)
    om.finalizeConnections()
    om.printToXML(str(dst))
    # the moving points' coordinate sockets (only MovingPathPoint has socket_x_coordinate)
    text, n = re.subn(
        r"<socket_([xyz])_coordinate>/jointset/[^/<]+/([^/<]+)</socket_\1_coordinate>",
        lambda m: (f"<socket_{m.group(1)}_coordinate>/jointset/{m.group(2)}__slide_joint/"
                   f"{m.group(2)}__slide</socket_{m.group(1)}_coordinate>"),
        dst.read_text())
    assert sockets is None or n == sockets  # MoBL-ARMS: 23 moving points x 3 sockets
    dst.write_text(text)
    return sorted(coords)


class _OpenSim:
    def __init__(self, osim, path):
        self.om = osim.Model(str(path))
        self.state = self.om.initSystem()
        self.cs, self.ms = self.om.getCoordinateSet(), self.om.getMuscles()
        self.couplers = coupler_table(osim, self.om)
        self.osim = osim

    def pose(self, values):
        for n, v in values.items():
            self.cs.get(n).setValue(self.state, float(v), False)
        set_coupled(self.osim, self.cs, self.state, self.couplers, dict(values))
        self.om.realizePosition(self.state)

    def lengths(self, names):
        return [self.ms.get(n).getLength(self.state) for n in names]

    def arm(self, muscle, coordinate):
        return self.ms.get(muscle).computeMomentArm(self.state, self.cs.get(coordinate))


@pytest.fixture(scope="module")
def ref(opensim_dir, tmp_path_factory):
    """carpus and OpenSim on MoBL-ARMS and on its slide copy, computed once."""
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("error")
    src = opensim_dir / "MOBL_ARMS_41.osim"
    if not src.exists():
        pytest.skip(f"{src} not present")
    spec, model = _load(src)
    slide_path = tmp_path_factory.mktemp("mobl_slide") / "mobl_slide.osim"
    slid = _slide_model(osim, src, slide_path)
    _, smodel = _load(slide_path)
    names = list(model.coordinate_names)
    snames = list(smodel.coordinate_names)
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    poses = lo + (hi - lo) * np.random.default_rng(0).random((N_POSES, model.n_dof))
    # each moving-point muscle and the one coordinate its moving points follow
    movers = {}
    for m in spec.muscles:
        cs = {c for p in m.path.points if isinstance(p, MovingPathPointSpec)
              for c in p.coordinates if c is not None}
        if cs:
            (movers[m.name],) = cs
    osa, oss = _OpenSim(osim, src), _OpenSim(osim, slide_path)
    muscles = list(model.muscle_names)
    os_len = np.empty((N_POSES, len(muscles)))
    os_body = np.empty((N_POSES, len(movers)))  # computeMomentArm about c, slide copy
    os_slide = np.empty((N_POSES, len(movers)))  # -dL/d(c__slide), OpenSim's lengths
    os_arm = np.empty((N_ARM_POSES, len(muscles), len(names)))
    for k, q in enumerate(poses):
        values = dict(zip(names, q, strict=True))
        osa.pose(values)
        os_len[k] = osa.lengths(muscles)
        if k < N_ARM_POSES:
            os_arm[k] = [[osa.arm(m, c) for c in names] for m in muscles]
        svalues = {**values, **{f"{c}__slide": values[c] for c in slid}}
        oss.pose(svalues)
        os_body[k] = [oss.arm(m, c) for m, c in movers.items()]
        for c in slid:
            on = [i for i, v in enumerate(movers.values()) if v == c]
            ls = []
            for sign in (1, -1):
                oss.pose({**svalues, f"{c}__slide": svalues[f"{c}__slide"] + sign * H})
                ls.append(oss.lengths([list(movers)[i] for i in on]))
            os_slide[k, on] = -(np.array(ls[0]) - np.array(ls[1])) / (2 * H)
    return {"spec": spec, "model": model, "smodel": smodel, "names": names, "snames": snames,
            "slid": slid, "poses": poses, "movers": movers, "os_len": os_len, "os_body": os_body,
            "os_slide": os_slide, "os_arm": os_arm, "osa": osa}


def _slide_poses(ref, poses):
    names, snames = ref["names"], ref["snames"]
    idx = [names.index(n.removesuffix("__slide")) for n in snames]
    return poses[:, idx]


def _chaotic(ref, k, muscle):
    """OpenSim's own spread of a muscle's length under 1e-12-rad perturbations of pose k."""
    osa, names = ref["osa"], ref["names"]
    rng = np.random.default_rng(k)
    out = []
    for dq in CHAOS_STEP * rng.standard_normal((12, len(names))):
        osa.pose(dict(zip(names, ref["poses"][k] + dq, strict=True)))
        out.append(osa.lengths([muscle])[0])
    return float(np.ptp(out))


def test_mobl_lengths_match_opensim_on_500_poses(ref):
    model = ref["model"]
    got = carpus.length(model, ref["poses"])
    # where OpenSim gives NaN (DELT3 at one pose: its path enters a wrap), so does carpus
    np.testing.assert_array_equal(np.isnan(got), np.isnan(ref["os_len"]))
    assert np.isnan(got).sum() <= 5  # measured 1
    err = np.nan_to_num(np.abs(got - ref["os_len"]), nan=0.0)
    bad = np.argwhere(err > 1e-9)
    assert len(bad) <= 10, bad  # measured 1 of 25,000 (TMIN, pose 216)
    for k, i in bad:  # OpenSim's length is chaotic there: carpus within its own spread
        spread = _chaotic(ref, int(k), model.muscle_names[i])
        assert err[k, i] <= spread, (model.muscle_names[i], k, err[k, i], spread)  # 0.31x
    assert np.median(err) <= 1e-15


def test_mobl_moment_arms_are_opensims_where_no_moving_point_moves(ref):
    model, names, movers = ref["model"], ref["names"], ref["movers"]
    g = carpus.path_geometry(model, ref["poses"][:N_ARM_POSES])
    ok = np.ones(g.moment_arms.shape, bool)
    for m, c in movers.items():
        ok[:, model.muscle(m), names.index(c)] = False  # the moving point's coordinate
    chaotic = ~(np.abs(g.length - ref["os_len"][:N_ARM_POSES]) <= 1e-9)  # NaN too
    ok &= ~chaotic[..., None]
    assert ok.mean() > 0.95
    err = np.abs(g.moment_arms - ref["os_arm"])[ok]
    assert np.max(err) <= 3e-13  # measured 3.3e-14 m
    # where a moving point moves, OpenSim's formula is not -dL/dq (it skips the sliding)
    moving = ~ok & ~chaotic[..., None]
    assert np.max(np.abs(g.moment_arms - ref["os_arm"])[moving]) > 1e-3


def test_mobl_moment_arms_beside_moving_points_are_minus_dl_dq(ref):
    model, smodel, names, snames = ref["model"], ref["smodel"], ref["names"], ref["snames"]
    movers, poses = ref["movers"], ref["poses"]
    assert len(movers) == 17 and sum(bool(ref["spec"].muscles[model.muscle(m)].path.osim_wraps)
                                     for m in movers) == 16
    rows = [model.muscle(m) for m in movers]
    cols = [names.index(c) for c in movers.values()]
    got = carpus.path_geometry(model, poses).moment_arms[:, rows, cols]
    truth = ref["os_body"] + ref["os_slide"]  # OpenSim: bodies' formula + sliding's -dL/dq
    err = np.abs(got - truth)
    # where they differ by more than 1e-9 m: the uncertainty of OpenSim's difference,
    # |(carpus - OpenSim length at q + h) - (... at q - h)| / 2h on the slide copy
    far = np.flatnonzero(np.any(err > 1e-9, axis=1))
    assert np.mean(err > 1e-9) <= 0.02, np.mean(err > 1e-9)  # measured 0.9 % of the entries
    sp = _slide_poses(ref, poses)
    srows = [smodel.muscle(m) for m in movers]
    fd = np.zeros((len(far), len(movers)))
    for c in set(movers.values()):
        dq = np.zeros(smodel.n_dof)
        dq[snames.index(f"{c}__slide")] = H
        lp = carpus.length(smodel, sp[far] + dq)[:, srows]
        lm = carpus.length(smodel, sp[far] - dq)[:, srows]
        on = np.array([v == c for v in movers.values()])
        fd[:, on] = -(lp - lm)[:, on] / (2 * H)
    slack = np.zeros_like(err)
    slack[far] = np.abs(fd - ref["os_slide"][far])
    chaotic = ~(np.abs(carpus.length(model, poses)[:, rows] - ref["os_len"][:, rows]) <= 1e-9)
    assert not chaotic.any()  # no moving-point muscle is among the chaotic ones
    excess = (err - slack)[err > 1e-9]
    assert np.max(excess) <= 5e-14, np.max(excess)  # measured 5.3e-15 m
    assert np.median(err) <= 1e-10
    # carpus's own central difference of its length, another step, on the slide copy:
    # -dL/d(c__slide) is carpus's moment arm about the slide coordinate
    sg = carpus.path_geometry(smodel, sp[:100])
    for c in set(movers.values()):
        j = snames.index(f"{c}__slide")
        own = []
        for h in (2e-6, 1e-6):
            dq = np.zeros(smodel.n_dof)
            dq[j] = h
            own.append(-(carpus.length(smodel, sp[:100] + dq)
                         - carpus.length(smodel, sp[:100] - dq)) / (2 * h))
        on = [smodel.muscle(m) for m, v in movers.items() if v == c]
        smooth = np.abs(own[0] - own[1])[:, on] <= 1e-9  # no wrap switch within +-2e-6
        assert smooth.mean() >= 0.98  # measured 98.8 % (shoulder_elv) to 100 %
        err = np.abs(sg.moment_arms[:, on, j] - own[0][:, on])[smooth]
        assert np.max(err) <= 1e-9  # measured 9.0e-10 m (shoulder_elv), 5.6e-11 to 6.1e-10
    # and the chain rule: about c in MoBL-ARMS = about c plus about c__slide in the copy
    jc = [snames.index(c) for c in movers.values()]
    js = [snames.index(f"{c}__slide") for c in movers.values()]
    np.testing.assert_allclose(got[:100], sg.moment_arms[:, srows, jc] + sg.moment_arms[:, srows, js],
                               rtol=0, atol=1e-15)
