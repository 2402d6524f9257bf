"""Writing OpenSim models: round trips through read_osim, and agreement inside OpenSim."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

import carpus
from carpus.errors import CarpusError, SpecError
from carpus.geometry import functions as fn
from carpus.io.osim import OsimWarning, read_osim
from carpus.io.osim_write import OsimExportWarning, write_osim, xyz_angles
from carpus.models import model_spec
from carpus.models.variants import with_cylinders
from carpus.spec import (
    CoordinateSpec,
    CouplerSpec,
    HingeSpec,
    MarkerSpec,
    ModelSpec,
    MuscleSpec,
    PathCondition,
    PathPointSpec,
    PointPathSpec,
    SegmentSpec,
)


def without_wraps(spec: ModelSpec) -> ModelSpec:
    return with_cylinders(spec, None)


def write(spec: ModelSpec, path: Path) -> Path:
    """write_osim, with its departure warnings recorded (they are asserted elsewhere)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimExportWarning)
        return write_osim(spec, path)


def read(path: Path) -> ModelSpec:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        return read_osim(path)


def opensim_geometry(path: Path, model: carpus.Model, poses: np.ndarray, coords: list[str]):
    """OpenSim lengths (n_pose, n_mus) and moment arms (n_pose, n_mus, len(coords)), carpus order."""
    osim = pytest.importorskip("opensim")
    om = osim.Model(str(path))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    order = [model.muscle(ms.get(i).getName()) for i in range(ms.getSize())]
    lengths = np.empty((len(poses), model.n_muscles))
    arms = np.empty((len(poses), model.n_muscles, len(coords)))
    for k, q in enumerate(poses):
        for name, v in zip(model.coordinate_names, q, strict=True):
            if not cs.get(name).getLocked(state):
                cs.get(name).setValue(state, float(v), False)
        om.assemble(state)
        om.realizePosition(state)
        for i, m in enumerate(order):
            mus = ms.get(i)
            lengths[k, m] = mus.getLength(state)
            arms[k, m] = [mus.computeMomentArm(state, cs.get(c)) for c in coords]
    return lengths, arms


def wrist_grid(model: carpus.Model, step: float = 5.0) -> np.ndarray:
    fe, dev = np.meshgrid(np.deg2rad(np.arange(-70, 71, step)), np.deg2rad(np.arange(-20, 21, step)))
    poses = np.tile(model.coordinate_default, (fe.size, 1))
    poses[:, model.coordinate("flexion")] = fe.ravel()
    poses[:, model.coordinate("deviation")] = dev.ravel()
    return poses


def gap(model: carpus.Model, poses: np.ndarray, lengths, arms, coords: list[str]) -> tuple[float, float]:
    g = carpus.path_geometry(model, poses)
    cols = [model.coordinate(c) for c in coords]
    return (float(np.max(np.abs(g.length - lengths))),
            float(np.max(np.abs(g.moment_arms[..., cols] - arms))))


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # OpenSim writes opensim.log into the working folder
    return tmp_path


# --- a synthetic model exercising every joint mapping ------------------------------


