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
        with pytest.raises(FileFormatError,
                           match=r"line \d+: <(WrapTorus name='T'|inner_radius)>.*inner_radius"):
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


# --- helpers ------------------------------------------------------------------------------
def _read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        return carpus.compile(read_osim(path))


def _against_opensim(path, poses, arms=True):
    """carpus and OpenSim 4.6 on ``path``: lengths (n, n_mus) and moment arms (n, n_mus, n_dof)."""
    osim = _osim()
    model = _read(path)
    om = osim.Model(str(path))
    state = om.initSystem()
    cs = om.getCoordinateSet()
    forces = om.getForceSet()
    muscles = {}
    for name in model.muscle_names:  # under <ForceSet> or <components>
        if forces.contains(name):
            muscles[name] = osim.Muscle.safeDownCast(forces.get(name))
        else:
            muscles[name] = osim.Muscle.safeDownCast(om.getComponent(f"/{name}"))
    lengths = np.empty((len(poses), model.n_muscles))
    moment_arms = np.empty((len(poses), model.n_muscles, model.n_dof))
    for k, q in enumerate(poses):
        for n, v in zip(model.coordinate_names, q, strict=True):
            cs.get(n).setValue(state, float(v), False)
        om.realizePosition(state)
        for i, name in enumerate(model.muscle_names):
            lengths[k, i] = muscles[name].getLength(state)
            if arms:
                moment_arms[k, i] = [muscles[name].computeMomentArm(state, cs.get(n))
                                     for n in model.coordinate_names]
    g = carpus.path_geometry(model, poses)
    return model, om, g, lengths, moment_arms


def _two_body(osim, joint):
    """ground -(joint)- b1 -(pin)- b2, a muscle from ground over b1 to b2."""
    m = osim.Model()
    m.setName("constructs")
    b1 = osim.Body("b1", 1.0, osim.Vec3(0.01, 0.1, 0), osim.Inertia(0.01, 0.02, 0.03))
    b2 = osim.Body("b2", 0.5, osim.Vec3(0, 0.1, 0), osim.Inertia(0.01))
    m.addBody(b1)
    m.addBody(b2)
    j1 = joint(m.getGround(), b1)
    j2 = osim.PinJoint("j2", b1, osim.Vec3(0, 0.3, 0), osim.Vec3(0.1, 0, 0), b2, osim.Vec3(0),
                       osim.Vec3(0))
    m.addJoint(j1)
    m.addJoint(j2)
    mu = osim.Thelen2003Muscle("mu", 100, 0.1, 0.1, 0)
    mu.addNewPathPoint("p0", m.getGround(), osim.Vec3(0.05, 0.02, 0.01))
    mu.addNewPathPoint("p1", b1, osim.Vec3(0.04, 0.15, -0.02))
    mu.addNewPathPoint("p2", b2, osim.Vec3(0.03, 0.12, 0.02))
    m.addForce(mu)
    m.finalizeConnections()
    return m


def _random(model, n, seed, rot=0.6, tra=0.05):
    rng = np.random.default_rng(seed)
    scale = np.where(model.coordinate_rotational, rot, tra)
    return rng.uniform(-1, 1, (n, model.n_dof)) * scale


# --- joint types ----------------------------------------------------------------------------
JOINTS = {
    "BallJoint": lambda osim, g, b: osim.BallJoint("j1", g, osim.Vec3(0.1, 0.2, 0.3),
                                                   osim.Vec3(0.3, -0.2, 0.1), b,
                                                   osim.Vec3(0.0, 0.05, 0.01), osim.Vec3(0.2, 0, 0)),
    "PlanarJoint": lambda osim, g, b: osim.PlanarJoint("j1", g, osim.Vec3(0.1, 0.2, 0.3),
                                                       osim.Vec3(0.3, -0.2, 0.1), b,
                                                       osim.Vec3(0.0, 0.05, 0.01),
                                                       osim.Vec3(0.2, 0, 0)),
    "FreeJoint": lambda osim, g, b: osim.FreeJoint("j1", g, osim.Vec3(0.1, 0.2, 0.3),
                                                   osim.Vec3(0.3, -0.2, 0.1), b,
                                                   osim.Vec3(0.0, 0.05, 0.01), osim.Vec3(0.2, 0, 0)),
}


