"""compile(): validation errors name the item; the model is frozen and indexed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import two_link_spec

import carpus
from carpus.spec import HingeSpec, WrapSpec


def test_compiled_arrays_are_read_only_and_names_map_to_indices(monsabert):
    assert monsabert.muscle_names == ("FCU", "FCR", "PL", "ECU", "ECRL", "ECRB", "APL")
    assert monsabert.coordinate_names == ("flexion", "deviation")
    assert monsabert.muscle_index["ECU"] == 3 and monsabert.segment_index["hand"] == 1
    with pytest.raises(ValueError):
        monsabert.max_isometric_force[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        monsabert.name = "x"  # type: ignore[misc]
    with pytest.raises(TypeError):
        monsabert.muscle_index["new"] = 7  # type: ignore[index]


def test_replace_gives_an_edited_copy(monsabert):
    stronger = dataclasses.replace(monsabert, max_isometric_force=monsabert.max_isometric_force * 2)
    assert stronger.max_isometric_force[0] == 2 * monsabert.max_isometric_force[0]
    np.testing.assert_array_equal(carpus.length(stronger, np.zeros(2)), carpus.length(monsabert, np.zeros(2)))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda s: setattr(s.muscles[0].path.points[0], "segment", "femur"), r"muscle 'straight' point 0: unknown segment 'femur'"),
        (lambda s: s.segments[1].hinges.__setitem__(0, HingeSpec("flexion", (0, 0, 0))), r"segment 'carpus' hinge axis \(flexion\) has zero length"),
        (lambda s: setattr(s.muscles[1], "max_isometric_force", -5.0), r"muscle 'conditional' max_isometric_force must be finite and > 0; got -5.0"),
        (lambda s: setattr(s.muscles[1], "tendon_slack_length", -0.1), r"muscle 'conditional' tendon_slack_length"),
        (lambda s: setattr(s.muscles[0].path, "points", s.muscles[0].path.points[:1]), r"muscle 'straight': a path needs at least 2 points; got 1"),
        (lambda s: s.muscles[2].path.wraps.__setitem__(0, WrapSpec(0, ["nope"])), r"muscle 'wrapped': unknown wrap cylinder 'nope'"),
        (lambda s: setattr(s.segments[1], "parent", "ghost"), r"segment 'carpus': unknown parent segment 'ghost'"),
        (lambda s: setattr(s.segments[0], "parent", "hand"), r"segments form a loop"),
        (lambda s: setattr(s.segments[1].hinges[0], "coordinate", "twist"), r"hinge uses unknown coordinate 'twist'"),
        (lambda s: setattr(s.wrap_cylinders[0], "radius", 0.0), r"wrap cylinder 'carpal': radius must be > 0"),
        (lambda s: setattr(s.muscles[3], "name", "straight"), r"duplicate muscle name 'straight'"),
        (lambda s: setattr(s.segments[2], "mass", -1.0), r"segment 'hand': mass must be >= 0"),
    ],
)
def test_validation_errors_name_the_item(edit, message):
    spec = two_link_spec()
    edit(spec)
    with pytest.raises(carpus.SpecError, match=message):
        carpus.compile(spec)


def test_unknown_names_list_the_valid_ones(monsabert):
    with pytest.raises(carpus.UnknownNameError, match=r"unknown model 'nosuch'; available: monsabert2018"):
        carpus.load_model("nosuch")
    with pytest.raises(carpus.UnknownNameError, match=r"available: deviation, flexion"):
        monsabert.coordinate("pro_sup")
    with pytest.raises(carpus.UnknownNameError, match=r"unknown muscle 'XYZ'"):
        monsabert.muscle("XYZ")


def test_state_is_frozen(monsabert):
    state = carpus.default_state(monsabert)
    assert state.q.shape == (2,) and not state.q.flags.writeable
    with pytest.raises(carpus.SpecError):
        carpus.State(q=np.zeros(2), qdot=np.zeros(3))


# --- no garbage models (issue 17 item 3) -------------------------------------------------
def _set_point(s, k, **kw):
    for key, v in kw.items():
        setattr(s.muscles[0].path.points[k], key, v)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda s: setattr(s.coordinates[0], "default", float("nan")),
         r"not finite: coordinates\['flexion'\]\.default = nan"),
        (lambda s: setattr(s.segments[1].hinges[0], "ratio", float("inf")),
         r"not finite: segments\['carpus'\]\.hinges\[0\]\.ratio = inf"),
        (lambda s: _set_point(s, 1, position=(0.0, float("nan"), 0.0)),
         r"not finite: muscles\['straight'\]\.path\.points\[1\]\.position\[1\] = nan"),
        (lambda s: setattr(s.segments[2], "com", (0.0, 0.0, float("-inf"))),
         r"not finite: segments\['hand'\]\.com\[2\] = -inf"),
        (lambda s: setattr(s.wrap_cylinders[0], "point", (float("nan"), 0.0, 0.0)),
         r"not finite: wrap_cylinders\['carpal'\]\.point\[0\] = nan"),
        (lambda s: setattr(s.segments[2], "inertia", ((1e-3, 2e-3, 0), (2e-3, 1e-3, 0), (0, 0, 1e-3))),
         r"segment 'hand': inertia has a negative principal moment -0\.001"),
        (lambda s: setattr(s.segments[2], "inertia", ((1e-3, 1e-4, 0), (0, 1e-3, 0), (0, 0, 1e-3))),
         r"segment 'hand': inertia must be symmetric"),
        (lambda s: setattr(s.segments[2], "inertia", ((-1e-3, 0, 0), (0, 1e-3, 0), (0, 0, 1e-3))),
         r"segment 'hand': inertia has a negative principal moment"),
        (lambda s: _set_point(s, 1, name="p0") or _set_point(s, 0, name="p0"),
         r"muscle 'straight': duplicate path point name 'p0'"),
        (lambda s: setattr(s.markers[0] if s.markers else s, "name", s.markers[-1].name)
         if len(s.markers) > 1 else s.coordinates.append(dataclasses.replace(s.coordinates[0])),
         r"duplicate (marker|coordinate) name"),
    ],
)
def test_compile_refuses_garbage(edit, message):
    spec = two_link_spec()
    edit(spec)
    with pytest.raises(carpus.SpecError, match=message):
        carpus.compile(spec)


def test_compile_refuses_a_path_of_zero_length_and_keeps_a_zero_piece():
    from carpus.spec import PathPointSpec

    spec = two_link_spec()
    pts = spec.muscles[0].path.points
    pts.insert(1, PathPointSpec(pts[0].segment, pts[0].position, "twin"))  # a zero piece: kept
    model = carpus.compile(spec)
    q = np.full((4, model.n_dof), 0.2)
    ref = carpus.compile(two_link_spec())
    np.testing.assert_array_equal(carpus.length(model, q), carpus.length(ref, q))
    np.testing.assert_array_equal(carpus.moment_arms(model, q), carpus.moment_arms(ref, q))
    spec.muscles[0].path.points = [PathPointSpec("hand", (0.01, 0.0, 0.0), "a"),
                                   PathPointSpec("hand", (0.01, 0.0, 0.0), "b")]
    with pytest.raises(carpus.SpecError, match=r"muscle 'straight': the path has zero length "
                                               r"at every pose: points 0 \(a\), 1 \(b\)"):
        carpus.compile(spec)


def test_duplicate_opensim_wrap_objects_are_refused():
    from carpus.spec import OsimWrapSphereSpec

    spec = two_link_spec()
    spec.osim_wrap_objects = [OsimWrapSphereSpec("S", "hand", 0.01), OsimWrapSphereSpec("S", "hand", 0.02)]
    with pytest.raises(carpus.SpecError, match=r"duplicate OpenSim wrap object name 'S'"):
        carpus.compile(spec)


def test_a_one_axis_rotor_inertia_still_compiles():
    """yao2012's decoupled skeleton: inertia about one axis only (the triangle inequality
    is the .osim reader's check, not compile's)."""
    from carpus.models.yao2012 import Yao2012Parameters, yao2012_spec

    carpus.compile(yao2012_spec(Yao2012Parameters(), skeleton="decoupled"))


def _rot(axis, angle):
    """Rotation matrix about ``axis`` (Rodrigues)."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


