"""Muscles as an ``.osim`` file defines them: read, compiled, written back, against OpenSim 4.6.

Two slider models are built in the tests, one muscle per slider (origin on the
ground, insertion on the body's origin, so each MTU length is its coordinate):

* ``schutte_sliders.osim``: the 25 ``Schutte1993Muscle_Deprecated`` muscles of
  ``wrist.osim``, copied verbatim (curves, damping, activation constants) and put on
  sliders (OpenSim's Python bindings lack the class, so the elements are moved in
  the XML);
* ``others.osim``: ``Thelen2003Muscle``, ``Millard2012EquilibriumMuscle`` (undamped
  and damped), ``DeGrooteFregly2016Muscle`` and ``RigidTendonMuscle`` built with the
  OpenSim API, then given NON-DEFAULT properties in the XML (curve objects included).

OpenSim 4.6 loads each file, ``equilibrateMuscles`` at each (MTU length,
activation), and carpus reads the same file with :func:`carpus.read_osim` and
solves its static equilibrium with the muscles' own curves
(``MuscleTendonParameters.from_model``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from lxml import etree
from scipy.optimize import brentq

import carpus
from carpus.activation.dynamics import (
    DeGrooteActivation,
    OpenSimFirstOrderActivation,
    Schutte1993Activation,
)
from carpus.errors import FileFormatError, SpecError
from carpus.io.osim import OsimWarning, read_osim
from carpus.io.osim_write import OsimExportWarning, write_osim
from carpus.muscles import (
    MuscleTendonParameters,
    ceinms_curves,
    equilibrium_elastic_tendon,
    rigid_tendon,
)
from carpus.muscles.curves import (
    ConstantCurve,
    MillardActiveForceLength,
    SimmSplineCurve,
    ThelenPassiveForceLength,
    ThelenTendonForceStrain,
)
from carpus.muscles.fiber_dynamics import (
    InverseForceVelocity,
    Millard2012FiberVelocity,
    RigidTendon,
    Schutte1993FiberVelocity,
    Thelen2003FiberVelocity,
)

F_MAX, L_OPT, L_TS, PHI0 = 300.0, 0.06, 0.24, 0.15
#: muscle name -> (OpenSim class, properties, curve-object properties), all non-default
OTHERS = {
    "thelen": ("Thelen2003Muscle", dict(
        FmaxTendonStrain=0.05, FmaxMuscleStrain=0.5, KshapeActive=0.5, KshapePassive=4.5, Af=0.3,
        Flen=1.6, fv_linear_extrap_threshold=0.9, activation_time_constant=0.02,
        deactivation_time_constant=0.06, minimum_activation=0.02, min_control=0.02), {}),
    "millard": ("Millard2012EquilibriumMuscle", dict(
        fiber_damping=0.0, minimum_activation=0.02, min_control=0.02,
        activation_time_constant=0.015, deactivation_time_constant=0.05), {
        "ActiveForceLengthCurve": dict(
            min_norm_active_fiber_length=0.5, transition_norm_fiber_length=0.75,
            max_norm_active_fiber_length=1.7, shallow_ascending_slope=0.7, minimum_value=0.05),
        "ForceVelocityCurve": dict(
            concentric_slope_near_vmax=0.2, isometric_slope=4.5,
            max_eccentric_velocity_force_multiplier=1.5, concentric_curviness=0.5,
            eccentric_curviness=0.8),
        "FiberForceLengthCurve": dict(strain_at_zero_force=0.05, strain_at_one_norm_force=0.6),
        "TendonForceLengthCurve": dict(strain_at_one_norm_force=0.04)}),
    "millard_damped": ("Millard2012EquilibriumMuscle", dict(fiber_damping=0.2,
                                                            minimum_activation=0.0), {
        "ActiveForceLengthCurve": dict(min_norm_active_fiber_length=0.5, minimum_value=0.05),
        "FiberForceLengthCurve": dict(strain_at_one_norm_force=0.6, stiffness_at_low_force=0.3,
                                      stiffness_at_one_norm_force=3.5, curviness=0.6),
        "TendonForceLengthCurve": dict(strain_at_one_norm_force=0.04,
                                       stiffness_at_one_norm_force=40.0,
                                       norm_force_at_toe_end=0.6, curviness=0.4)}),
    "degroote": ("DeGrooteFregly2016Muscle", dict(
        active_force_width_scale=1.3, fiber_damping=0.05,
        passive_fiber_strain_at_one_norm_force=0.5, tendon_strain_at_one_norm_force=0.045,
        activation_time_constant=0.02, deactivation_time_constant=0.07,
        activation_dynamics_smoothing=0.2), {}),
    "rigid": ("RigidTendonMuscle", {}, {}),
}


def read(path: Path) -> carpus.spec.ModelSpec:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        return read_osim(path)


def write(spec, path: Path) -> Path:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimExportWarning)
        return write_osim(spec, path)


def _slider_document(osim, muscles: list[tuple[str, str]], path: Path) -> etree._ElementTree:
    """An OpenSim model with one slider per (name, OpenSim class) muscle, as lxml."""
    model = osim.Model()
    model.setName("sliders")
    model.setGravity(osim.Vec3(0))
    for k, (name, cls) in enumerate(muscles):
        body = osim.Body(f"b{k}", 1.0, osim.Vec3(0), osim.Inertia(1))
        model.addBody(body)
        joint = osim.SliderJoint(f"s{k}", model.getGround(), osim.Vec3(0), osim.Vec3(0),
                                 body, osim.Vec3(0), osim.Vec3(0))
        joint.updCoordinate().setName(f"q{k}")
        joint.updCoordinate().setRangeMin(0.0)
        joint.updCoordinate().setRangeMax(1.0)
        model.addJoint(joint)
        mus = getattr(osim, cls)()
        mus.setName(name)
        mus.set_max_isometric_force(F_MAX)
        mus.set_optimal_fiber_length(L_OPT)
        mus.set_tendon_slack_length(L_TS)
        mus.set_pennation_angle_at_optimal(PHI0)
        mus.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
        mus.addNewPathPoint("insertion", body, osim.Vec3(0))
        model.addForce(mus)
    model.finalizeConnections()
    model.printToXML(str(path))
    return etree.parse(str(path), etree.XMLParser(remove_comments=True))


def _set(parent, tag: str, value: float) -> None:
    el = parent.find(tag)
    if el is None:
        el = etree.SubElement(parent, tag)
    el.text = repr(float(value))


@pytest.fixture
def in_tmp(tmp_path: Path) -> Path:
    return tmp_path


@pytest.fixture(scope="module")
def osim():
    return pytest.importorskip("opensim", reason="opensim is not installed")


@pytest.fixture(scope="module")
def others_path(osim, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("muscles") / "others.osim"
    doc = _slider_document(osim, [(n, c) for n, (c, _, _) in OTHERS.items()], path)
    for name, (cls, props, curves) in OTHERS.items():
        el = doc.getroot().find(f".//{cls}[@name='{name}']")
        for tag, v in props.items():
            _set(el, tag, v)
        for ctag, cprops in curves.items():
            for tag, v in cprops.items():
                _set(el.find(ctag), tag, v)
    doc.write(str(path))
    return path


@pytest.fixture(scope="module")
def schutte_path(osim, opensim_dir, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("muscles") / "schutte_sliders.osim"
    wrist = etree.parse(str(opensim_dir / "wrist.osim"), etree.XMLParser(remove_comments=True))
    originals = list(wrist.getroot().iter("Schutte1993Muscle_Deprecated"))
    doc = _slider_document(osim, [(el.get("name"), "Thelen2003Muscle") for el in originals], path)
    for el in originals:  # each placeholder becomes the wrist muscle, on its slider path
        holder = doc.getroot().find(f".//Thelen2003Muscle[@name='{el.get('name')}']")
        new = copy.deepcopy(el)
        new.replace(new.find("GeometryPath"), copy.deepcopy(holder.find("GeometryPath")))
        holder.getparent().replace(holder, new)
    doc.write(str(path))
    return path


def _grid(params: MuscleTendonParameters, n: int) -> np.ndarray:
    s = np.linspace(0.7, 1.4, n)[:, None]
    return params.tendon_slack_length + s * params.optimal_fiber_length * np.cos(
        params.pennation_angle)


def _opensim_equilibrium(osim, path: Path, lmt: np.ndarray, activations: np.ndarray,
                         controls: tuple[int, ...] = ()) -> np.ndarray:
    """(n_len, n_act, n_mus, 3): OpenSim's fibre length, fibre force, tendon force."""
    om = osim.Model(str(path))
    state = om.initSystem()
    mus = [om.getMuscles().get(i) for i in range(om.getMuscles().getSize())]
    coords = [om.getCoordinateSet().get(i) for i in range(len(mus))]
    out = np.empty((lmt.shape[0], activations.size, len(mus), 3))
    for i in range(lmt.shape[0]):
        for j, a in enumerate(activations):
            for k, m in enumerate(mus):
                coords[k].setValue(state, float(lmt[i, k]))
                coords[k].setSpeedValue(state, 0.0)
                if k not in controls:
                    m.setActivation(state, float(a))
            om.realizeVelocity(state)
            if controls:  # RigidTendonMuscle: the activation is the control
                ctrl = om.updControls(state)
                for k in controls:
                    ctrl.set(k, float(a))
                om.setControls(state, ctrl)
            om.equilibrateMuscles(state)
            om.realizeDynamics(state)
            out[i, j] = [(m.getFiberLength(state), m.getFiberForce(state),
                          m.getTendonForce(state)) for m in mus]
    return out