@pytest.mark.parametrize("kind", sorted(JOINTS))
def test_joint_types_match_opensim(tmp_path, monkeypatch, kind):
    """Ball (3 rotations), Planar (rz, tx, ty) and Free (3 rotations, 3 translations).

    Measured: lengths within 2.2e-16 m, moment arms within 3.3e-16 m (m/rad, m/m)."""
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    m = _two_body(osim, lambda g, b: JOINTS[kind](osim, g, b))
    path = tmp_path / f"{kind}.osim"
    m.printToXML(str(path))
    model = _read(path)
    poses = _random(model, 40, seed=3)
    model, om, g, lengths, arms = _against_opensim(path, poses)
    j1 = om.getJointSet().get("j1")
    kinds = [j1.get_coordinates(i).getMotionType() for i in range(j1.numCoordinates())]
    rotational = [k == osim.Coordinate.Rotational for k in kinds]
    assert list(model.coordinate_rotational[: len(kinds)]) == rotational
    assert np.max(np.abs(g.length - lengths)) <= 1e-12
    expected = arms.copy()
    if kind in ("BallJoint", "FreeJoint"):
        # SimTK's Ball and Free mobilizers take the angular velocity in F as their speeds u,
        # so OpenSim's computeMomentArm is -dL/du = E^-T (-dL/dq) for the Euler angles q,
        # E = [x, Rx(q0) y, Rx(q0) Ry(q1) z] (w_F = E qdot); carpus gives -dL/dq
        from carpus.geometry.kinematics import axis_rotation

        ex, ey, ez = np.eye(3)
        for k, q in enumerate(poses):
            rx = axis_rotation(ex, np.float64(q[0]))
            e = np.stack([ex, rx @ ey, rx @ axis_rotation(ey, np.float64(q[1])) @ ez], axis=1)
            expected[k, :, :3] = (e.T @ arms[k, :, :3].T).T  # r_q = E^T r_u
    assert np.max(np.abs(g.moment_arms - expected)) <= 1e-12
    h = 1e-6
    for j in range(model.n_dof):  # and carpus's are -dL/dq
        dq = np.zeros(model.n_dof)
        dq[j] = h
        fd = -(carpus.length(model, poses + dq) - carpus.length(model, poses - dq)) / (2 * h)
        assert np.max(np.abs(g.moment_arms[..., j] - fd)) <= 1e-8


def test_ellipsoid_joint_matches_opensim(tmp_path, monkeypatch):
    """SimTK's ellipsoid mobilizer: body-fixed X-Y-Z rotations, the M origin on the
    ellipsoid at M's z axis. OpenSim's speeds are the angular velocity in F, as for Ball.

    Measured: lengths within 2.2e-16 m, moment arms within 7.7e-17 m."""
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    m = _two_body(osim, lambda g, b: osim.EllipsoidJoint("j1", g, osim.Vec3(0.02, 0.1, 0),
                                                         osim.Vec3(0.1, 0.2, -0.3), b,
                                                         osim.Vec3(0, -0.05, 0.01),
                                                         osim.Vec3(0.2, 0, 0.1),
                                                         osim.Vec3(0.07, 0.12, 0.05)))
    path = tmp_path / "ellipsoid.osim"
    m.printToXML(str(path))
    model = _read(path)
    poses = _random(model, 40, seed=9)
    model, _, g, lengths, arms = _against_opensim(path, poses)
    assert list(model.coordinate_rotational) == [True] * 4
    assert np.max(np.abs(g.length - lengths)) <= 1e-12
    from carpus.geometry.kinematics import axis_rotation

    ex, ey, ez = np.eye(3)
    expected = arms.copy()
    for k, q in enumerate(poses):
        rx = axis_rotation(ex, np.float64(q[0]))
        e = np.stack([ex, rx @ ey, rx @ axis_rotation(ey, np.float64(q[1])) @ ez], axis=1)
        expected[k, :, :3] = (e.T @ arms[k, :, :3].T).T
    assert np.max(np.abs(g.moment_arms - expected)) <= 1e-12