def chain_spec() -> ModelSpec:
    """Oblique axes, a slider, hinges at different points, a coordinate reused across
    joints, a spline-driven hinge, a coupler, a weld, an unused coordinate, a
    conditional point and markers."""
    rz = np.array([[np.cos(0.3), -np.sin(0.3), 0.0], [np.sin(0.3), np.cos(0.3), 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(-0.4), -np.sin(-0.4)], [0.0, np.sin(-0.4), np.cos(-0.4)]])
    rot = tuple(map(tuple, rz @ rx))
    spline = fn.SimmSpline(x=(-1.0, -0.2, 0.4, 1.2), y=(-0.3, -0.05, 0.1, 0.45))
    coords = [
        CoordinateSpec("slide", (-0.02, 0.02), 0.0),
        CoordinateSpec("q1", (-1.2, 1.2), 0.1),
        CoordinateSpec("q2", (-1.0, 1.0), 0.0),
        CoordinateSpec("dep", (-1.0, 1.0), 0.0),
        CoordinateSpec("spare", (-1.0, 1.0), 0.0),
    ]
    segments = [
        SegmentSpec("ground"),
        SegmentSpec("a", "ground", hinges=[
            HingeSpec("slide", (1.0, 0.2, 0.0), kind="translation"),
            HingeSpec("q1", (0.0, 0.0, 1.0), (0.01, 0.0, 0.0)),
            HingeSpec("q2", (1.0, 1.0, 0.0), (0.01, 0.0, 0.0)),
            HingeSpec("q1", (0.0, 1.0, 0.3), (0.0, 0.02, 0.01), function=spline),
        ], offset=(0.0, -0.1, 0.01), rotation=rot, mass=1.2, com=(0.0, -0.05, 0.0),
            inertia=((0.01, 0.001, 0.0), (0.001, 0.004, 0.0), (0.0, 0.0, 0.012))),
        SegmentSpec("b", "a", hinges=[
            HingeSpec("q2", (0.0, 0.0, 1.0), (0.0, -0.2, 0.0), ratio=0.5),
            HingeSpec("dep", (1.0, 0.0, 0.0), (0.0, -0.2, 0.0)),
        ], offset=(0.005, -0.21, 0.0)),
        SegmentSpec("c", "b", offset=(0.0, -0.05, 0.01), rotation=rot),
    ]
    muscles = [
        MuscleSpec("M1", PointPathSpec([
            PathPointSpec("ground", (0.02, 0.05, 0.01)),
            PathPointSpec("a", (0.015, -0.08, 0.01), "via"),
            PathPointSpec("b", (0.01, -0.03, 0.012), "cond", PathCondition("q2", (-0.2, 0.5))),
            PathPointSpec("c", (0.0, -0.04, 0.015)),
        ]), 100.0, 0.08, 0.2, curve_family="Millard2012EquilibriumMuscle"),
        MuscleSpec("M2", PointPathSpec([
            PathPointSpec("ground", (-0.02, 0.03, -0.01)),
            PathPointSpec("b", (-0.012, -0.02, -0.01)),
        ]), 50.0, 0.05, 0.15, curve_family="DeGrooteFregly2016Muscle"),
        MuscleSpec("M3", PointPathSpec([
            PathPointSpec("a", (0.0, -0.02, 0.02)),
            PathPointSpec("c", (0.01, -0.01, 0.02)),
        ]), 80.0, 0.06, 0.1, min_activation=0.02),
    ]
    return ModelSpec("chain", coords, segments, muscles,
                     markers=[MarkerSpec("tip", "c", (0.0, -0.06, 0.0))],
                     couplers=[CouplerSpec("dep", "q1", fn.Linear(slope=0.3, intercept=0.05))])


