"""OpenSim 3.x model files (Version 30000-39999), upgraded to the 4.0 layout on reading."""

from __future__ import annotations

import dataclasses
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import carpus
from carpus.cli import main
from carpus.geometry.kinematics import expand_coordinates, kinematics
from carpus.io.osim import OsimWarning, read_osim
from carpus.io.osim_upgrade import upgrade_to_4
from carpus.spec import MovingPathPointSpec, PathCondition, PathPointSpec

# the fixture's BIC is disabled (isDisabled), which the reader reports
pytestmark = pytest.mark.filterwarnings("ignore:.*appliesForce is false")

FIXTURES = Path(__file__).parent / "fixtures"
V3 = FIXTURES / "mini_arm_v30000.osim"
V4 = FIXTURES / "mini_arm_v40000.osim"  # the same model, written by hand in the 4.0 layout
REVERSED = FIXTURES / "reversed_joints_v30000.osim"
END_PIN = "\n\t\t\t\t\t\t</PinJoint>"
ELBOW_REVERSE = ("<reverse>false</reverse>" + END_PIN, "<reverse>true</reverse>" + END_PIN)


def xyz(angles) -> np.ndarray:
    """Body-fixed X-Y-Z rotation (OpenSim's offset-frame orientation)."""
    out = np.eye(3)
    for k, a in enumerate(angles):
        c, s = np.cos(a), np.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][k]
        r = np.eye(3)
        r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
        out = out @ r
    return out


def edited(tmp_path: Path, old: str, new: str) -> tuple[Path, str]:
    text = V3.read_text()
    assert old in text, old
    text = text.replace(old, new, 1)
    path = tmp_path / "edited.osim"
    path.write_text(text)
    return path, text


def relative_pose(model, q, parent: str, child: str) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and origin of ``child`` in ``parent``'s frame at pose ``q``."""
    kin = kinematics(model, np.atleast_2d(q))
    i, j = model.segment(parent), model.segment(child)
    r_p, r_c = kin.rotation[0, i], kin.rotation[0, j]
    return r_p.T @ r_c, r_p.T @ (kin.translation[0, j] - kin.translation[0, i])


# --- the upgrade, against independent truths ------------------------------------------


