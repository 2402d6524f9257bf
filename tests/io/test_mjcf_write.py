"""carpus models written as MuJoCo MJCF: MuJoCo's tendon lengths and moment arms are carpus's.

MuJoCo is an independent implementation of the same geometry (kinematic tree, sites,
geodesic wrapping of an infinite cylinder on the side of a ``sidesite``), so agreement to
rounding checks carpus's kinematics and exact cylinder wrap.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import carpus
from carpus.errors import SpecError
from carpus.geometry import functions as fn
from carpus.io.mjcf_write import mjcf_document, mujoco_path_geometry, write_mjcf
from carpus.models import model_spec
from carpus.models.variants import with_cylinders
from carpus.spec import CouplerSpec, PathCondition


def one_cylinder(suffix: str | None):
    """monsabert2018 with one of its two cylinders per muscle (None: no wraps)."""
    return with_cylinders(model_spec("monsabert2018"), suffix)


def mujoco_geometry(xml: bytes, model: carpus.Model, poses: np.ndarray):
    pytest.importorskip("mujoco")
    return mujoco_path_geometry(xml, model, poses)


@pytest.mark.parametrize("suffix", [None, "_flex", "_ext"])
def test_mujoco_agrees_with_carpus(suffix):
    spec = one_cylinder(suffix)
    model = carpus.compile(spec)
    # the paper's range (FE -70..70, RUD -20..20 deg); beyond |FE| = 70 deg, where a tendon
    # turns most of the way round a 1.5-mm C_ext cylinder, MuJoCo takes the other arc
    rng = np.random.default_rng(1)
    lo, hi = np.deg2rad([-70.0, -20.0]), np.deg2rad([70.0, 20.0])
    poses = lo + (hi - lo) * rng.random((300, model.n_dof))
    lengths, arms = mujoco_geometry(mjcf_document(spec), model, poses)
    g = carpus.path_geometry(model, poses)
    if suffix is not None:  # the cylinders are really in use
        bare = carpus.path_geometry(carpus.compile(one_cylinder(None)), poses)
        assert np.max(np.abs(bare.length - g.length)) > 1e-3
    # measured 2.5e-16 m at most (rounding)
    assert np.max(np.abs(g.length - lengths)) <= 2e-15
    assert np.max(np.abs(g.moment_arms - arms)) <= 2e-15


def test_write_mjcf_is_atomic_and_loads(tmp_path):
    mujoco = pytest.importorskip("mujoco")
    path = write_mjcf(one_cylinder("_flex"), tmp_path / "wrist.xml")
    mm = mujoco.MjModel.from_xml_path(str(path))
    assert mm.ntendon == 7 and mm.njnt == 2
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(("edit", "message"), [
    (lambda s: s, "2 candidate cylinders"),
    (lambda s: dataclasses.replace(one_cylinder(None), passive_moments=[], couplers=[
        CouplerSpec("deviation", "flexion", fn.Linear(slope=0.5))]), "couplers"),
    (lambda s: dataclasses.replace(one_cylinder(None), muscles=[dataclasses.replace(
        s.muscles[1], path=dataclasses.replace(s.muscles[1].path, wraps=[], points=[
            s.muscles[1].path.points[0],
            dataclasses.replace(s.muscles[1].path.points[1], condition=PathCondition("flexion", (0.0, 1.0))),
            *s.muscles[1].path.points[2:]]))]), "conditional and moving points"),
    (lambda s: model_spec("yao2012"), "surrogate"),
])
def test_what_mjcf_cannot_say_is_a_spec_error(tmp_path, edit, message):
    with pytest.raises(SpecError, match=message):
        write_mjcf(edit(model_spec("monsabert2018")), tmp_path / "x.xml")
    assert not (tmp_path / "x.xml").exists()


def chain_spec():
    """Rotated and offset bodies (one by a half turn about an oblique axis), two hinges in one
    body, a slide, and muscles over 1, 2 and 3 bodies (a one-joint tendon: sparse Jacobian)."""
    from carpus.spec import (CoordinateSpec, ModelSpec, MuscleSpec, PathPointSpec, PointPathSpec,
                             SegmentSpec)
    from carpus.spec import HingeSpec

    half_turn = ((0.0, -1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, -1.0))
    c, s = np.cos(0.5), np.sin(0.5)
    tilt = ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
    inertia = ((0.002, 0.0, 0.0), (0.0, 0.001, 0.0), (0.0, 0.0, 0.002))
    segments = [
        SegmentSpec("ground"),
        SegmentSpec("upper", "ground", [HingeSpec("a", (0.3, 0.2, 0.9), (0.01, 0.02, 0.0))],
                    offset=(0.0, -0.1, 0.02), rotation=half_turn, mass=1.0, inertia=inertia),
        SegmentSpec("lower", "upper", [HingeSpec("b", (1.0, 0.0, 0.0), (0.0, -0.2, 0.0)),
                                       HingeSpec("c", (0.0, 0.6, 0.8), (0.01, -0.2, 0.01))],
                    offset=(0.0, -0.25, 0.0), rotation=tilt, mass=0.5, inertia=inertia),
        SegmentSpec("slider", "lower", [HingeSpec("s", (0.0, 1.0, 0.0), kind="translation")],
                    offset=(0.02, -0.1, 0.0), mass=0.2, inertia=inertia),
    ]
    coords = [CoordinateSpec("a", (-1.0, 1.0)), CoordinateSpec("b", (-1.0, 1.0)),
              CoordinateSpec("c", (-1.0, 1.0)), CoordinateSpec("s", (-0.05, 0.05), kind="translational")]

    def muscle(name, points):
        return MuscleSpec(name=name, path=PointPathSpec([PathPointSpec(seg, p) for seg, p in points]),
                          max_isometric_force=100.0, optimal_fiber_length=0.1, tendon_slack_length=0.2)

    muscles = [
        muscle("one", [("ground", (0.05, 0.0, 0.0)), ("upper", (0.02, -0.05, 0.01))]),
        muscle("two", [("ground", (0.0, 0.05, 0.03)), ("upper", (0.03, -0.1, 0.0)),
                       ("lower", (0.01, -0.05, 0.02))]),
        muscle("three", [("upper", (-0.02, -0.02, 0.0)), ("lower", (0.02, -0.1, -0.01)),
                         ("slider", (0.0, -0.03, 0.01))]),
    ]
    return ModelSpec(name="chain", coordinates=coords, segments=segments, muscles=muscles)


def test_mujoco_agrees_on_a_rotated_chain_with_two_hinges_in_a_body_and_a_slide():
    spec = chain_spec()
    model = carpus.compile(spec)
    rng = np.random.default_rng(3)
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    poses = lo + (hi - lo) * rng.random((200, model.n_dof))
    lengths, arms = mujoco_geometry(mjcf_document(spec), model, poses)
    g = carpus.path_geometry(model, poses)
    assert np.ptp(g.length, axis=0).min() > 1e-3
    assert np.max(np.abs(g.length - lengths)) <= 1e-12
    assert np.max(np.abs(g.moment_arms - arms)) <= 1e-12