def random_poses(model: carpus.Model, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    q = rng.uniform(lo, hi, (n, model.n_dof))
    q[:, model.coordinate("q2")] = np.where(  # keep away from the conditional point's switches
        np.min(np.abs(q[:, [model.coordinate("q2")]] - [-0.2, 0.5]), axis=1) < 1e-3, 0.0,
        q[:, model.coordinate("q2")])
    return q


def test_xyz_angles_invert_the_readers_rotation():
    from carpus.io.osim import _Reader

    rng = np.random.default_rng(1)
    for angles in [*rng.uniform(-3, 3, (20, 3)), (0.3, np.pi / 2, -0.2), (0.1, -np.pi / 2, 0.4)]:
        r = _Reader.rotation(np.asarray(angles))
        np.testing.assert_allclose(_Reader.rotation(xyz_angles(r)), r, atol=1e-12)


def test_chain_round_trips_through_read_osim(tmp_path):
    spec = chain_spec()
    with pytest.warns(OsimExportWarning, match="'spare' drives no hinge"):
        write_osim(spec, tmp_path / "chain.osim")
    back = read_osim(tmp_path / "chain.osim")
    m1, m2 = carpus.compile(spec), carpus.compile(back)
    assert m2.coordinate_names == m1.coordinate_names  # proxies are coupled, not exposed
    assert m2.coordinate_default.tolist() == m1.coordinate_default.tolist()
    q = random_poses(m1, 200)
    g1, g2 = carpus.path_geometry(m1, q), carpus.path_geometry(m2, q)
    np.testing.assert_allclose(g2.length, g1.length, rtol=0, atol=1e-12)
    np.testing.assert_allclose(g2.moment_arms, g1.moment_arms, rtol=0, atol=1e-12)
    assert "<Marker name=\"tip\">" in (tmp_path / "chain.osim").read_text()  # read_osim skips markers
    a = m2.segment("a")
    assert m2.segment_mass[a] == 1.2 and m2.segment_inertia[a][0, 1] == 0.001
    assert m2.curve_family == ("Millard2012EquilibriumMuscle", "DeGrooteFregly2016Muscle", "Thelen2003Muscle")
    assert m2.min_activation[2] == 0.02


def test_chain_matches_opensim(in_tmp):
    spec = chain_spec()
    path = write(spec, in_tmp / "chain.osim")
    model = carpus.compile(spec)
    q = random_poses(model, 40, seed=2)
    lengths, arms = opensim_geometry(path, model, q, ["q1", "q2"])
    dl, da = gap(model, q, lengths, arms, ["q1", "q2"])
    assert dl <= 1e-9 and da <= 1e-9, (dl, da)


def test_monsabert_without_wraps_matches_opensim(in_tmp):
    spec = without_wraps(model_spec("monsabert2018"))
    with pytest.warns(OsimExportWarning, match="passive joint moment") as record:
        write_osim(spec, in_tmp / "monsabert2018.osim")
    assert not any("WrapCylinder" in str(w.message) for w in record)
    model = carpus.compile(spec)
    poses = wrist_grid(model)
    lengths, arms = opensim_geometry(in_tmp / "monsabert2018.osim", model, poses, ["flexion", "deviation"])
    dl, da = gap(model, poses, lengths, arms, ["flexion", "deviation"])
    assert dl <= 1e-15 and da <= 1e-15, (dl, da)  # measured 1.1e-16 m and 3e-17 m: rounding


def test_wrist_osim_round_trip(opensim_dir, in_tmp):
    first = read(opensim_dir / "wrist.osim")
    path = write(first, in_tmp / "wrist_again.osim")
    again = read(path)
    m1, m2 = carpus.compile(first), carpus.compile(again)
    assert m2.coordinate_names == m1.coordinate_names and m2.muscle_names == m1.muscle_names
    poses = wrist_grid(m1)
    g1, g2 = carpus.path_geometry(m1, poses), carpus.path_geometry(m2, poses)
    assert np.max(np.abs(g1.length - g2.length)) <= 1e-10
    assert np.max(np.abs(g1.moment_arms - g2.moment_arms)) <= 1e-10
    lengths, arms = opensim_geometry(path, m1, poses, ["flexion", "deviation"])
    dl, da = gap(m1, poses, lengths, arms, ["flexion", "deviation"])
    # measured 1.2e-11 m (lengths and arms): wrist.osim's own rounding of OpenSim's splines
    assert dl <= 1e-10 and da <= 1e-10, (dl, da)


@pytest.mark.parametrize(("variant", "max_length", "max_arm"), [
    # measured on the 5-degree grid (docs/osim_export.md): 0.048 mm / 1.78 mm
    ("C_flex only", 1e-4, 3e-3),
    # measured 0.018 mm / 0.44 mm
    ("C_ext only", 5e-5, 1e-3),
    # both cylinders: OpenSim wraps them one after the other; measured 8.8 mm / 13.2 mm
    ("both", 1.2e-2, 2e-2),
])
def test_monsabert_with_wraps_loads_and_the_difference_is_bounded(in_tmp, variant, max_length, max_arm):
    spec = model_spec("monsabert2018")
    if variant != "both":
        spec = with_cylinders(spec, "_flex" if "flex" in variant else "_ext")
    with pytest.warns(OsimExportWarning, match="WrapCylinder"):
        write_osim(spec, in_tmp / "wrapped.osim")
    model = carpus.compile(spec)
    poses = wrist_grid(model)
    lengths, arms = opensim_geometry(in_tmp / "wrapped.osim", model, poses, ["flexion", "deviation"])
    dl, da = gap(model, poses, lengths, arms, ["flexion", "deviation"])
    print(f"{variant}: max |dL| = {dl * 1e3:.3f} mm, max |dr| = {da * 1e3:.3f} mm")
    assert dl <= max_length and da <= max_arm


def test_switch_rule_conditions_are_reported(tmp_path):
    spec = model_spec("monsabert2018", wrap_rule="switch")
    with pytest.warns(OsimExportWarning, match="wrap conditions are not expressible"):
        write_osim(spec, tmp_path / "switch.osim")


def test_bad_names_and_unknown_segments_are_spec_errors(tmp_path):
    spec = chain_spec()
    bad = dataclasses.replace(spec, muscles=[dataclasses.replace(spec.muscles[0], name="M 1")])
    with pytest.raises(SpecError, match="muscle name 'M 1'"):
        write_osim(bad, tmp_path / "bad.osim")
    m = spec.muscles[1]
    pts = [m.path.points[0], dataclasses.replace(m.path.points[1], segment="femur")]
    bad = dataclasses.replace(spec, muscles=[dataclasses.replace(m, path=PointPathSpec(pts))])
    with pytest.raises(SpecError, match="unknown segment 'femur'"):
        write(bad, tmp_path / "bad.osim")
    assert not (tmp_path / "bad.osim").exists()
    assert not list(tmp_path.iterdir())  # no temporary file left behind


def test_unwritable_destination_is_a_carpus_error(tmp_path):
    with pytest.raises(CarpusError, match="cannot write"):
        write(chain_spec(), tmp_path / "missing" / "x.osim")


# --- OpenSim wrap objects and moving points -------------------------------------------


def test_monsabert_with_opensim_rules_matches_its_export_in_opensim(in_tmp):
    """monsabert2018(wrap_rule="opensim") is what its .osim export computes in OpenSim."""
    from carpus.io.osim_write import osim_document

    spec = model_spec("monsabert2018", wrap_rule="opensim")
    # the paper-rule model exports to the very same file: one mapping for both
    assert osim_document(spec)[0] == osim_document(model_spec("monsabert2018"))[0]
    path = write(spec, in_tmp / "monsabert2018.osim")
    model = carpus.compile(spec)
    poses = wrist_grid(model)
    lengths, arms = opensim_geometry(path, model, poses, ["flexion", "deviation"])
    g = carpus.path_geometry(model, poses)
    assert np.ptp(g.length, axis=0).min() > 1e-3  # every path moves over the grid
    dl, da = gap(model, poses, lengths, arms, ["flexion", "deviation"])
    assert dl <= 1e-14 and da <= 4e-13, (dl, da)  # measured 1.1e-15 m and 4.2e-14 m
    # and it differs from the paper's rule where both cylinders touch a tendon
    paper = carpus.path_geometry(carpus.compile(model_spec("monsabert2018")), poses)
    assert np.max(np.abs(paper.length - g.length)) > 1e-3


def test_arm26_wraps_survive_a_round_trip_in_opensim(opensim_dir, in_tmp):
    """read_osim -> write_osim keeps cylinders, ellipsoids, quadrants and PathWrap ranges."""
    original = opensim_dir / "arm26.osim"
    spec = read(original)
    path = write(spec, in_tmp / "arm26_again.osim")
    model = carpus.compile(spec)
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    a, b = np.meshgrid(np.linspace(lo[0], hi[0], 9), np.linspace(lo[1], hi[1], 9), indexing="ij")
    poses = np.stack([a.ravel(), b.ravel()], axis=-1)
    coords = list(model.coordinate_names)
    l0, r0 = opensim_geometry(original, model, poses, coords)
    l1, r1 = opensim_geometry(path, model, poses, coords)
    assert np.max(np.abs(l1 - l0)) <= 1.5e-14 and np.max(np.abs(r1 - r0)) <= 1.5e-14
    dl, da = gap(model, poses, l1, r1, coords)
    assert dl <= 1.5e-14 and da <= 1.5e-14, (dl, da)  # measured 1.9e-15 m and 1.8e-15 m


def test_moving_points_survive_a_round_trip_in_opensim(in_tmp):
    original = Path(__file__).parent / "fixtures" / "moving_point.osim"
    spec = read(original)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = write_osim(spec, in_tmp / "moving_again.osim")
    assert not any("moving path points" in str(w.message) for w in caught)
    model = carpus.compile(spec)
    rng = np.random.default_rng(0)
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    poses = lo + (hi - lo) * rng.random((30, len(model.coordinate_names)))
    coords = list(model.coordinate_names)
    l0, r0 = opensim_geometry(original, model, poses, coords)
    l1, r1 = opensim_geometry(path, model, poses, coords)
    # measured 2.2e-16 m and 1.1e-16 m: rounding
    assert np.max(np.abs(l1 - l0)) <= 2e-15
    assert np.max(np.abs(r1 - r0)) <= 2e-15


def test_a_moving_point_with_a_condition_is_refused(tmp_path):
    spec = read(Path(__file__).parent / "fixtures" / "moving_point.osim")
    m = spec.muscles[0]
    k, pt = next((k, p) for k, p in enumerate(m.path.points) if type(p).__name__ == "MovingPathPointSpec")
    points = list(m.path.points)
    points[k] = dataclasses.replace(pt, condition=PathCondition(spec.coordinates[0].name, (0.0, 1.0)))
    muscles = [dataclasses.replace(m, path=dataclasses.replace(m.path, points=points)), *spec.muscles[1:]]
    with pytest.raises(SpecError, match="moving point with a condition"):
        write(dataclasses.replace(spec, muscles=muscles), tmp_path / "x.osim")
    assert not (tmp_path / "x.osim").exists()


def test_tori_and_several_coordinate_axes_are_written_back(opensim_dir, tmp_path):
    """MoBL-ARMS read, written and read again: its 11 tori are kept (measured round trip
    within 9.5e-11 m over 50 random poses: the multi-wrap iteration amplifies the written
    numbers' last digits); an axis driven by two coordinates is written too (a
    MultivariatePolynomialFunction), any other function of several refused."""
    import warnings as _w

    from carpus.errors import SpecError
    from carpus.geometry import functions as fn
    from carpus.io.osim import OsimWarning, read_osim
    from carpus.io.osim_write import write_osim
    from carpus.spec import HingeSpec

    path = opensim_dir / "MOBL_ARMS_41.osim"
    if not path.exists():
        pytest.skip(f"{path} not present")
    with _w.catch_warnings():
        _w.simplefilter("ignore", OsimWarning)
        spec = read_osim(path)
        out = write_osim(spec, tmp_path / "mobl.osim")
        again = read_osim(out)
    assert sum(type(w).__name__ == "OsimWrapTorusSpec" for w in again.osim_wrap_objects) == 11
    a, b = carpus.compile(spec), carpus.compile(again)
    lo, hi = a.coordinate_range[:, 0], a.coordinate_range[:, 1]
    q = lo + (hi - lo) * np.random.default_rng(2).random((50, a.n_dof))
    assert np.nanmax(np.abs(carpus.length(a, q) - carpus.length(b, q))) <= 1e-9
    seg = spec.segments[1]
    seg.hinges.append(HingeSpec(None, (0.0, 0.0, 1.0), coordinates=("elv_angle", "shoulder_elv"),
                                function=fn.MultivariatePolynomial(dimension=2, order=1,
                                                                   coefficients=(0.0, 0.1, 0.1))))
    with _w.catch_warnings():
        _w.simplefilter("ignore", OsimWarning)
        multi = read_osim(write_osim(spec, tmp_path / "multi.osim"))
    (h,) = [h for s in multi.segments for h in s.hinges if getattr(h, "coordinates", ())]
    assert tuple(h.coordinates) == ("elv_angle", "shoulder_elv")
    assert h.function == seg.hinges[-1].function
    seg.hinges[-1] = HingeSpec(None, (0.0, 0.0, 1.0), coordinates=("elv_angle", "shoulder_elv"),
                               function=fn.Linear(slope=1.0))
    with pytest.raises(SpecError, match="driven by coordinates"):
        write_osim(spec, tmp_path / "bad.osim")