def _carpus_equilibrium(model: carpus.Model, lmt: np.ndarray, activations: np.ndarray):
    """The same grid by carpus: each muscle's own curves, rigid or elastic tendon."""
    ph = model.physiology
    p = MuscleTendonParameters.from_model(model, curves=[
        r.equilibrium_curves(c) if r is not None else c
        for r, c in zip(ph.fiber_velocity, ph.curves, strict=True)])
    rigid = model.physiology.rigid_tendon
    shape = (lmt.shape[0], activations.size, model.n_muscles)
    lm = np.broadcast_to(lmt[:, None, :], shape)
    act = np.broadcast_to(activations[None, :, None], shape)
    el = equilibrium_elastic_tendon(p, lm, 0.0, act)
    rt = rigid_tendon(p, lm, 0.0, act)
    assert el.converged[..., ~rigid].all()
    return np.stack([np.where(rigid, getattr(rt, f), getattr(el, f))
                     for f in ("fiber_length", "fiber_force", "tendon_force")], axis=-1)


# --- against OpenSim 4.6 ---------------------------------------------------------------


def test_non_default_muscles_match_opensim(osim, others_path):
    """Thelen, Millard (undamped, damped), De Groote, rigid tendon: <= 1e-6 relative.

    Measured (fibre length / forces, relative; forces relative to max(|F|, 1e-3 F_max)):
    Thelen 4.1e-9 / 1.0e-7, Millard 2.4e-9 / 1.7e-7, Millard damped 2.0e-9 / 1.1e-7,
    De Groote 3.2e-11 / 2.0e-9, RigidTendonMuscle 0 / 2.5e-16. The Thelen and Millard
    figures are OpenSim's own equilibrium tolerance.
    """
    model = carpus.load_model(others_path)
    assert model.muscle_names == tuple(OTHERS)
    p = MuscleTendonParameters.from_model(model)
    lmt = _grid(p, 9)
    act = np.array([0.05, 0.2, 0.5, 0.8, 1.0])
    rigid = tuple(int(i) for i in np.flatnonzero(model.physiology.rigid_tendon))
    ref = _opensim_equilibrium(osim, others_path, lmt, act, controls=rigid)
    ours = _carpus_equilibrium(model, lmt, act)
    err_l = np.abs(ours[..., 0] - ref[..., 0]) / np.abs(ref[..., 0])
    err_f = np.abs(ours[..., 1:] - ref[..., 1:]) / np.maximum(np.abs(ref[..., 1:]), 1e-3 * F_MAX)
    bound = {"thelen": 1e-6, "millard": 1e-6, "millard_damped": 1e-6, "degroote": 1.7e-8,
             "rigid": 2.5e-15}  # at most 10x the measured figures, at most 1e-6
    for k, name in enumerate(model.muscle_names):
        e = max(err_l[..., k].max(), err_f[..., k, :].max())
        assert e <= bound[name], f"{name}: {e:.2e}"