def _framed_spec():
    """two_link with a tilted welded base, a named frame on it and two postures."""
    from carpus.spec import FrameSpec, PostureSpec, SegmentSpec

    spec = two_link_spec()
    spec.segments[0].parent = "base"
    spec.segments.insert(0, SegmentSpec("base", None, rotation=tuple(map(tuple, _rot((1, 2, 3), 0.7)))))
    axes = _rot((0, 1, 1), -0.4).T  # rows: the frame's axes in the forearm frame
    spec.frames = [FrameSpec("tilted", "forearm", axes=tuple(map(tuple, axes)), origin=(0.01, 0.0, 0.0)),
                   FrameSpec("on_hand", "hand")]
    spec.postures = [PostureSpec("down", (0.0, 0.0, 2.0), "tilted"), PostureSpec("world", (0.0, -1.0, 0.0))]
    spec.gravity = (0.0, -9.81, 0.0)
    spec.gravity_posture = "world"
    return spec, axes


def test_frames_and_postures_are_compiled_into_the_model():
    spec, axes = _framed_spec()
    model = carpus.compile(spec)
    assert model.frame_names == ("tilted", "on_hand") and model.posture_names == ("down", "world")
    np.testing.assert_array_equal(model.frame_axes[model.frame("tilted")], axes)
    assert model.frame_segment[0] == model.segment("forearm")
    for name in ("frame_axes", "frame_origin", "frame_segment", "posture_direction"):
        assert not getattr(model, name).flags.writeable
    # independent: the forearm's world rotation from the kinematics at the reference pose
    rot = carpus.kinematics(model, np.zeros(model.n_dof)).rotation[model.segment("forearm")]
    expected = rot @ axes.T @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(model.posture_direction[0], expected, atol=1e-15)
    np.testing.assert_allclose(carpus.gravity_vector(model, "down"), 9.81 * expected, atol=1e-14)
    np.testing.assert_array_equal(carpus.gravity_vector(model, "world"), model.gravity)
    # the compatibility rule: "palm-down", where the model names none, is model.gravity
    np.testing.assert_array_equal(carpus.gravity_vector(model, "palm-down"), model.gravity)
    with pytest.raises(carpus.SpecError, match=r"unknown posture 'up' for model 'two_link'; its "
                       r"postures: down, world, palm-down \(model.gravity\), or give"):
        carpus.gravity_vector(model, "up")