MULTI_AXIS = """      <CustomJoint name="j">
        <socket_parent_frame>/ground</socket_parent_frame>
        <socket_child_frame>/bodyset/b</socket_child_frame>
        <coordinates><Coordinate name="q"><range>-1 1</range></Coordinate><Coordinate name="r"><range>-1 1</range></Coordinate></coordinates>
        <SpatialTransform>
          <TransformAxis name="rotation1"><coordinates>q</coordinates><axis>0 0 1</axis>
            <LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction></TransformAxis>
          <TransformAxis name="rotation2"><coordinates>q r</coordinates><axis>1 0 0</axis>
            <MultivariatePolynomialFunction name="function"><coefficients>0.01 0.5 -0.2 0.3 0.1 0.4</coefficients>
            <dimension>DIM</dimension><order>2</order></MultivariatePolynomialFunction>
          </TransformAxis>
          <TransformAxis name="rotation3"><coordinates></coordinates><axis>0 1 0</axis>
            <Constant name="function"><value>0</value></Constant></TransformAxis>
          <TransformAxis name="translation1"><coordinates></coordinates><axis>1 0 0</axis>
            <Constant name="function"><value>0</value></Constant></TransformAxis>
          <TransformAxis name="translation2"><coordinates>r q</coordinates><axis>0 1 0</axis>
            <MultivariatePolynomialFunction name="function"><coefficients>0.0 0.02 0.01 -0.03 0.005 0.01</coefficients>
            <dimension>2</dimension><order>2</order></MultivariatePolynomialFunction>
          </TransformAxis>
          <TransformAxis name="translation3"><coordinates></coordinates><axis>0 0 1</axis>
            <Constant name="function"><value>0.01</value></Constant></TransformAxis>
        </SpatialTransform>
      </CustomJoint>"""
PIN = """      <PinJoint name="j">
        <socket_parent_frame>/ground</socket_parent_frame>
        <socket_child_frame>/bodyset/b</socket_child_frame>
        <coordinates><Coordinate name="q"><range>-1 1</range></Coordinate></coordinates>
      </PinJoint>"""
MUSCLE = """<Thelen2003Muscle name="m">
        <GeometryPath name="path">
          <PathPointSet><objects>
            <PathPoint name="a"><socket_parent_frame>/ground</socket_parent_frame><location>0.1 0.02 0.03</location></PathPoint>
            <PathPoint name="z"><socket_parent_frame>/bodyset/b</socket_parent_frame><location>0.05 0.1 -0.02</location></PathPoint>
          </objects></PathPointSet>
        </GeometryPath>
        <max_isometric_force>100</max_isometric_force><optimal_fiber_length>0.1</optimal_fiber_length>
        <tendon_slack_length>0.1</tendon_slack_length>
      </Thelen2003Muscle>"""


def test_multi_coordinate_transform_axes_match_opensim(tmp_path, monkeypatch):
    """TransformAxes driven by two coordinates (MultivariatePolynomialFunction, by hand:
    the API writes none). Measured: lengths within 5.6e-17 m, moment arms 9.8e-17 m."""
    _osim()
    monkeypatch.chdir(tmp_path)
    text = _model_xml(extra_forces=MUSCLE).replace(PIN, MULTI_AXIS.replace("DIM", "2"))
    path = tmp_path / "multi.osim"
    path.write_text(text)
    model = _read(path)
    _, _, g, lengths, arms = _against_opensim(path, _random(model, 30, seed=10, rot=0.9))
    assert np.max(np.abs(g.length - lengths)) <= 1e-12
    assert np.max(np.abs(g.moment_arms - arms)) <= 1e-12
    bad = text.replace("<dimension>2</dimension><order>2</order></MultivariatePolynomialFunction>\n"
                       "          </TransformAxis>\n          <TransformAxis name=\"rotation3\">",
                       "<dimension>3</dimension><order>2</order></MultivariatePolynomialFunction>\n"
                       "          </TransformAxis>\n          <TransformAxis name=\"rotation3\">")
    assert bad != text
    (tmp_path / "bad.osim").write_text(bad)
    line = bad[: bad.index('<MultivariatePolynomialFunction name="function"><coefficients>0.01')].count("\n") + 1
    with pytest.raises(FileFormatError, match=rf"line {line}: <MultivariatePolynomialFunction "
                                              r"name='function'>: the function takes 3 arguments "
                                              r"but the TransformAxis names 2 coordinates"):
        read_osim(tmp_path / "bad.osim")