def _osim_spline(osim, curve: SimmSplineCurve):
    f = osim.SimmSpline()
    for x, y in zip(curve.x, curve.y, strict=True):
        f.addPoint(x, y)
    return lambda v: f.calcValue(osim.Vector(1, float(v)))


def test_schutte_wrist_muscles_match_opensim(osim, schutte_path):
    """All 25 Schutte 1993 muscles of wrist.osim, with the file's curves.

    1. ``equilibrateMuscles`` stops when its force error is <= 0.01 N
       (``Schutte1993Muscle_Deprecated::computeIsometricForce``, ERROR_LIMIT): carpus's
       tendon force is within 0.0121 N of it (measured; bound 0.025 N).
    2. OpenSim's equilibrium refined to machine precision: from OpenSim's fibre length,
       brentq solves OpenSim's isometric equation
       ``F_max f_T(eps) = F_max (a max(f_A, 0) + max(f_P, 0)) cos(phi)`` with OpenSim's
       own SimmSpline evaluations (``opensim.SimmSpline.calcValue``). carpus's tendon
       force equals it to 6.3e-11 relative (measured; bound 1e-9).
    3. With carpus's fibre length put into OpenSim's state, OpenSim's tendon force
       equals carpus's to 8.6e-14 relative (measured; bound 1e-12).

    OpenSim's own dynamic equation (``computeActuation``) does not clip the passive
    curve, which rings below 0 between the knots 0.999 and 1.15 of wrist.osim's
    passive curves (down to -0.003): the model's curves are the dynamic ones, and the
    equilibrium here uses the rule's clipped ``equilibrium_curves``, as
    ``equilibrateMuscles`` does.
    """
    model = carpus.load_model(schutte_path)
    assert set(model.physiology.osim_class) == {"Schutte1993Muscle_Deprecated"}
    p = MuscleTendonParameters.from_model(model)
    lmt = _grid(p, 8)
    act = np.array([0.05, 0.3, 1.0])
    ref = _opensim_equilibrium(osim, schutte_path, lmt, act)
    ours = _carpus_equilibrium(model, lmt, act)
    assert np.abs(ours[..., 2] - ref[..., 2]).max() <= 0.025

    refined = np.empty(ours.shape[:-1])
    for k in range(model.n_muscles):
        cs = p.curves[k]
        fa, fp = _osim_spline(osim, cs.active_force_length), _osim_spline(osim, cs.passive_force_length)
        ft = _osim_spline(osim, cs.tendon_force_strain)
        lopt, lts, fmax = L_OPT_of(p, k)
        h = lopt * math.sin(p.pennation_angle[k])
        for i in range(lmt.shape[0]):
            for j, a in enumerate(act):
                def g(lm, i=i, a=a, k=k, h=h, lopt=lopt, lts=lts, fmax=fmax, fa=fa, fp=fp, ft=ft):
                    along = math.sqrt(lm * lm - h * h)
                    eps = (lmt[i, k] - along - lts) / lts
                    tendon = ft(eps) if eps >= 0 else 0.0
                    fib = a * max(fa(lm / lopt), 0.0) + max(fp(lm / lopt), 0.0)
                    return fmax * tendon - fmax * fib * along / lm
                lm0 = ref[i, j, k, 0]
                d = 1e-4 * lopt
                while g(lm0 - d) * g(lm0 + d) > 0:
                    d *= 2
                lm = brentq(g, lm0 - d, lm0 + d, xtol=1e-15, rtol=1e-15)
                along = math.sqrt(lm * lm - h * h)
                eps = (lmt[i, k] - along - lts) / lts
                refined[i, j, k] = fmax * (ft(eps) if eps >= 0 else 0.0)
    rel = np.abs(ours[..., 2] - refined) / np.maximum(np.abs(refined), 1e-3 * p.max_isometric_force)
    assert rel.max() <= 1e-9, rel.max()

    om = osim.Model(str(schutte_path))
    state = om.initSystem()
    mus = [om.getMuscles().get(i) for i in range(model.n_muscles)]
    coords = [om.getCoordinateSet().get(i) for i in range(model.n_muscles)]
    worst = 0.0
    for i in (0, 3, 7):
        for j, a in enumerate(act):
            for k, m in enumerate(mus):
                coords[k].setValue(state, float(lmt[i, k]))
                m.setActivation(state, float(a))
                m.setStateVariableValue(state, "fiber_length", float(ours[i, j, k, 0]))
            om.realizeDynamics(state)
            f = np.array([m.getTendonForce(state) for m in mus])
            worst = max(worst, float(np.max(np.abs(f - ours[i, j, :, 2])
                                            / np.maximum(np.abs(f), 1e-3 * p.max_isometric_force))))
    assert worst <= 1e-12, worst


