"""Reader constructs of OpenSim 4 files, each fixture agreeing with OpenSim 4.6 loading it.

Each construct is built with the opensim API (or written by hand where the API cannot
write it) under ``tmp_path``; carpus's lengths (and moment arms, where OpenSim's
``computeMomentArm`` is exact) agree with OpenSim's on the same file to 1e-12 m.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import carpus
from carpus.errors import FileFormatError
from carpus.geometry.osim_wrap import QUADRANTS, WRAPPED, wrap_torus
from carpus.io.osim import OsimWarning, read_osim


def _osim():
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("error")
    return osim


# --- WrapTorus ---------------------------------------------------------------------------
@pytest.mark.parametrize("quadrant", ["all", "x", "-y"])
def test_torus_matches_opensim_on_random_segments(tmp_path, monkeypatch, quadrant):
    """Segments through and around a torus (inner 1 cm, outer 4 cm), ground-fixed paths.

    Measured: within 6.8e-16 m of OpenSim's lengths over 300 segments per quadrant
    (86 to 168 of them wrapped).
    """
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    inner, outer = 0.01, 0.04
    rng = np.random.default_rng(11)
    pairs = []
    for _ in range(300):  # ends on either side of the ring's plane, near the tube
        a = rng.uniform(-0.06, 0.06, 3)
        b = rng.uniform(-0.06, 0.06, 3)
        a[2], b[2] = abs(a[2]) + 0.005, -abs(b[2]) - 0.005
        pairs.append((tuple(a), tuple(b)))
    m = osim.Model()
    g = m.getGround()
    t = osim.WrapTorus()
    t.setName("T")
    t.set_inner_radius(inner)
    t.set_outer_radius(outer)
    t.set_quadrant(quadrant)
    g.addWrapObject(t)
    for k, (a, b) in enumerate(pairs):
        pa = osim.PathActuator()
        pa.setName(f"m{k}")
        pa.addNewPathPoint("a", g, osim.Vec3(*a))
        pa.addNewPathPoint("b", g, osim.Vec3(*b))
        pa.updGeometryPath().addPathWrap(t)
        m.addForce(pa)
    state = m.initSystem()
    m.realizePosition(state)
    expected = np.array([osim.PathActuator.safeDownCast(m.getForceSet().get(f"m{k}"))
                         .getGeometryPath().getLength(state) for k in range(len(pairs))])
    axis, sign = QUADRANTS[quadrant]
    got, n_wrapped = [], 0
    for a, b in pairs:
        code, r1, r2, wl = wrap_torus(a, b, inner, outer, axis, sign, True)
        if code == WRAPPED and all(math.isfinite(v) for v in r1):
            n_wrapped += 1
            got.append(math.dist(a, r1) + wl + math.dist(r2, b))
        else:
            got.append(math.dist(a, b))
    assert n_wrapped > 30
    err = np.max(np.abs(np.array(got) - expected))
    assert err <= 1e-12


def test_torus_with_bad_radii_is_an_error_naming_the_element_and_line(tmp_path):
    for inner, outer in [(0.0, 0.05), (0.02, 0.01), ("nan", 0.05)]:
        p = tmp_path / "t.osim"
        p.write_text(_model_xml(ground_wraps=f"""
        <WrapTorus name="T">
            <inner_radius>{inner}</inner_radius>
            <outer_radius>{outer}</outer_radius>
        </WrapTorus>"""))
        with pytest.raises(FileFormatError, match=r"line \d+: <WrapTorus name='T'>.*inner_radius"):
            read_osim(p)


def _model_xml(ground_wraps: str = "", extra_forces: str = "", components: str = "") -> str:
    """A one-body model (a pin joint about z) by hand, with optional parts."""
    wraps = f"<WrapObjectSet><objects>{ground_wraps}</objects></WrapObjectSet>" if ground_wraps else ""
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <Model name="m">
    <Ground name="ground">{wraps}</Ground>
    <BodySet><objects>
      <Body name="b"><mass>1</mass><mass_center>0 0 0</mass_center><inertia>0.1 0.1 0.1 0 0 0</inertia></Body>
    </objects></BodySet>
    <JointSet><objects>
      <PinJoint name="j">
        <socket_parent_frame>/ground</socket_parent_frame>
        <socket_child_frame>/bodyset/b</socket_child_frame>
        <coordinates><Coordinate name="q"><range>-1 1</range></Coordinate></coordinates>
      </PinJoint>
    </objects></JointSet>
    <ForceSet><objects>{extra_forces}</objects></ForceSet>
    {components}
  </Model>
</OpenSimDocument>
"""
