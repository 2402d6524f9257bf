"""OpenSim ``MovingPathPoint``: read, exact moment arms, checked against OpenSim 4.6."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import carpus
from carpus.errors import FileFormatError, SpecError
from carpus.geometry import functions as fn
from carpus.geometry.kinematics import kinematics
from carpus.geometry.osim_wrap import OsimWrappedPathSet
from carpus.geometry.paths import path_geometry
from carpus.io.osim import read_osim
from carpus.spec import (
    CoordinateSpec,
    HingeSpec,
    ModelSpec,
    MovingPathPointSpec,
    MuscleSpec,
    PathPointSpec,
    PointPathSpec,
    SegmentSpec,
)

FIXTURE = Path(__file__).parent / "fixtures" / "moving_point.osim"
MUSCLES = ("mover", "coupled_mover", "same_body")
POSES = np.linspace(-0.5, 2.0, 26)  # elbow_flex over its whole range (wrist_flex = elbow / 2)


@pytest.fixture(scope="module")
def model():
    return carpus.compile(read_osim(FIXTURE))


def _length(model, q):
    return path_geometry(model, np.atleast_1d(np.asarray(q, float))).length


def test_reads_moving_points_as_specs():
    spec = read_osim(FIXTURE)
    assert [m.name for m in spec.muscles] == list(MUSCLES)
    mover = spec.muscles[0].path.points[1]
    assert isinstance(mover, MovingPathPointSpec)
    assert mover.segment == "forearm" and mover.name == "mover-P2"
    assert isinstance(mover.functions[0], fn.SimmSpline)
    assert isinstance(mover.functions[2], fn.Constant)
    assert mover.coordinates == ("elbow_flex", "elbow_flex", None)  # a constant needs none
    np.testing.assert_allclose(mover.position, (0.01, -0.05, 0.004))
    assert not np.allclose(mover.rotation, np.eye(3))  # on the tilted offset frame
    coupled = spec.muscles[1].path.points[1]
    assert coupled.coordinates == ("wrist_flex",) * 3  # the dependent (coupled) coordinate
    assert all(type(p) is PathPointSpec for m in spec.muscles for p in m.path.points[::2])


def test_moving_paths_go_to_the_plain_python_path_set(model):
    assert tuple(model.coordinate_names) == ("elbow_flex",)
    (paths,) = model.paths
    assert isinstance(paths, OsimWrappedPathSet)
    assert sorted(paths.muscles.tolist()) == [0, 1, 2]


def test_moving_point_location_follows_its_functions(model):
    spec = read_osim(FIXTURE)
    pt = spec.muscles[0].path.points[1]
    q = 0.7
    local = np.asarray(pt.position) + np.asarray(pt.rotation) @ np.array(
        [float(pt.functions[0].value(q)), float(pt.functions[1].value(q)), 0.005])
    # the path from the ground point through the moving point to the hand point
    kin = kinematics(model, np.array([q]))
    seg = {n: i for i, n in enumerate(model.segment_names)}

    def world(s, p):
        return kin.rotation[seg[s]] @ np.asarray(p) + kin.translation[seg[s]]

    pts = [world("ground", spec.muscles[0].path.points[0].position), world("forearm", local),
           world("hand", spec.muscles[0].path.points[2].position)]
    expected = sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:], strict=True))
    assert abs(_length(model, q)[0] - expected) < 1e-13


def test_moment_arms_are_minus_dl_dq(model):
    h = 1e-6
    for q in POSES[1:-1]:
        arms = path_geometry(model, np.array([q])).moment_arms[:, 0]
        fd = -(_length(model, q + h) - _length(model, q - h)) / (2 * h)
        np.testing.assert_allclose(arms, fd, atol=1e-9, rtol=0)


def _two_segment_spec(point):
    return ModelSpec(
        name="tiny",
        coordinates=[CoordinateSpec("q", (-1.0, 1.0))],
        segments=[SegmentSpec("ground"),
                  SegmentSpec("arm", "ground", [HingeSpec("q", (0.0, 0.0, 1.0))],
                              offset=(0.0, 0.1, 0.0))],
        muscles=[MuscleSpec("m", PointPathSpec([PathPointSpec("ground", (0.05, 0.2, 0.0)), point,
                                                PathPointSpec("arm", (0.0, -0.2, 0.01))]),
                            100.0, 0.1, 0.1)],
    )


def test_spec_level_moving_point_with_mixed_and_missing_coordinates():
    z = fn.Polynomial(coefficients=(0.01, 0.0, 0.002))
    pt = MovingPathPointSpec("arm", (0.01, 0.0, 0.0), functions=(fn.Linear(slope=0.02), None, z),
                             coordinates=("q", None, None))
    m = carpus.compile(_two_segment_spec(pt))
    h = 1e-6
    for q in (-0.8, 0.0, 0.4):
        arm = path_geometry(m, np.array([q])).moment_arms[0, 0]
        fd = -(_length(m, q + h) - _length(m, q - h))[0] / (2 * h)
        assert abs(arm - fd) < 1e-9
    # z without a coordinate is the function at 0: 0.002
    fixed = carpus.compile(_two_segment_spec(PathPointSpec("arm", (0.01 + 0.02 * 0.3, 0.0, 0.002))))
    assert abs(_length(m, 0.3)[0] - _length(fixed, 0.3)[0]) < 1e-14


def test_spec_level_errors():
    bad = MovingPathPointSpec("arm", (0.0, 0.0, 0.0), functions=(fn.Linear(), None, None),
                              coordinates=("nope", None, None))
    with pytest.raises(SpecError, match="unknown coordinate 'nope'"):
        carpus.compile(_two_segment_spec(bad))
    bad = MovingPathPointSpec("arm", (0.0, 0.0, 0.0), functions=(lambda x: x, None, None),
                              coordinates=("q", None, None))
    with pytest.raises(SpecError, match="carpus functions"):
        carpus.compile(_two_segment_spec(bad))


def _edited(tmp_path, old, new):
    text = FIXTURE.read_text()
    assert old in text
    p = tmp_path / "edited.osim"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("<socket_y_coordinate>/jointset/elbow/elbow_flex</socket_y_coordinate>",
         "<socket_y_coordinate>/jointset/wrist/wrist_flex</socket_y_coordinate>",
         "follow different coordinates"),
        ("<socket_x_coordinate>/jointset/elbow/elbow_flex</socket_x_coordinate>", "",
         "names no coordinate"),
        ("<socket_x_coordinate>/jointset/elbow/elbow_flex</socket_x_coordinate>",
         "<socket_x_coordinate>/jointset/elbow/elbow_bend</socket_x_coordinate>",
         "unknown coordinate"),
    ],
)
def test_bad_moving_points_name_element_and_line(tmp_path, old, new, message):
    where = r"line \d+: <MovingPathPoint name='mover-P2'>: "
    with pytest.raises(FileFormatError, match=where + rf".*{message}"):
        read_osim(_edited(tmp_path, old, new))


# --- OpenSim 4.6 -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def opensim_reference(tmp_path_factory):
    osim = pytest.importorskip("opensim")
    import os

    cwd = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("opensim"))  # OpenSim writes opensim.log here
    try:
        om = osim.Model(str(FIXTURE))
        state = om.initSystem()
        cs, ms = om.getCoordinateSet(), om.getMuscles()
        elbow, wrist = cs.get("elbow_flex"), cs.get("wrist_flex")

        def at(q):
            elbow.setValue(state, float(q), False)
            wrist.setValue(state, 0.5 * float(q), False)
            om.assemble(state)
            om.realizePosition(state)
            assert abs(wrist.getValue(state) - 0.5 * elbow.getValue(state)) < 1e-12
            return ([ms.get(n).getLength(state) for n in MUSCLES],
                    [ms.get(n).computeMomentArm(state, elbow) for n in MUSCLES])

        h = 1e-6
        out = []
        for q in POSES:
            lengths, arms = at(q)
            fd = -(np.array(at(q + h)[0]) - np.array(at(q - h)[0])) / (2 * h)
            out.append((lengths, arms, fd))
    finally:
        os.chdir(cwd)
    lengths, arms, fd = (np.array(x) for x in zip(*out, strict=True))
    return lengths, arms, fd


def test_lengths_match_opensim(model, opensim_reference):
    lengths = opensim_reference[0]
    ours = path_geometry(model, POSES[:, None]).length
    assert np.max(np.abs(ours - lengths)) <= 1e-9


def test_moment_arms_match_opensim(model, opensim_reference):
    _, arms, fd = opensim_reference
    ours = path_geometry(model, POSES[:, None]).moment_arms[..., 0]
    # mover, coupled_mover: every path piece joins two bodies, OpenSim's computeMomentArm is exact
    assert np.max(np.abs(ours[:, :2] - arms[:, :2])) <= 1e-9
    # same_body: OpenSim's computeMomentArm skips the hand-to-hand piece and with it the moving
    # point's motion; carpus keeps it and agrees with the derivative of OpenSim's own lengths.
    # (interior poses: OpenSim clamps the coordinate at its range ends, so fd is one-sided there)
    assert np.max(np.abs(ours[1:-1, 2] - fd[1:-1, 2])) <= 1e-8
    assert np.max(np.abs(arms[1:-1, 2] - fd[1:-1, 2])) > 1e-3