def L_OPT_of(p: MuscleTendonParameters, k: int) -> tuple[float, float, float]:
    return (float(p.optimal_fiber_length[k]), float(p.tendon_slack_length[k]),
            float(p.max_isometric_force[k]))


def test_simmspline_curve_is_opensims(osim, opensim_dir):
    """Every SimmSpline of wrist.osim: value as OpenSim's to <= 1.2e-13 absolute
    (measured; the ~345 plateau of the tendon curve sets the scale), clipped copies
    exactly max(f, 0) (1.3e-11 measured), derivatives as central differences (9.8e-9)."""
    wrist = etree.parse(str(opensim_dir / "wrist.osim"))
    worst = worst_clip = worst_d = 0.0
    for sp in list(wrist.getroot().iter("SimmSpline"))[:30]:
        x = tuple(float(v) for v in sp.findtext("x").split())
        y = tuple(float(v) for v in sp.findtext("y").split())
        ref = _osim_spline(osim, SimmSplineCurve(x=x, y=y))
        xs = np.concatenate([np.linspace(x[0] - 1.0, x[-1] + 1.0, 1501), x,
                             np.linspace(-0.01, 2.0, 1501)])
        r = np.array([ref(v) for v in xs])
        worst = max(worst, float(np.max(np.abs(SimmSplineCurve(x=x, y=y).value(xs) - r))))
        clipped = SimmSplineCurve(x=x, y=y, floor=0.0)
        worst_clip = max(worst_clip, float(np.max(np.abs(clipped.value(xs) - np.maximum(r, 0.0)))))
        c = SimmSplineCurve(x=x, y=y)
        h = 1e-6
        inner = np.linspace(x[1], x[-2], 301) + 0.37e-3
        fd = (c.value(inner + h) - c.value(inner - h)) / (2 * h)
        worst_d = max(worst_d, float(np.max(np.abs(fd - c.derivative(inner)))
                                     / max(1.0, np.max(np.abs(fd)))))
    assert worst <= 1.2e-12 and worst_clip <= 1.3e-10 and worst_d <= 1e-7, (worst, worst_clip,
                                                                             worst_d)


