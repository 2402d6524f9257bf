"""Reading OpenSim models: structure, errors, and agreement with OpenSim itself."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import carpus
from carpus.cli import main
from carpus.io.osim import OsimWarning, read_osim

FIXTURE = Path(__file__).parent / "fixtures" / "mini_arm.osim"


@pytest.fixture(scope="module")
def mini():
    return carpus.compile(read_osim(FIXTURE))


def test_fixture_structure(mini):
    assert mini.coordinate_names == ("flexion", "thumb_abd", "thumb_flex")
    assert mini.all_coordinate_names[-1] == "carpal_flexion"  # coupled, not exposed
    assert mini.segment_names[0] == "ground"
    assert mini.coordinate_locked.tolist() == [False, False, True]
    assert mini.coordinate_default[0] == 0.05
    hand = mini.segment("hand")
    assert mini.segment_mass[hand] == 0.45
    np.testing.assert_allclose(mini.segment_inertia[hand][0], [0.0009, 0.0001, 0.0])
    assert mini.curve_family == ("Thelen2003Muscle", "RigidTendonMuscle")


def test_moment_arms_include_the_coupled_motion(mini):
    rng = np.random.default_rng(3)
    q = np.tile(mini.coordinate_default, (100, 1))
    q[:, 0] = rng.uniform(-1.1, 1.1, 100)
    q[:, 1] = rng.uniform(-0.4, 0.4, 100)
    q = q[np.min(np.abs(q[:, [0]] - [0.0, 0.6]), axis=1) > 1e-3]  # away from point switches
    h = 1e-6
    arms = carpus.moment_arms(mini, q)
    for j in range(2):
        dq = np.zeros(mini.n_dof)
        dq[j] = h
        fd = -(carpus.length(mini, q + dq) - carpus.length(mini, q - dq)) / (2 * h)
        np.testing.assert_allclose(arms[..., j], fd, atol=1e-8)


def write(tmp_path, text: str) -> Path:
    p = tmp_path / "bad.osim"
    p.write_text(text)
    return p


def edit(old: str, new: str) -> str:
    text = FIXTURE.read_text()
    assert old in text
    return text.replace(old, new, 1)


def line_of(text: str, needle: str) -> int:
    return text[: text.index(needle)].count("\n") + 1


@pytest.mark.parametrize(
    ("old", "new", "needle", "message"),
    [
        ("<PinJoint name=\"midcarpal\">", "<ConstantCurvatureJoint name=\"midcarpal\">", "<ConstantCurvatureJoint",
         r"<ConstantCurvatureJoint name='midcarpal'>: unsupported joint type 'ConstantCurvatureJoint'"),
        ("<x> -0.6 -0.2 0 0.3 0.6</x>", "<x> -0.6 0.2 0 0.3 0.6</x>", "<SimmSpline name=\"function\">",
         r"<SimmSpline name='function'>: SimmSpline: x must be strictly increasing"),
        ("<socket_parent_frame>/bodyset/thumb</socket_parent_frame>",
         "<socket_parent_frame>/bodyset/femur</socket_parent_frame>", "<PathPoint name=\"FLEX-P5\">",
         r"<PathPoint name='FLEX-P5'>: unknown frame or body '/bodyset/femur'"),
        ("<optimal_fiber_length>0.06</optimal_fiber_length>",
         "<optimal_fiber_length>-0.06</optimal_fiber_length>", "<optimal_fiber_length>-0.06",
         r"<optimal_fiber_length>: <optimal_fiber_length> must be >= 0; got -0.06"),
    ],
)
def test_bad_input_names_the_element_and_its_line(tmp_path, old, new, needle, message):
    text = (edit(old, new).replace("</PinJoint>", "</ConstantCurvatureJoint>") if "ConstantCurvature" in new
            else edit(old, new))
    path = write(tmp_path, text)
    with pytest.raises(carpus.FileFormatError) as info:
        read_osim(path)
    msg = str(info.value)
    assert re.search(message, msg), msg
    assert f"line {line_of(text, needle)}:" in msg and str(path) in msg
    assert main(["inspect", str(path)]) == 2


def test_malformed_xml(tmp_path, capsys):
    path = write(tmp_path, FIXTURE.read_text().replace("</BodySet>", "</BodySett>"))
    with pytest.raises(carpus.FileFormatError, match=r"bad.osim: malformed XML at line \d+"):
        read_osim(path)
    assert main(["moment-arms", str(path), "-o", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert "malformed XML" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_cli_inspect_json_and_moment_arms_on_an_osim_path(tmp_path, capsys):
    import json

    assert main(["inspect", str(FIXTURE), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert [m["name"] for m in info["muscles"]] == ["FLEX", "EXT"]
    assert info["coupled_coordinates"] == ["carpal_flexion"]
    out = tmp_path / "ma.csv"
    assert main(["moment-arms", str(FIXTURE), "-c", "flexion", "--range", "-60:60:30", "-o", str(out)]) == 0
    assert out.read_text().splitlines()[0].startswith("muscle,flexion_deg,thumb_abd_deg,thumb_flex_deg,length_m")


# --- agreement with OpenSim itself ------------------------------------------------


def opensim_reference(path: Path, model: carpus.Model, poses: np.ndarray, coords: list[str]):
    osim = pytest.importorskip("opensim")
    om = osim.Model(str(path))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    order = [model.muscle(ms.get(i).getName()) for i in range(ms.getSize())]
    lengths = np.empty((len(poses), len(order)))
    arms = np.empty((len(poses), len(order), len(coords)))
    for k, q in enumerate(poses):
        for name, v in zip(model.coordinate_names, q, strict=True):
            if not cs.get(name).getLocked(state):
                cs.get(name).setValue(state, float(v), False)
        om.assemble(state)
        om.realizePosition(state)
        for i in range(ms.getSize()):
            mus = ms.get(i)
            lengths[k, i] = mus.getLength(state)
            arms[k, i] = [mus.computeMomentArm(state, cs.get(c)) for c in coords]
    return order, lengths, arms


def test_fixture_matches_opensim(mini):
    rng = np.random.default_rng(0)
    poses = np.tile(mini.coordinate_default, (40, 1))
    poses[:, 0] = rng.uniform(-1.1, 1.1, 40)
    poses[:, 1] = rng.uniform(-0.4, 0.4, 40)
    order, lengths, arms = opensim_reference(FIXTURE, mini, poses, ["flexion", "thumb_abd"])
    g = carpus.path_geometry(mini, poses)
    # measured 2.1e-11 m (lengths) and 4.6e-11 m (moment arms)
    np.testing.assert_allclose(g.length[:, order], lengths, rtol=0, atol=2e-10)
    np.testing.assert_allclose(g.moment_arms[:, order][:, :, [0, 1]], arms, rtol=0, atol=4e-10)


def test_wrist_osim_matches_opensim_on_the_issue_grid(opensim_dir):
    path = opensim_dir / "wrist.osim"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        model = carpus.load_model(str(path))
    fe, dev = np.meshgrid(np.deg2rad(np.arange(-70, 71, 5)), np.deg2rad(np.arange(-20, 21, 5)))
    poses = np.tile(model.coordinate_default, (fe.size, 1))
    poses[:, model.coordinate("flexion")] = fe.ravel()
    poses[:, model.coordinate("deviation")] = dev.ravel()
    assert np.any(poses[:, model.coordinate("deviation")] == 0.0)  # ECRL's special path
    order, lengths, arms = opensim_reference(path, model, poses, ["flexion", "deviation"])
    g = carpus.path_geometry(model, poses)
    cols = [model.coordinate("flexion"), model.coordinate("deviation")]
    # measured 1.2e-11 m (lengths and arms): wrist.osim's own rounding of OpenSim's splines
    assert np.max(np.abs(g.length[:, order] - lengths)) <= 1e-10
    assert np.max(np.abs(g.moment_arms[:, order][:, :, cols] - arms)) <= 1e-10


def test_arm26_reads_and_reports_what_it_cannot_represent(opensim_dir):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = carpus.load_model(str(opensim_dir / "arm26.osim"))
    messages = [str(w.message) for w in caught if issubclass(w.category, OsimWarning)]
    assert not any("WrapEllipsoid" in m or "path wrap over" in m for m in messages)
    assert model.coordinate_names == ("r_shoulder_elev", "r_elbow_flex")
    assert model.n_muscles == 6


def test_missing_min_control_takes_the_opensim_default(opensim_dir, tmp_path, monkeypatch):
    """arm26's Thelen muscles have no <min_control>: OpenSim 4.6 uses 0.01, so does carpus."""
    osim = pytest.importorskip("opensim")
    monkeypatch.chdir(tmp_path)
    path = opensim_dir / "arm26.osim"
    assert "<min_control>" not in path.read_text()
    om = osim.Model(str(path))
    ms = om.getMuscles()
    theirs = {ms.get(i).getName(): ms.get(i).getMinControl() for i in range(ms.getSize())}
    model = carpus.load_model(str(path))
    ours = dict(zip(model.muscle_names, model.min_activation, strict=True))
    assert ours == pytest.approx(theirs, abs=0)
    assert set(theirs.values()) == {0.01}