@pytest.mark.parametrize(("edit", "message"), [
    (lambda s: setattr(s.frames[0], "segment", "femur"), r"unknown segment of frame 'tilted' 'femur'"),
    (lambda s: setattr(s.frames[0], "axes", ((1, 0, 0), (0, 1, 0), (0, 0, -1))), r"frame 'tilted': axes must"),
    (lambda s: setattr(s.frames[1], "name", "tilted"), r"duplicate frame name 'tilted'"),
    (lambda s: setattr(s.postures[0], "frame", "nowhere"),
     r"unknown frame of posture 'down' 'nowhere'; available: on_hand, tilted"),
    (lambda s: setattr(s.postures[0], "frame", "on_hand"),
     r"posture 'down': frame 'on_hand' moves with the coordinates"),
    (lambda s: setattr(s.postures[0], "direction", (0.0, 0.0, 0.0)), r"posture 'down': direction has zero"),
    (lambda s: setattr(s, "gravity_posture", "up"), r"unknown gravity_posture 'up'; available: down, world"),
    (lambda s: setattr(s, "gravity_posture", "down"), r"does not point along posture 'down'"),
    (lambda s: setattr(s.frames[0], "origin", (0.0, np.nan, 0.0)),
     r"a parameter is not finite: frames\['tilted'\].origin\[1\]"),
])
def test_bad_frames_and_postures_name_the_item(edit, message):
    spec, _ = _framed_spec()
    edit(spec)
    with pytest.raises(carpus.CarpusError, match=message):
        carpus.compile(spec)


def test_the_built_in_models_carry_their_frames_and_postures(monsabert):
    assert monsabert.frame_names == ("radius",) and monsabert.posture_names == ("palm-down", "thumb-up")
    assert monsabert.gravity_posture == "palm-down"
    x_r, _, z_r = monsabert.frame_axes[monsabert.frame("radius")]
    np.testing.assert_array_equal(monsabert.posture_direction, [x_r, z_r])
    yao = carpus.load_model("yao2012")
    assert yao.posture_names == ("thumb-up",) and yao.frame_names == ()
    np.testing.assert_array_equal(carpus.gravity_vector(yao, "thumb-up"), yao.gravity)
    with pytest.raises(carpus.SpecError, match="model 'yao2012' has no named frames"):
        yao.frame("radius")


def test_compile_is_its_own_module():
    import carpus.model
    from carpus.compiler import compile as compiler_compile

    assert compiler_compile is carpus.compile
    assert not hasattr(carpus.model, "compile")  # the layer below does not re-export it