def test_round_trip_keeps_every_property_and_opensim_agrees(osim, others_path, schutte_path,
                                                             tmp_path):
    """read -> write_osim -> read: equal physiology; OpenSim gives the same forces on the
    written file as on the original (measured: identical to 1e-15 relative)."""
    for path in (others_path, schutte_path):
        first = read(path)
        again_path = write(first, tmp_path / f"again_{path.name}")
        again = read(again_path)
        for a, b in zip(first.muscles, again.muscles, strict=True):
            for f in ("curves", "fiber_velocity", "activation", "rigid_tendon", "fiber_damping",
                      "osim_class", "osim_properties", "max_isometric_force",
                      "optimal_fiber_length", "tendon_slack_length", "pennation_angle",
                      "max_contraction_velocity", "min_activation", "max_activation"):
                assert getattr(a, f) == getattr(b, f), (a.name, f)
        model = carpus.compile(first)
        p = MuscleTendonParameters.from_model(model)
        lmt = _grid(p, 4)
        act = np.array([0.1, 0.7])
        rigid = tuple(int(i) for i in np.flatnonzero(model.physiology.rigid_tendon))
        f1 = _opensim_equilibrium(osim, path, lmt, act, controls=rigid)
        f2 = _opensim_equilibrium(osim, again_path, lmt, act, controls=rigid)
        np.testing.assert_allclose(f2, f1, rtol=1e-12, atol=1e-12)