def test_scapulothoracic_joint_matches_opensim(tmp_path, monkeypatch):
    """OpenSim's ScapulothoracicJoint (Seth et al. 2016): an ellipsoid mobilizer on the
    parent frame turned 90 deg about z (radii y, x, z), then the winging pin about
    (-sin w, cos w, 0) through (ox, oy, 0). Abduction, elevation and upward rotation have
    OpenSim's angular-velocity speeds (as Ball); winging is a plain pin.

    Measured: lengths within 2.2e-16 m, moment arms within 1.4e-16 m."""
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    m = _two_body(osim, lambda g, b: osim.ScapulothoracicJoint(
        "j1", g, osim.Vec3(0.02, 0.1, 0), osim.Vec3(0.1, 0.2, -0.3), b,
        osim.Vec3(0, -0.05, 0.01), osim.Vec3(0.2, 0, 0.1), osim.Vec3(0.07, 0.12, 0.05),
        osim.Vec2(0.01, -0.02), 0.4))
    path = tmp_path / "st.osim"
    m.printToXML(str(path))
    model = _read(path)
    poses = _random(model, 30, seed=9)
    model, _, g, lengths, arms = _against_opensim(path, poses)
    assert list(model.coordinate_rotational) == [True] * 5
    assert np.max(np.abs(g.length - lengths)) <= 1e-12
    from carpus.geometry.kinematics import axis_rotation

    ex, ey, ez = np.eye(3)
    expected = arms.copy()
    for k, q in enumerate(poses):
        rx = axis_rotation(ex, np.float64(q[0]))
        e = np.stack([ex, rx @ ey, rx @ axis_rotation(ey, np.float64(q[1])) @ ez], axis=1)
        expected[k, :, :3] = (e.T @ arms[k, :, :3].T).T
    assert np.max(np.abs(g.moment_arms - expected)) <= 1e-12


def test_an_unknown_joint_type_is_an_error_naming_the_line(tmp_path):
    text = _model_xml().replace("<PinJoint", "<ConstantCurvatureJoint").replace(
        "</PinJoint>", "</ConstantCurvatureJoint>")
    path = tmp_path / "cc.osim"
    path.write_text(text)
    line = text[: text.index("<ConstantCurvatureJoint")].count("\n") + 1
    with pytest.raises(FileFormatError, match=rf"cc.osim: line {line}: <ConstantCurvatureJoint "
                                              r"name='j'>: unsupported joint type"):
        read_osim(path)


# --- '::' tags, <components>, relative sockets ---------------------------------------------
def _with_contact(osim, m):
    floor = osim.ContactHalfSpace(osim.Vec3(0), osim.Vec3(0, 0, -1.5707963), m.getGround(), "floor")
    ball = osim.ContactSphere(0.05, osim.Vec3(0), m.getBodySet().get("b2"), "ball")
    m.addContactGeometry(floor)
    m.addContactGeometry(ball)
    hc = osim.HuntCrossleyForce()
    hc.setName("contact")
    hc.addGeometry("floor")
    hc.addGeometry("ball")
    hc.setStiffness(1e6)
    m.addForce(hc)


def test_nested_class_tags_skip_their_force_in_one_warning(tmp_path, monkeypatch):
    """``<HuntCrossleyForce::ContactParametersSet>``: read, its force reported once, the
    muscle as OpenSim computes it (measured: 0 m)."""
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    m = _two_body(osim, lambda g, b: osim.PinJoint("j1", g, osim.Vec3(0), osim.Vec3(0), b,
                                                   osim.Vec3(0), osim.Vec3(0)))
    _with_contact(osim, m)
    hc = osim.HuntCrossleyForce()
    hc.setName("contact2")
    hc.addGeometry("floor")
    hc.addGeometry("ball")
    m.addForce(hc)
    m.finalizeConnections()
    path = tmp_path / "contact.osim"
    m.printToXML(str(path))
    text = path.read_text()
    assert "<HuntCrossleyForce::ContactParametersSet" in text
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read_osim(path)
    messages = [str(w.message) for w in caught if issubclass(w.category, OsimWarning)]
    nested = [msg for msg in messages if "nested-class" in msg]
    assert len(nested) == 1
    for name in ("contact", "contact2"):
        line = text[: text.index(f'<HuntCrossleyForce name="{name}">')].count("\n") + 1
        assert f"<HuntCrossleyForce name='{name}'> (line {line})" in nested[0]
    poses = _random(_read(path), 20, seed=4)
    _, _, g, lengths, arms = _against_opensim(path, poses)
    assert np.max(np.abs(g.length - lengths)) <= 1e-12
    assert np.max(np.abs(g.moment_arms - arms)) <= 1e-12