def test_v3_reads_as_its_hand_written_v4_twin():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        v3 = read_osim(V3)
    # nothing in the fixture is dropped or ignored; the one warning is the disabled BIC
    assert [str(w.message).split(": ")[2] for w in caught] == ["<Millard2012EquilibriumMuscle name='BIC'>"]
    assert "appliesForce is false" in str(caught[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        v4 = read_osim(V4)
    assert v3.description == "read from mini_arm_v30000.osim"
    assert dataclasses.replace(v3, description=v4.description) == v4


def test_v3_specific_values():
    spec = read_osim(V3)
    model = carpus.compile(spec)
    assert model.coordinate_names == ("shoulder_elev", "elbow_flex")
    assert model.all_coordinate_names == ("shoulder_elev", "elbow_flex", "shoulder_rot")  # coupled
    assert model.segment_names == ("ground", "humerus", "forearm")
    np.testing.assert_array_equal(model.coordinate_default, [0.1, 0.5])
    humerus = model.segment("humerus")
    assert model.segment_mass[humerus] == 1.8
    inertia = [[0.0148, 0.0001, 0.0], [0.0001, 0.0045, -0.0002], [0.0, -0.0002, 0.0132]]
    np.testing.assert_array_equal(model.segment_inertia[humerus], inertia)  # from inertia_xx ...
    tri, bic = spec.muscles
    p1, p2, p3 = tri.path.points
    assert type(p1) is PathPointSpec and p1.segment == "ground" and p1.position == (-0.04, 0.0, 0.16)
    assert p2.segment == "humerus" and p2.condition == PathCondition("shoulder_elev", (-0.5, 1.2))
    assert isinstance(p3, MovingPathPointSpec) and p3.segment == "forearm"
    assert p3.coordinates == ("elbow_flex", "elbow_flex", None)  # z is a constant
    assert [(w.object, w.range) for w in tri.path.osim_wraps] == [("elbow_cyl", (-1, -1))]
    assert {w.name: w.segment for w in spec.osim_wrap_objects} == {"head": "ground", "elbow_cyl": "humerus"}
    assert [b.segment for b in bic.path.points] == ["ground", "humerus", "forearm"]
    # a 3.x min_control of 0 takes the type's default, as in OpenSim 4
    assert tri.min_activation == bic.min_activation == 0.01
    assert (tri.curve_family, bic.curve_family) == ("Thelen2003Muscle", "Millard2012EquilibriumMuscle")
    assert len(spec.couplers) == 1 and spec.couplers[0].dependent == "shoulder_rot"


def test_pin_joint_offsets_on_both_sides():
    """Forearm in humerus: X(location_in_parent, orientation_in_parent) Rz(q) X(location, ...)⁻¹."""
    model = carpus.compile(read_osim(V3))
    p_f, r_f = np.array([0.0061, -0.2904, -0.0123]), xyz([-0.0229, 0.2284, 0.0])
    p_m, r_m = np.array([0.0, 0.003, 0.0]), xyz([0.0, 0.0, 0.05])
    for q in (0.0, 0.4, 1.9):
        r, p = relative_pose(model, [0.7, q], "humerus", "forearm")
        rz = xyz([0.0, 0.0, q])
        np.testing.assert_allclose(r, r_f @ rz @ r_m.T, atol=1e-15)
        np.testing.assert_allclose(p, p_f - r_f @ rz @ r_m.T @ p_m, atol=1e-15)


def test_reversed_pin_joint_runs_backwards(tmp_path):
    """OpenSim 4 swaps a reversed joint's frames: the forearm follows Rz(-q)."""
    path, _ = edited(tmp_path, *ELBOW_REVERSE)
    model = carpus.compile(read_osim(path))
    p_f, r_f = np.array([0.0061, -0.2904, -0.0123]), xyz([-0.0229, 0.2284, 0.0])
    p_m, r_m = np.array([0.0, 0.003, 0.0]), xyz([0.0, 0.0, 0.05])
    for q in (0.0, 0.4, 1.9):
        r, p = relative_pose(model, [0.7, q], "humerus", "forearm")
        rz = xyz([0.0, 0.0, -q])
        np.testing.assert_allclose(r, r_f @ rz @ r_m.T, atol=1e-15)
        np.testing.assert_allclose(p, p_f - r_f @ rz @ r_m.T @ p_m, atol=1e-15)


def test_upgraded_tree_is_in_the_4_0_layout():
    root = etree.parse(str(V3), etree.XMLParser(remove_comments=True)).getroot()
    tags = ("CustomJoint", "PinJoint", "Coordinate")
    lines = {el.get("name"): el.sourceline for el in root.iter(*tags)}
    upgrade_to_4(root, lambda el: f"line {el.sourceline}")
    model = root.find("Model")
    assert root.get("Version") == "40000"
    assert model.find("Ground").get("name") == "ground"
    assert model.find("Ground/WrapObjectSet/objects/WrapSphere").get("name") == "head"
    assert [b.get("name") for b in model.iterfind("BodySet/objects/Body")] == ["humerus", "forearm"]
    assert model.find("BodySet/objects/Body/Joint") is None
    joints = model.findall("JointSet/objects/*")
    assert [(j.tag, j.get("name")) for j in joints] == [("CustomJoint", "shoulder"), ("PinJoint", "elbow")]
    elbow = joints[1]
    assert elbow.findtext("socket_parent_frame") == "humerus_offset"
    assert elbow.findtext("socket_child_frame") == "forearm_offset"
    assert [f.findtext("socket_parent") for f in elbow.iterfind("frames/PhysicalOffsetFrame")] == \
        ["/bodyset/humerus", "/bodyset/forearm"]
    assert [c.get("name") for c in elbow.iterfind("coordinates/Coordinate")] == ["elbow_flex"]
    assert model.findtext(".//ConditionalPathPoint/socket_coordinate") == \
        "/jointset/shoulder/shoulder_elev"
    assert model.find(".//MovingPathPoint/socket_y_coordinate").text == "/jointset/elbow/elbow_flex"
    assert model.find(".//Marker/socket_parent_frame").text == "/bodyset/humerus"
    assert model.findtext(".//CoordinateCouplerConstraint/isEnforced") == "true"
    assert [m.findtext("appliesForce") for m in model.iterfind("ForceSet/objects/*")] == ["true", "false"]
    # moved elements keep the line they had in the 3.x file
    assert {el.get("name"): el.sourceline for el in root.iter(*tags)} == lines


def test_missing_inertia_is_opensim_4s_default(tmp_path):
    old = ("<inertia_xx>0.006</inertia_xx>\n\t\t\t\t\t<inertia_yy>0.001</inertia_yy>\n\t\t\t\t\t"
           "<inertia_zz>0.006</inertia_zz>\n\t\t\t\t\t<inertia_xy>0</inertia_xy>\n\t\t\t\t\t"
           "<inertia_xz>0</inertia_xz>\n\t\t\t\t\t<inertia_yz>0</inertia_yz>\n")
    path, _ = edited(tmp_path, old, "<inertia_yy>0.002</inertia_yy>\n")
    model = carpus.compile(read_osim(path))
    forearm = model.segment("forearm")
    np.testing.assert_array_equal(model.segment_inertia[forearm], np.diag([1.0, 0.002, 1.0]))


# --- what cannot be upgraded ------------------------------------------------------------


def line_of(text: str, needle: str) -> int:
    return text[: text.index(needle)].count("\n") + 1


@pytest.mark.parametrize(
    ("old", "new", "needle", "message"),
    [
        ("<reverse>false</reverse>", "<reverse>true</reverse>", "<reverse>true",
         r"<reverse>: <reverse>true</reverse> on a joint whose rotations and translations both vary"),
        ("<reverse>false</reverse>" + END_PIN, "<reverse>maybe</reverse>" + END_PIN, "<reverse>maybe",
         r"<reverse>: <reverse> must be true or false; got 'maybe'"),
        ("<parent_body>humerus</parent_body>", "<parent_body>femur</parent_body>", "<parent_body>femur",
         r"<parent_body>: unknown body 'femur'"),
        ("<location_in_parent> 0.0061 -0.2904 -0.0123</location_in_parent>",
         "<location_in_parent> 0.0061 -0.2904</location_in_parent>", "<location_in_parent> 0.0061",
         r"<location_in_parent>: <location_in_parent> must hold 3 numbers; got 2"),
        ("<coordinate>shoulder_elev</coordinate>", "<coordinate>shoulder_elevation</coordinate>",
         "<coordinate>shoulder_elevation", r"<coordinate>: unknown coordinate 'shoulder_elevation'"),
        ("<body>forearm</body>\n\t\t\t\t\t\t\t\t\t<x_location>",
         "<body>hand</body>\n\t\t\t\t\t\t\t\t\t<x_location>", "<body>hand", r"<body>: unknown body 'hand'"),
        ("<defaults />", "<defaults>\n<Thelen2003Muscle name=\"default\"><max_contraction_velocity>5"
         "</max_contraction_velocity></Thelen2003Muscle></defaults>", "<Thelen2003Muscle name=\"default\"",
         r"<Thelen2003Muscle name='default'>: OpenSim 3 <defaults> change the default properties"),
        ("<Joint />", "<Joint>\n<connectors />\n</Joint>", "<connectors",
         r"<connectors>: <connectors> belongs to a pre-release OpenSim 4.0 layout \(Version=30000\)"),
        ('<OpenSimDocument Version="30000">', '<OpenSimDocument Version="20303">', "<OpenSimDocument",
         r"<OpenSimDocument>: document Version=20303: files older than OpenSim 3.0"),
        # errors of the 4.0 reader on upgraded elements still name the 3.x line
        ('<PinJoint name="elbow">', '<ConstantCurvatureJoint name="elbow">', '<ConstantCurvatureJoint name="elbow">',
         r"<ConstantCurvatureJoint name='elbow'>: unsupported joint type 'ConstantCurvatureJoint'"),
        ("<x> -1.6 -0.5 0 1 2 3.2</x>", "<x> -1.6 0.5 0 1 2 3.2</x>", "<x> -1.6 0.5",
         r"<SimmSpline>: SimmSpline: x must be strictly increasing"),
    ],
)
def test_what_cannot_be_upgraded_names_the_element_and_its_line(tmp_path, old, new, needle, message):
    path, text = edited(tmp_path, old, new)
    if "ConstantCurvatureJoint" in new:
        text = text.replace("</PinJoint>", "</ConstantCurvatureJoint>")
        path.write_text(text)
    expected_line = line_of(text, needle) - (1 if "SimmSpline" in message else 0)
    with pytest.raises(carpus.CarpusError) as info:
        read_osim(path)
    assert isinstance(info.value, carpus.FileFormatError)
    msg = str(info.value)
    assert re.search(message, msg), msg
    assert msg.startswith(f"{path}: line {expected_line}: "), msg
    assert main(["inspect", str(path)]) == 2


def test_reversed_joint_of_an_unsupported_type(tmp_path):
    text = V3.read_text().replace(ELBOW_REVERSE[0], ELBOW_REVERSE[1])
    text = text.replace('<PinJoint name="elbow">', '<EllipsoidJoint name="elbow">')
    text = text.replace("</PinJoint>", "</EllipsoidJoint>")
    path = tmp_path / "ball.osim"
    path.write_text(text)
    line = line_of(text, "<reverse>true")
    with pytest.raises(carpus.FileFormatError,
                       match=rf"line {line}: <reverse>: <reverse>true</reverse> on a EllipsoidJoint is not"):
        read_osim(path)


# --- agreement with OpenSim 4.6, which upgrades the 3.x files itself ------------------------


def local_copy(tmp_path: Path, source: Path) -> Path:
    path = tmp_path / source.name
    path.write_text(source.read_text())
    return path


def opensim_geometry(path: Path, model: carpus.Model, poses: np.ndarray):
    osim = pytest.importorskip("opensim")
    om = osim.Model(str(path))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    order = [model.muscle(ms.get(i).getName()) for i in range(ms.getSize())]
    # Every coordinate, coupled ones too, set to carpus's values: these satisfy OpenSim's
    # constraints exactly, so no assembly (whose 1e-9 accuracy would move them).
    every, _ = expand_coordinates(model, poses)
    lengths = np.empty((len(poses), len(order)))
    arms = np.empty((len(poses), len(order), model.n_dof))
    for k, q in enumerate(every):
        for name, v in zip(model.all_coordinate_names, q, strict=True):
            cs.get(name).setValue(state, float(v), False)
        om.realizePosition(state)
        assert np.max(np.abs(state.getQErr().to_numpy()), initial=0.0) < 1e-14
        for i in range(len(order)):
            mus = ms.get(i)
            lengths[k, i] = mus.getLength(state)
            arms[k, i] = [mus.computeMomentArm(state, cs.get(c)) for c in model.coordinate_names]
    return order, lengths, arms


def _sliding_truth(path: Path, slide: Path, model, poses, muscle: str, coordinate: str):
    """OpenSim's moment arm of ``muscle`` about ``coordinate`` with the sliding of its
    moving points as -dL/dq: the bodies' part (``computeMomentArm`` on a copy whose moving
    points follow ``<coordinate>__slide``) plus OpenSim's central difference over it."""
    osim = pytest.importorskip("opensim")
    from test_osim_mobl_moment_arms import _slide_model

    _slide_model(osim, path, slide, sockets=None)
    om = osim.Model(str(slide))
    state = om.initSystem()
    cs, mus = om.getCoordinateSet(), om.getMuscles().get(muscle)
    every, _ = expand_coordinates(model, poses)
    h = 1e-6
    out = np.empty(len(poses))
    for k, q in enumerate(every):
        values = dict(zip(model.all_coordinate_names, map(float, q), strict=True))
        values[f"{coordinate}__slide"] = values[coordinate]
        ls = []
        for dq in (h, -h, 0.0):
            for name, v in values.items():
                cs.get(name).setValue(state, v + (dq if name == f"{coordinate}__slide" else 0.0), False)
            om.realizePosition(state)
            ls.append(mus.getLength(state))
        out[k] = mus.computeMomentArm(state, cs.get(coordinate)) - (ls[0] - ls[1]) / (2 * h)
    return out


def mini_arm_poses() -> np.ndarray:
    # the conditional point switches at shoulder_elev -0.5 and 1.2; both wraps engage in parts
    se, ef = np.meshgrid(np.linspace(-1.2, 2.8, 9), np.linspace(0.1, 2.2, 8))
    return np.column_stack([se.ravel(), ef.ravel()])


def reversed_chain_poses(model: carpus.Model) -> np.ndarray:
    lo, hi = np.array(model.coordinate_range).T
    return np.random.default_rng(7).uniform(lo, hi, (20, model.n_dof))


CASES = ("mini_arm", "mini_arm_elbow_reversed", "reversed_chain")


def upgrade_errors(tmp_path: Path, case: str) -> dict[str, float]:
    """carpus against OpenSim 4.6 on one upgraded 3.x file (run from ``tmp_path``).

    Largest differences (m): ``length``; ``arms``, moment arms against ``computeMomentArm``
    except TRI's about elbow_flex; ``sliding`` (mini_arm cases), that one against
    OpenSim's own ``-dL/dq``: TRI's moving insertion slides beside the elbow cylinder,
    where carpus gives ``-dL/dq`` of the sliding with the wrap's response to it, which
    OpenSim's formula leaves out (off ``computeMomentArm`` by 7.5e-6 m, reversed elbow
    2.5e-3 m); the truth is a copy whose insertion follows a slide coordinate. ``reversed``
    (reversed cases): how far the lengths of the file read with the reversal undone are.
    """
    if case == "mini_arm_elbow_reversed":
        path, _ = edited(tmp_path, *ELBOW_REVERSE)
    else:
        path = local_copy(tmp_path, REVERSED if case == "reversed_chain" else V3)
    model = carpus.load_model(str(path))
    poses = reversed_chain_poses(model) if case == "reversed_chain" else mini_arm_poses()
    order, lengths, arms = opensim_geometry(path, model, poses)
    g = carpus.path_geometry(model, poses)
    out = {"length": float(np.max(np.abs(g.length[:, order] - lengths)))}
    got = g.moment_arms[:, order]
    if case != "reversed_chain":
        tri = [i for i, k in enumerate(order) if model.muscle_names[k] == "TRI"]
        j = model.coordinate("elbow_flex")
        truth = _sliding_truth(path, tmp_path / "slide.osim", model, poses, "TRI", "elbow_flex")
        out["sliding"] = float(np.max(np.abs(got[:, tri[0], j] - truth)))
        arms[:, tri[0], j] = got[:, tri[0], j]
    out["arms"] = float(np.max(np.abs(got - arms)))
    if case != "mini_arm":
        forward = tmp_path / "forward.osim"
        forward.write_text(path.read_text().replace("<reverse>true</reverse>", "<reverse>false</reverse>"))
        other = carpus.path_geometry(carpus.load_model(str(forward)), poses).length
        out["reversed"] = float(np.max(np.abs(other[:, order] - lengths)))
    return out


@pytest.mark.parametrize("case", CASES)
def test_lengths_and_moment_arms_match_opensim(tmp_path, monkeypatch, case):
    # OpenSim writes opensim.log in the working directory, and moves there to the model's
    # directory while it loads: keep both in tmp_path.
    monkeypatch.chdir(tmp_path)
    pytest.importorskip("opensim")
    err = upgrade_errors(tmp_path, case)
    # measured over the three cases: lengths 3.9e-16 m, moment arms 9.7e-16 m (rounding)
    assert err["length"] <= 5e-15, err
    assert err["arms"] <= 5e-15, err
    if case != "reversed_chain":  # TRI about elbow_flex against OpenSim's -dL/dq
        assert err["sliding"] <= 1e-9, err  # measured 1.9e-10 m (FD rounding of OpenSim)
    if case != "mini_arm":  # the reversal matters: read forward, the lengths are far off
        assert err["reversed"] > 1e-3


def test_hand_written_v4_twin_matches_opensim(tmp_path, monkeypatch):
    """The 4.0 reference file is itself what OpenSim 4.6 makes of the 3.x file."""
    monkeypatch.chdir(tmp_path)
    pytest.importorskip("opensim")
    model = carpus.load_model(str(V3))
    poses = mini_arm_poses()[::3]
    _, l3, a3 = opensim_geometry(local_copy(tmp_path, V3), model, poses)
    _, l4, a4 = opensim_geometry(local_copy(tmp_path, V4), model, poses)
    np.testing.assert_allclose(l4, l3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a4, a3, rtol=0, atol=1e-12)