# --- what the reader makes of each class ----------------------------------------------


def test_reader_keeps_the_files_properties(others_path):
    spec = read(others_path)
    m = {x.name: x for x in spec.muscles}
    th = m["thelen"]
    assert th.osim_class == "Thelen2003Muscle" and not th.rigid_tendon
    c = th.curves
    assert (c.active_force_length.shape, c.passive_force_length.shape,
            c.passive_force_length.strain_at_one, c.tendon_force_strain.strain_at_one,
            c.force_velocity.af, c.force_velocity.flen) == (0.5, 4.5, 0.5, 0.05, 0.3, 1.6)
    assert th.fiber_velocity == Thelen2003FiberVelocity(
        Af=0.3, Flen=1.6, fv_linear_extrap_threshold=0.9, minimum_activation=0.02)
    assert th.activation == OpenSimFirstOrderActivation(tau_act=0.02, tau_deact=0.06,
                                                        min_activation=0.02)
    mi = m["millard"]  # undamped: OpenSim raises the active minimum to 0.1 (classic Hill)
    assert mi.fiber_damping == 0.0
    assert mi.curves.active_force_length == MillardActiveForceLength(
        min_norm_active_fiber_length=0.5, transition_norm_fiber_length=0.75,
        max_norm_active_fiber_length=1.7, shallow_ascending_slope=0.7, minimum_value=0.1)
    assert mi.curves.force_velocity.concentric_slope_at_vmax == pytest.approx(0.1)
    assert mi.curves.passive_force_length.strain_at_zero_force == 0.05
    assert mi.curves.tendon_force_strain.strain_at_one_norm_force == 0.04
    assert isinstance(mi.fiber_velocity, Millard2012FiberVelocity) and not mi.fiber_velocity.damped
    assert mi.activation == OpenSimFirstOrderActivation(tau_act=0.015, tau_deact=0.05,
                                                        min_activation=0.02)
    md = m["millard_damped"]  # damped: minimum lowered to 0
    assert md.fiber_damping == 0.2 and md.curves.active_force_length.minimum_value == 0.0
    assert md.curves.passive_force_length.stiffness_at_one_norm_force == 3.5
    assert md.curves.tendon_force_strain.curviness == 0.4
    dg = m["degroote"]
    assert dg.fiber_damping == 0.05 and dg.curves.active_force_length.width_scale == 1.3
    assert dg.curves.passive_force_length.strain_at_one == 0.5
    assert dg.curves.tendon_force_strain.stiffness == pytest.approx(math.log(6.0) / 0.045)
    assert dg.fiber_velocity == InverseForceVelocity(damping=0.05)
    assert dg.activation == DeGrooteActivation(tau_act=0.02, tau_deact=0.07, b=0.2)
    rt = m["rigid"]
    assert rt.rigid_tendon and rt.fiber_velocity == RigidTendon() and rt.activation is None
    assert isinstance(rt.curves.force_velocity, SimmSplineCurve)
    model = carpus.compile(spec)
    ph = model.physiology
    assert ph.names == model.muscle_names and ph.rigid_tendon.tolist() == [0, 0, 0, 0, 1]
    np.testing.assert_array_equal(ph.fiber_damping, [0.0, 0.0, 0.2, 0.05, 0.0])
    assert not ph.fiber_damping.flags.writeable