def test_muscle_under_components_is_read(tmp_path, monkeypatch):
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    m = _two_body(osim, lambda g, b: osim.PinJoint("j1", g, osim.Vec3(0), osim.Vec3(0), b,
                                                   osim.Vec3(0), osim.Vec3(0)))
    extra = osim.Millard2012EquilibriumMuscle("loose", 50, 0.08, 0.12, 0.1)
    extra.addNewPathPoint("a", m.getGround(), osim.Vec3(-0.05, 0.0, 0.02))
    extra.addNewPathPoint("b", m.getBodySet().get("b2"), osim.Vec3(-0.03, 0.1, 0.0))
    m.addComponent(extra)
    m.finalizeConnections()
    path = tmp_path / "components.osim"
    m.printToXML(str(path))
    assert "<components>" in path.read_text()
    model = _read(path)
    assert set(model.muscle_names) == {"mu", "loose"}
    _, _, g, lengths, arms = _against_opensim(path, _random(model, 20, seed=5))
    assert np.max(np.abs(g.length - lengths)) <= 1e-12
    assert np.max(np.abs(g.moment_arms - arms)) <= 1e-12


def test_relative_socket_paths_resolve_as_opensim_resolves_them(tmp_path, monkeypatch):
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    m = _two_body(osim, lambda g, b: osim.PinJoint("j1", g, osim.Vec3(0.02, 0, 0),
                                                   osim.Vec3(0, 0.3, 0), b, osim.Vec3(0),
                                                   osim.Vec3(0)))
    path = tmp_path / "absolute.osim"
    m.printToXML(str(path))
    text = path.read_text()
    # the joint j2's parent offset frame, from /jointset/j2/b1_offset; the last path point,
    # from /forceset/mu/path/p2; joint j1's own parent socket, from /jointset/j1
    for old, new in [("<socket_parent>/bodyset/b1</socket_parent>",
                      "<socket_parent>../../../bodyset/b1</socket_parent>"),
                     ("<socket_parent_frame>/bodyset/b2</socket_parent_frame>",
                      "<socket_parent_frame>../../../../bodyset/b2</socket_parent_frame>"),
                     ("<socket_parent_frame>ground_offset</socket_parent_frame>",
                      "<socket_parent_frame>../../jointset/j1/./ground_offset</socket_parent_frame>")]:
        assert old in text, old
        text = text.replace(old, new)
    rel = tmp_path / "relative.osim"
    rel.write_text(text)
    model = _read(rel)
    _, _, g, lengths, arms = _against_opensim(rel, _random(model, 20, seed=6))
    assert np.max(np.abs(g.length - lengths)) <= 1e-12
    assert np.max(np.abs(g.moment_arms - arms)) <= 1e-12
    bad = text.replace("../../../bodyset/b1</socket_parent>", "../../bodyset/b1</socket_parent>")
    (tmp_path / "bad.osim").write_text(bad)
    line = bad[: bad.index("../../bodyset/b1</socket_parent>")].count("\n")
    with pytest.raises(FileFormatError, match=r"bad.osim: line \d+: <PhysicalOffsetFrame "
                                              r"name='b1_offset'>: unknown frame or body "
                                              r"'../../bodyset/b1'.*'/jointset/bodyset/b1'"):
        read_osim(tmp_path / "bad.osim")
    assert line > 0


# --- FunctionBasedPath --------------------------------------------------------------------
def _function_path_model(osim, dimension=2, order=3, seed=7):
    m = _two_body(osim, lambda g, b: osim.PinJoint("j1", g, osim.Vec3(0), osim.Vec3(0), b,
                                                   osim.Vec3(0), osim.Vec3(0)))
    n_terms = math.comb(dimension + order, order)
    coefficients = np.random.default_rng(seed).normal(0, 0.01, n_terms)
    coefficients[0] = 0.3
    f = osim.MultivariatePolynomialFunction(osim.Vector(list(coefficients)), dimension, order)
    fbp = osim.FunctionBasedPath()
    fbp.setName("path")
    fbp.appendCoordinatePath("/jointset/j1/j1_coord_0")
    fbp.appendCoordinatePath("/jointset/j2/j2_coord_0")
    fbp.setLengthFunction(f)
    mu = osim.DeGrooteFregly2016Muscle()
    mu.setName("fitted")
    mu.set_max_isometric_force(200)
    mu.set_optimal_fiber_length(0.1)
    mu.set_tendon_slack_length(0.2)
    mu.set_path(fbp)
    m.addForce(mu)
    m.finalizeConnections()
    return m


