"""Subject scaling: exact properties, and agreement with OpenSim's Model::scale (ScaleTool)."""

from __future__ import annotations

import copy
import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import carpus
from carpus.errors import SpecError
from carpus.io.osim import OsimWarning, read_osim
from carpus.io.osim_write import OsimExportWarning, write_osim
from carpus.models import model_spec
from carpus.models.scaling import scale, scale_inertia

WRIST_FACTORS = {
    "ulna": 1.07, "radius": (0.9, 1.1, 1.05), "rotaxis": (1.05, 0.95, 1.0),
    "auxprrud": (1.2, 0.8, 1.0), "imagine": 0.93, "scaphoid": 1.3, "pisiform": (1.1, 0.9, 1.2),
    "trapezium": 0.8, "capitate": (1.1, 1.2, 0.9), "hamate": 1.2, "metacarpal2": 1.15,
    "thumb": (0.9, 1.0, 1.1),
}


def read(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        return read_osim(path)


def opensim_scaled(src: Path, dst: Path, factors: dict, preserve: bool, total_mass: float = -1.0) -> Path:
    """Scale ``src`` with OpenSim's Model::scale (what ScaleTool's ModelScaler calls) and print it."""
    osim = pytest.importorskip("opensim")
    model = osim.Model(str(src))
    state = model.initSystem()
    scales = osim.ScaleSet()
    for name, f in factors.items():
        s = osim.Scale()
        s.setName(name)
        s.setSegmentName(name)
        s.setScaleFactors(osim.Vec3(*np.broadcast_to(np.asarray(f, float), 3)))
        s.setApply(True)
        scales.cloneAndAppend(s)
    model.scale(state, scales, preserve, total_mass)
    model.printToXML(str(dst))
    return dst


def grid(model: carpus.Model) -> np.ndarray:
    fe, dev = np.meshgrid(np.deg2rad(np.arange(-70, 71, 5)), np.deg2rad(np.arange(-20, 21, 5)))
    q = np.tile(model.coordinate_default, (fe.size, 1))
    q[:, model.coordinate("flexion")] = fe.ravel()
    q[:, model.coordinate("deviation")] = dev.ravel()
    return q


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("preserve", [True, False])
def test_wrist_matches_opensim_scale_tool(opensim_dir, in_tmp, preserve):
    src = opensim_dir / "wrist.osim"
    theirs = carpus.compile(read(opensim_scaled(src, in_tmp / "scaled.osim", WRIST_FACTORS, preserve)))
    ours = carpus.compile(scale(read(src), WRIST_FACTORS, preserve_mass_distribution=preserve))
    generic = carpus.compile(read(src))
    q = grid(ours)
    g1, g2, g0 = (carpus.path_geometry(m, q) for m in (ours, theirs, generic))
    assert np.max(np.abs(g1.length - g0.length)) > 5e-3  # the factors do change the model
    # measured 0 (the same doubles); the bounds leave a platform a few ulps of 0.1-0.3 m
    assert np.max(np.abs(g1.length - g2.length)) <= 1e-15
    assert np.max(np.abs(g1.moment_arms - g2.moment_arms)) <= 1e-15
    np.testing.assert_allclose(ours.optimal_fiber_length, theirs.optimal_fiber_length, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ours.tendon_slack_length, theirs.tendon_slack_length, rtol=0, atol=1e-15)
    assert np.max(np.abs(ours.optimal_fiber_length - generic.optimal_fiber_length)) > 1e-4


@pytest.mark.parametrize("factors", [
    {"hand": 1.1, "forearm": 0.95},
    {"hand": (0.9, 1.2, 1.05), "forearm": (1.1, 0.95, 1.3)},
])
@pytest.mark.parametrize(("preserve", "total_mass"), [(True, -1.0), (False, -1.0), (False, 2.0)])
def test_mass_properties_and_cylinders_match_opensim(in_tmp, factors, preserve, total_mass):
    spec = dataclasses.replace(model_spec("monsabert2018"), passive_moments=[])
    with pytest.warns(OsimExportWarning):
        write_osim(spec, in_tmp / "m.osim")
    root = etree.parse(str(opensim_scaled(in_tmp / "m.osim", in_tmp / "ms.osim", factors, preserve,
                                          total_mass))).getroot()
    ours = scale(spec, factors, preserve_mass_distribution=preserve,
                 total_mass=None if total_mass < 0 else total_mass)
    hand = next(s for s in ours.segments if s.name == "hand")
    body = root.find(".//BodySet/objects/Body[@name='hand']")
    i = np.array(hand.inertia)

    def numbers(el, tag):
        return np.array(el.findtext(tag).split(), float)

    assert float(body.findtext("mass")) == pytest.approx(hand.mass, rel=1e-12)
    np.testing.assert_allclose(numbers(body, "mass_center"), hand.com, rtol=0, atol=1e-15)
    np.testing.assert_allclose(numbers(body, "inertia"),
                               [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]], rtol=1e-12, atol=1e-18)
    for c in ours.wrap_cylinders:
        el = root.find(f".//WrapCylinder[@name='{c.name}']")
        assert float(el.findtext("radius")) == pytest.approx(c.radius, rel=1e-12)
        np.testing.assert_allclose(numbers(el, "translation"), c.point, rtol=0, atol=1e-15)
    for k in ours.markers:
        el = root.find(f".//Marker[@name='{k.name}']")
        np.testing.assert_allclose(numbers(el, "location"), k.position, rtol=0, atol=1e-15)