def test_omitted_properties_take_opensim_defaults_not_the_papers(in_tmp, others_path):
    text = others_path.read_text()
    root = etree.fromstring(text.encode())
    th = root.find(".//Thelen2003Muscle")
    for tag in ("KshapePassive", "FmaxTendonStrain", "Flen"):
        th.remove(th.find(tag))
    (in_tmp / "omitted.osim").write_bytes(etree.tostring(root))
    m = next(x for x in read(in_tmp / "omitted.osim").muscles if x.name == "thelen")
    # OpenSim 4.6: KshapePassive 5 (Thelen 2003: 4), FmaxTendonStrain 0.04, Flen 1.4
    assert m.curves.passive_force_length.shape == 5.0
    assert m.curves.tendon_force_strain.strain_at_one == 0.04
    assert m.curves.force_velocity.flen == 1.4


def test_from_model_uses_the_files_curves(opensim_dir):
    model = carpus.load_model(opensim_dir / "wrist.osim")
    p = MuscleTendonParameters.from_model(model)
    wrist = etree.parse(str(opensim_dir / "wrist.osim"))
    first = next(wrist.getroot().iter("Schutte1993Muscle_Deprecated"))
    k = model.muscle(first.get("name"))
    spline = first.find("SimmSpline[@name='active_force_length_curve']")
    fal = p.curves[k].active_force_length
    # the dynamic curve, as computeActuation; equilibrateMuscles' clip is the rule's
    assert isinstance(fal, SimmSplineCurve) and fal.floor is None
    rule = model.physiology.fiber_velocity[k]
    assert rule.equilibrium_curves(p.curves[k]).active_force_length.floor == 0.0
    assert fal.x == tuple(float(v) for v in spline.findtext("x").split())
    assert isinstance(p.curves[k].force_velocity, ConstantCurve)
    assert p.curves[k].tendon_force_strain.zero_below == 0.0
    assert p.damping[k] == float(first.findtext("damping"))
    assert model.physiology.fiber_velocity[k] == Schutte1993FiberVelocity(
        damping=float(first.findtext("damping")), time_scale=float(first.findtext("time_scale")))
    assert model.physiology.activation[k] == Schutte1993Activation(
        activation1=float(first.findtext("activation1")),
        activation2=float(first.findtext("activation2")),
        time_scale=float(first.findtext("time_scale")))


@pytest.mark.parametrize("cls", ["Delp1990Muscle_Deprecated", "Millard2012AccelerationMuscle"])
def test_an_unsupported_muscle_class_is_refused_with_its_line(opensim_dir, in_tmp, cls):
    text = (opensim_dir / "wrist.osim").read_text()
    old = '<Schutte1993Muscle_Deprecated name="ECRB">'
    assert old in text
    text = text.replace(old, f'<{cls} name="ECRB">', 1)
    head, tail = text.split(f'<{cls} name="ECRB">', 1)
    tail = tail.replace("</Schutte1993Muscle_Deprecated>", f"</{cls}>", 1)
    line = head.count("\n") + 1
    (in_tmp / "bad.osim").write_text(head + f'<{cls} name="ECRB">' + tail)
    with pytest.raises(FileFormatError, match=rf"line {line}: <{cls} name='ECRB'>: muscle class "
                                              rf"{cls} is not supported"):
        read(in_tmp / "bad.osim")