def test_function_based_path_is_a_polynomial_path(tmp_path, monkeypatch):
    """A Moco-style ``FunctionBasedPath`` (MultivariatePolynomialFunction of 2 coordinates,
    order 3). Measured: lengths within 1.1e-16 m, moment arms within 7.7e-17 m of OpenSim."""
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    m = _function_path_model(osim)
    path = tmp_path / "fbp.osim"
    m.printToXML(str(path))
    assert "<FunctionBasedPath" in path.read_text()
    model = _read(path)
    from carpus.geometry.paths import PolynomialPathSet

    assert any(isinstance(s, PolynomialPathSet) for s in model.paths)
    _, _, g, lengths, arms = _against_opensim(path, _random(model, 30, seed=8, rot=1.0))
    assert np.max(np.abs(g.length - lengths)) <= 1e-12
    assert np.max(np.abs(g.moment_arms - arms)) <= 1e-12


def test_function_based_path_with_the_wrong_number_of_arguments(tmp_path):
    """OpenSim 4.6 refuses it too (its API will not even build it: edited by hand)."""
    osim = _osim()
    m = _function_path_model(osim)
    path = tmp_path / "fbp3.osim"
    m.printToXML(str(path))
    text = path.read_text()
    assert "<dimension>2</dimension>" in text
    text = text.replace("<dimension>2</dimension>", "<dimension>3</dimension>")
    path.write_text(text)
    line = text[: text.index("<MultivariatePolynomialFunction")].count("\n") + 1
    with pytest.raises(FileFormatError, match=rf"fbp3.osim: line {line}: "
                                              r"<MultivariatePolynomialFunction>: the length "
                                              r"function takes 3 arguments but "
                                              r"<coordinate_paths> lists 2 coordinates"):
        read_osim(path)


# --- moving points outside their coordinate's range ---------------------------------------
def test_moving_point_out_of_range_is_clamped_as_opensim_does(tmp_path, monkeypatch):
    """A MovingPathPoint on b2 whose x and y follow j2's coordinate (range +-0.4 rad),
    evaluated well past the range. Lengths agree with OpenSim to 1e-12 m; the
    moment arm is -dL/dq (no motion of the point past the range) to 1e-8 of a central
    difference; with ``clamped=False`` the point runs on (lengths differ by > 0.1 mm)."""
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    m = _two_body(osim, lambda g, b: osim.PinJoint("j1", g, osim.Vec3(0), osim.Vec3(0), b,
                                                   osim.Vec3(0), osim.Vec3(0)))
    c2 = m.getJointSet().get("j2").upd_coordinates(0)
    c2.setRangeMin(-0.4)
    c2.setRangeMax(0.4)
    m.finalizeConnections()
    path = tmp_path / "moving.osim"
    m.printToXML(str(path))
    text = path.read_text()
    start = text.index('<PathPoint name="p2">')
    end = text.index("</PathPoint>", start) + len("</PathPoint>")
    coord = "/jointset/j2/j2_coord_0"
    moving = f"""<MovingPathPoint name="slide">
        <socket_parent_frame>/bodyset/b2</socket_parent_frame>
        <socket_x_coordinate>{coord}</socket_x_coordinate>
        <socket_y_coordinate>{coord}</socket_y_coordinate>
        <socket_z_coordinate>{coord}</socket_z_coordinate>
        <x_location><SimmSpline><x>-0.4 0 0.4</x><y>0.02 0.05 0.03</y></SimmSpline></x_location>
        <y_location><SimmSpline><x>-0.4 0 0.4</x><y>0.05 0.08 0.14</y></SimmSpline></y_location>
        <z_location><Constant><value>0.02</value></Constant></z_location>
    </MovingPathPoint>"""
    path.write_text(text[:start] + moving + text[end:])
    model = _read(path)
    q = np.stack([np.linspace(-0.5, 0.5, 41), np.linspace(-1.2, 1.2, 41)], axis=-1)
    assert np.any(np.abs(q[:, 1]) > 0.4)
    _, _, g, lengths, _ = _against_opensim(path, q, arms=False)
    assert np.max(np.abs(g.length - lengths)) <= 1e-12
    h = 1e-7
    dq = np.array([0.0, h])
    fd = -(carpus.length(model, q + dq) - carpus.length(model, q - dq)) / (2 * h)
    away = np.abs(np.abs(q[:, 1]) - 0.4) > 2 * h
    assert np.max(np.abs(g.moment_arms[away, :, 1] - fd[away])) <= 1e-8
    spec = read_osim(path)
    spec.muscles[0].path.points[-1].clamped = False  # unclamped, the point runs on
    free = carpus.compile(spec)
    past = np.abs(q[:, 1]) > 0.45
    assert np.min(np.abs(carpus.length(free, q) - g.length)[past]) > 1e-4