def test_uniform_scaling_scales_every_length():
    spec = model_spec("monsabert2018")
    k = 1.08
    scaled = carpus.compile(scale(spec, {s.name: k for s in spec.segments}))
    base = carpus.compile(spec)
    q = grid(base)
    g0, g1 = carpus.path_geometry(base, q), carpus.path_geometry(scaled, q)
    np.testing.assert_allclose(g1.length, k * g0.length, rtol=1e-12)
    np.testing.assert_allclose(g1.moment_arms, k * g0.moment_arms, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(scaled.optimal_fiber_length, k * base.optimal_fiber_length, rtol=1e-12)
    np.testing.assert_allclose(scaled.tendon_slack_length, k * base.tendon_slack_length, rtol=1e-12)
    np.testing.assert_allclose(scaled.segment_mass, k**3 * base.segment_mass, rtol=1e-12)
    np.testing.assert_allclose(scaled.segment_inertia, k**5 * base.segment_inertia, rtol=1e-12, atol=1e-18)


def test_fibre_and_tendon_keep_their_ratio_to_the_default_length():
    spec = model_spec("monsabert2018")
    scaled = scale(spec, {"hand": (0.9, 1.15, 1.0), "forearm": 1.04})
    m0, m1 = carpus.compile(spec), carpus.compile(scaled)
    l0 = carpus.length(m0, m0.coordinate_default)
    l1 = carpus.length(m1, m1.coordinate_default)
    np.testing.assert_allclose(m1.optimal_fiber_length / l1, m0.optimal_fiber_length / l0, rtol=1e-12)
    np.testing.assert_allclose(m1.tendon_slack_length / l1, m0.tendon_slack_length / l0, rtol=1e-12)


def test_scaling_does_not_touch_its_input():
    spec = model_spec("monsabert2018")
    before = copy.deepcopy(spec)
    scale(spec, {"hand": 1.2})
    assert carpus.length(carpus.compile(spec), np.zeros(2)).tolist() == \
        carpus.length(carpus.compile(before), np.zeros(2)).tolist()
    assert spec.segments[1].mass == before.segments[1].mass


def test_cylinder_inertia_rule_by_hand():
    # A solid cylinder along y (m=2, r=0.02, L=0.3) scaled (1.5, 2, 0.5): exact cylinder formulas.
    m, r, length = 2.0, 0.02, 0.3
    i = np.diag([m * length**2 / 12 + m * r**2 / 4, m * r**2 / 2, m * length**2 / 12 + m * r**2 / 4])
    s = np.array([1.5, 2.0, 0.5])
    m2, i2 = scale_inertia(m, i, s, scale_mass=False)
    r2, l2 = r**2 * 1.5 * 0.5, length * 2.0
    expected = np.diag([m * l2**2 / 12 + m * r2 / 4, m * r2 / 2, m * l2**2 / 12 + m * r2 / 4])
    assert m2 == m
    np.testing.assert_allclose(i2, expected, rtol=1e-12)
    assert np.all(scale_inertia(0.0, i, s, scale_mass=True)[1] == 0.0)


@pytest.mark.parametrize(("factors", "message"), [
    ({"femur": 1.1}, r"unknown segment 'femur'; segments: forearm, hand"),
    ({"hand": 0.0}, r"segment 'hand' must be finite and > 0; got 0.0"),
    ({"hand": -1.0}, r"segment 'hand' must be finite and > 0"),
    ({"hand": (1.0, -0.5, 1.0)}, r"segment 'hand' must be finite and > 0"),
    ({"hand": (1.0, 1.0)}, r"segment 'hand' must be one number or three"),
    ({"hand": float("nan")}, r"segment 'hand' must be finite"),
    ({"hand": "big"}, r"segment 'hand' must be numeric"),
])
def test_bad_factors_are_spec_errors_naming_them(factors, message):
    with pytest.raises(SpecError, match=message):
        scale(model_spec("monsabert2018"), factors)


def test_bad_total_mass():
    with pytest.raises(SpecError, match="total_mass must be finite and > 0"):
        scale(model_spec("monsabert2018"), {"hand": 1.1}, total_mass=0.0)


def test_opensim_wrap_objects_scale_as_in_opensim(opensim_dir, in_tmp):
    """arm26's cylinders and ellipsoids (on rotated frames) against OpenSim's Model::scale."""
    src = opensim_dir / "arm26.osim"
    factors = {"r_humerus": (1.1, 0.9, 1.2), "r_ulna_radius_hand": (0.95, 1.15, 1.05)}
    theirs = carpus.compile(read(opensim_scaled(src, in_tmp / "arm26_scaled.osim", factors, False)))
    ours = carpus.compile(scale(read(src), factors))
    generic = carpus.compile(read(src))
    lo, hi = ours.coordinate_range[:, 0], ours.coordinate_range[:, 1]
    a, b = np.meshgrid(np.linspace(lo[0], hi[0], 7), np.linspace(lo[1], hi[1], 7), indexing="ij")
    q = np.stack([a.ravel(), b.ravel()], axis=-1)
    g1, g2, g0 = (carpus.path_geometry(m, q) for m in (ours, theirs, generic))
    assert np.max(np.abs(g1.length - g0.length)) > 5e-3
    assert np.max(np.abs(g1.length - g2.length)) <= 1e-12
    assert np.max(np.abs(g1.moment_arms - g2.moment_arms)) <= 1e-12
    np.testing.assert_allclose(ours.optimal_fiber_length, theirs.optimal_fiber_length, rtol=0, atol=1e-12)


def test_moving_points_scale_as_in_opensim(in_tmp):
    src = Path(__file__).parents[1] / "io" / "fixtures" / "moving_point.osim"
    spec = read(src)
    factors = {s.name: (1.1, 0.85, 1.2) for s in spec.segments if s.parent is not None}
    theirs = carpus.compile(read(opensim_scaled(src, in_tmp / "moving_scaled.osim", factors, False)))
    ours = carpus.compile(scale(spec, factors))
    rng = np.random.default_rng(2)
    lo, hi = ours.coordinate_range[:, 0], ours.coordinate_range[:, 1]
    q = lo + (hi - lo) * rng.random((25, len(ours.coordinate_names)))
    g1, g2 = carpus.path_geometry(ours, q), carpus.path_geometry(theirs, q)
    assert np.max(np.abs(g1.length - g2.length)) <= 1e-12
    assert np.max(np.abs(g1.moment_arms - g2.moment_arms)) <= 1e-12
