"""No garbage models from ``.osim`` files (issue 17, item 3): one-line errors naming the
file, the element and its line, for what OpenSim refuses or cannot compute; what OpenSim
computes (a zero-length piece between two points on one body) is kept and reported once.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from carpus.cli import main
from carpus.errors import FileFormatError
from carpus.io.osim import OsimWarning, read_osim

MUSCLE = """<Thelen2003Muscle name="m">
        <GeometryPath name="path">
          <PathPointSet><objects>
            <PathPoint name="a"><socket_parent_frame>/ground</socket_parent_frame><location>0.1 0.02 0</location></PathPoint>
            <PathPoint name="z"><socket_parent_frame>/bodyset/b</socket_parent_frame><location>0.05 0.1 0</location></PathPoint>
          </objects></PathPointSet>
        </GeometryPath>
        <max_isometric_force>100</max_isometric_force><optimal_fiber_length>0.1</optimal_fiber_length>
        <tendon_slack_length>0.1</tendon_slack_length>
      </Thelen2003Muscle>"""

MODEL = f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <Model name="m">
    <Ground name="ground"/>
    <BodySet><objects>
      <Body name="b"><mass>1</mass><mass_center>0 0.1 0</mass_center><inertia>0.1 0.1 0.1 0 0 0</inertia></Body>
    </objects></BodySet>
    <JointSet><objects>
      <PinJoint name="j">
        <socket_parent_frame>/ground</socket_parent_frame>
        <socket_child_frame>/bodyset/b</socket_child_frame>
        <coordinates><Coordinate name="q"><default_value>0</default_value><range>-1 1</range></Coordinate></coordinates>
      </PinJoint>
    </objects></JointSet>
    <ForceSet><objects>{MUSCLE}</objects></ForceSet>
  </Model>
</OpenSimDocument>
"""


def _line(text: str, needle: str, nth: int = 0) -> int:
    at = -1
    for _ in range(nth + 1):
        at = text.index(needle, at + 1)
    return text[:at].count("\n") + 1


CASES = {
    "nan default": ("<default_value>0</default_value>", "<default_value>nan</default_value>",
                    "<default_value>nan", 0, r"<default_value>: <default_value> must hold finite numbers; got 'nan'"),
    "infinite location": ("<location>0.05 0.1 0</location>", "<location>0.05 inf 0</location>",
                          "<location>0.05 inf", 0, r"<location>: <location> must hold finite numbers"),
    "duplicate body": ("</Body>", "</Body><Body name=\"b\"><mass>1</mass></Body>",
                       '<Body name="b">', 1, r"<Body name='b'>: duplicate body name 'b'"),
    "negative inertia": ("<inertia>0.1 0.1 0.1 0 0 0</inertia>", "<inertia>-0.1 0.1 0.1 0 0 0</inertia>",
                         "<inertia>-0.1", 0, r"<inertia>: inertia has a negative moment"),
    "triangle inequality": ("<inertia>0.1 0.1 0.1 0 0 0</inertia>", "<inertia>0.1 0.1 0.3 0 0 0</inertia>",
                            "<inertia>0.1 0.1 0.3", 0, r"<inertia>: inertia breaks the triangle inequality"),
    "not positive definite": ("<inertia>0.1 0.1 0.1 0 0 0</inertia>",
                              "<inertia>0.1 0.1 0.1 0.15 0 0</inertia>", "<inertia>0.1 0.1 0.1 0.15",
                              0, r"<inertia>: inertia has a negative principal moment"),
    "zero-length path": ("<location>0.05 0.1 0</location>", "<location>0.1 0.02 0</location>",
                         '<GeometryPath name="path">', 0,
                         r"<GeometryPath name='path'>: muscle 'm': the path has zero length at every pose"),
    "duplicate coordinate": ("<Coordinate name=\"q\">", "<Coordinate name=\"q\"></Coordinate><Coordinate name=\"q\">",
                             '<Coordinate name="q">', 1, r"<Coordinate name='q'>: duplicate coordinate name 'q'"),
    "duplicate muscle": ("</ForceSet>", "</ForceSet><components>" + MUSCLE + "</components>",
                         '<Thelen2003Muscle name="m">', 1,
                         r"<Thelen2003Muscle name='m'>: duplicate force or component name 'm'"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_garbage_is_a_one_line_error_naming_file_element_and_line(tmp_path, capsys, case):
    old, new, needle, nth, message = CASES[case]
    if case == "zero-length path":  # the ground point onto the body, where the other one is
        text = MODEL.replace("<socket_parent_frame>/ground</socket_parent_frame><location>0.1 0.02 0",
                             "<socket_parent_frame>/bodyset/b</socket_parent_frame><location>0.1 0.02 0")
        text = text.replace(old, new)
    else:
        assert old in MODEL
        text = MODEL.replace(old, new, 1)
    path = tmp_path / "garbage.osim"
    path.write_text(text)
    with pytest.raises(FileFormatError) as info:
        read_osim(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: line {_line(text, needle, nth)}: "), msg
    assert re.search(message, msg), msg
    assert "\n" not in msg
    assert main(["inspect", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_zero_length_piece_on_one_body_is_kept_and_reported_once(tmp_path, monkeypatch):
    """OpenSim 4.6 keeps two neighbouring points at one place on one body (the piece has
    no length and no force); so does carpus, with one warning naming them."""
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("error")
    monkeypatch.chdir(tmp_path)
    twin = '<PathPoint name="z2"><socket_parent_frame>/bodyset/b</socket_parent_frame><location>0.05 0.1 0</location></PathPoint>'
    text = MODEL.replace("</objects></PathPointSet>", twin + "</objects></PathPointSet>")
    path = tmp_path / "twin.osim"
    path.write_text(text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = read_osim(path)
    reports = [str(w.message) for w in caught if issubclass(w.category, OsimWarning)]
    assert len(reports) == 1 and "zero-length path piece" in reports[0]
    line = _line(text, '<PathPoint name="z2">')
    assert f"m 'z'-'z2' (line {line})" in reports[0]
    import carpus

    model = carpus.compile(spec)
    om = osim.Model(str(path))
    state = om.initSystem()
    q = np.linspace(-1, 1, 9)
    mus = om.getMuscles().get("m")
    ref_len, ref_arm = [], []
    for v in q:
        om.getCoordinateSet().get("q").setValue(state, float(v), False)
        om.realizePosition(state)
        ref_len.append(mus.getLength(state))
        ref_arm.append(mus.computeMomentArm(state, om.getCoordinateSet().get("q")))
    g = carpus.path_geometry(model, q[:, None])
    assert np.max(np.abs(g.length[:, 0] - ref_len)) <= 1e-12
    assert np.max(np.abs(g.moment_arms[:, 0, 0] - ref_arm)) <= 1e-12