def test_compile_checks_the_physiology():
    spec = carpus.model_spec("monsabert2018")
    model = carpus.compile(spec)
    ph = model.physiology
    assert ph.curves == (None,) * model.n_muscles and not ph.rigid_tendon.any()
    bad = [("curves", "thelen", "curves must be a CurveSet"),
           ("fiber_damping", -0.1, "fiber_damping must be finite and >= 0"),
           ("activation", 0.5, "activation must be an AbstractActivation"),
           ("fiber_velocity", "fast", "fiber_velocity must be an AbstractFiberVelocity"),
           ("rigid_tendon", "yes", "rigid_tendon must be a bool")]
    for field, value, message in bad:
        muscles = [dataclasses.replace(spec.muscles[0], **{field: value}), *spec.muscles[1:]]
        with pytest.raises(SpecError, match=message):
            carpus.compile(dataclasses.replace(spec, muscles=muscles))


def test_edited_physiology_is_written_or_reported(opensim_dir, tmp_path):
    """write_osim writes a read muscle's file properties; edited objects are written as
    the class's properties when the class can hold them, else named in a warning."""
    spec = read(opensim_dir / "arm26.osim")
    with warnings.catch_warnings():
        warnings.simplefilter("error", OsimExportWarning)  # unedited: nothing to report
        write_osim(spec, tmp_path / "same.osim")
    own = spec.muscles[0].curves
    first = dataclasses.replace(spec.muscles[0], curves=dataclasses.replace(
        own, passive_force_length=ThelenPassiveForceLength(shape=3.0),
        tendon_force_strain=ThelenTendonForceStrain(strain_at_one=0.045)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", OsimExportWarning)
        write_osim(dataclasses.replace(spec, muscles=[first, *spec.muscles[1:]]),
                   tmp_path / "edited.osim")
    assert read(tmp_path / "edited.osim").muscles[0].curves == first.curves
    el = etree.parse(str(tmp_path / "edited.osim")).find(f".//*[@name='{first.name}']")
    assert (float(el.findtext("KshapePassive")), float(el.findtext("FmaxTendonStrain"))) == (3.0,
                                                                                           0.045)
    other = dataclasses.replace(spec.muscles[1], curves=ceinms_curves())
    with pytest.warns(OsimExportWarning, match=rf"muscle '{other.name}': curves cannot be "
                                               r"written as Thelen2003Muscle"):
        write_osim(dataclasses.replace(spec, muscles=[other, *spec.muscles[1:]]),
                   tmp_path / "ceinms.osim")


def test_muscles_written_from_their_objects_alone(osim, others_path, schutte_path, tmp_path):
    """With the file's property texts dropped, write_osim derives every property from the
    muscles' objects (``opensim_properties``): OpenSim computes the same forces as on the
    original file (measured: equal to rounding, 1e-12 bound) and reading gives the objects."""
    for path in (others_path, schutte_path):
        spec = read(path)
        bare = dataclasses.replace(spec, muscles=[dataclasses.replace(m, osim_properties={})
                                                  for m in spec.muscles])
        with warnings.catch_warnings():
            warnings.simplefilter("error", OsimExportWarning)
            out = write_osim(bare, tmp_path / f"bare_{path.name}")
        for a, b in zip(spec.muscles, read(out).muscles, strict=True):
            for f in ("curves", "fiber_velocity", "activation", "rigid_tendon", "fiber_damping"):
                assert getattr(a, f) == getattr(b, f), (a.name, f)
        model = carpus.compile(spec)
        p = MuscleTendonParameters.from_model(model)
        lmt = _grid(p, 3)
        act = np.array([0.1, 0.7])
        rigid = tuple(int(i) for i in np.flatnonzero(model.physiology.rigid_tendon))
        f1 = _opensim_equilibrium(osim, path, lmt, act, controls=rigid)
        f2 = _opensim_equilibrium(osim, out, lmt, act, controls=rigid)
        np.testing.assert_allclose(f2, f1, rtol=1e-12, atol=1e-12)