# --- bad input ----------------------------------------------------------------------------
def _coupled_xml(loop: bool) -> str:
    body2 = """<Body name="c"><mass>1</mass><inertia>0.1 0.1 0.1 0 0 0</inertia></Body>"""
    joint2 = """<PinJoint name="k">
        <socket_parent_frame>/bodyset/b</socket_parent_frame>
        <socket_child_frame>/bodyset/c</socket_child_frame>
        <coordinates><Coordinate name="r"><range>-1 1</range></Coordinate></coordinates>
      </PinJoint>"""
    con = """<CoordinateCouplerConstraint name="{name}">
        <independent_coordinate_names>{ind}</independent_coordinate_names>
        <dependent_coordinate_name>{dep}</dependent_coordinate_name>
        <coupled_coordinates_function><LinearFunction><coefficients>0.5 0</coefficients></LinearFunction></coupled_coordinates_function>
      </CoordinateCouplerConstraint>"""
    cons = con.format(name="c1", ind="q", dep="r")
    if loop:
        cons += con.format(name="c2", ind="r", dep="q")
    text = _model_xml()
    text = text.replace("</objects></BodySet>", f"{body2}</objects></BodySet>")
    text = text.replace("</PinJoint>\n    </objects></JointSet>", f"</PinJoint>{joint2}</objects></JointSet>")
    return text.replace("<ForceSet>", f"<ConstraintSet><objects>{cons}</objects></ConstraintSet><ForceSet>")


def test_coupler_loop_is_an_error_naming_the_element_and_line(tmp_path):
    p = tmp_path / "ok.osim"
    p.write_text(_coupled_xml(False))
    assert carpus.compile(read_osim(p)).coordinate_names == ("q",)
    p = tmp_path / "loop.osim"
    text = _coupled_xml(True)
    p.write_text(text)
    line = text[: text.index('<CoordinateCouplerConstraint name="c1">')].count("\n") + 1
    with pytest.raises(FileFormatError, match=rf"loop.osim: line {line}: <CoordinateCouplerConstraint "
                                              r"name='c1'>: coordinate couplers form a loop: r <- q <- r"):
        read_osim(p)


def test_path_wrap_over_a_missing_object_is_an_error(tmp_path):
    muscle = """<Thelen2003Muscle name="m">
        <GeometryPath name="path">
          <PathPointSet><objects>
            <PathPoint name="a"><socket_parent_frame>/ground</socket_parent_frame><location>0.1 0 0</location></PathPoint>
            <PathPoint name="z"><socket_parent_frame>/bodyset/b</socket_parent_frame><location>0 0.1 0</location></PathPoint>
          </objects></PathPointSet>
          <PathWrapSet><objects><PathWrap name="pw"><wrap_object>ghost</wrap_object></PathWrap></objects></PathWrapSet>
        </GeometryPath>
        <max_isometric_force>100</max_isometric_force><optimal_fiber_length>0.1</optimal_fiber_length>
        <tendon_slack_length>0.1</tendon_slack_length>
      </Thelen2003Muscle>"""
    text = _model_xml(extra_forces=muscle)
    p = tmp_path / "ghost.osim"
    p.write_text(text)
    line = text[: text.index('<PathWrap name="pw">')].count("\n") + 1
    with pytest.raises(FileFormatError, match=rf"ghost.osim: line {line}: <PathWrap name='pw'>: "
                                              r"path wrap over 'ghost': the model has no wrap object"):
        read_osim(p)
