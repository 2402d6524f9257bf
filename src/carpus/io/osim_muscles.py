"""OpenSim muscle classes -> carpus physiology: :func:`opensim_muscle`.

The one place where an OpenSim muscle's properties become carpus objects: its
:class:`~carpus.muscles.curves.CurveSet`, fibre-velocity rule
(:mod:`carpus.muscles.fiber_dynamics`), activation dynamics
(:mod:`carpus.activation`), rigid-tendon flag and fibre damping. A property the
file omits takes OpenSim 4.6's default (which is not always the paper's: e.g.
``Thelen2003Muscle``'s ``KshapePassive`` is 5 in OpenSim, 4 in Thelen 2003).

Classes (OpenSim 4.6 sources in ``OpenSim/Actuators``):

* ``Schutte1993Muscle_Deprecated``: the three ``SimmSpline`` curves as
  :class:`~carpus.muscles.curves.SimmSplineCurve` as its dynamic equation
  (``computeActuation``) evaluates them (the tendon zero for negative strain;
  active and passive not clipped: the equilibrium's clipping at 0 is
  :meth:`Schutte1993FiberVelocity.equilibrium_curves`), a
  constant force-velocity curve 1 (OpenSim's isometric equilibrium has none; the
  velocity is :class:`Schutte1993FiberVelocity`'s), ``damping``, and
  :class:`Schutte1993Activation` (``activation1``, ``activation2``, ``time_scale``).
* ``Thelen2003Muscle``: :func:`~carpus.muscles.curves.thelen2003_curves` from
  ``FmaxTendonStrain``, ``FmaxMuscleStrain``, ``KshapeActive``, ``KshapePassive``,
  ``Af``, ``Flen``; :class:`Thelen2003FiberVelocity` (``fv_linear_extrap_threshold``,
  ``minimum_activation``, ``maximum_pennation_angle``); :class:`OpenSimFirstOrderActivation`.
* ``Millard2012EquilibriumMuscle``: every property of its four curve objects,
  adjusted as OpenSim finalises the muscle (classic below ``fiber_damping``
  0.001 with an elastic tendon, damped otherwise); :class:`Millard2012FiberVelocity`;
  :class:`OpenSimFirstOrderActivation`.
* ``DeGrooteFregly2016Muscle``: :func:`~carpus.muscles.curves.degroote2016_curves`
  ("opensim") with ``active_force_width_scale``,
  ``passive_fiber_strain_at_one_norm_force``, ``tendon_strain_at_one_norm_force``,
  ``ignore_passive_fiber_force``; ``fiber_damping``; :class:`InverseForceVelocity`;
  :class:`DeGrooteActivation` (``activation_dynamics_smoothing`` as b).
* ``RigidTendonMuscle``: its three ``SimmSpline`` curves (passive clamped to [0, 10]
  as ``calcMuscleLengthInfo``), a rigid tendon, no activation dynamics (OpenSim
  uses the control as the activation).

``ignore_tendon_compliance`` makes the tendon rigid (:class:`RigidTendon`) and
``ignore_activation_dynamics`` leaves the activation dynamics out (None).

Departures
----------
* ``Millard2012AccelerationMuscle`` (fibre mass, a second-order state) is refused,
  not mapped to the equilibrium muscle: its forces differ.
* A ``Schutte1993Muscle_Deprecated`` without a ``passive_force_length_curve``
  (OpenSim then uses ``exp(8 (l~ - 1)) / e^4``) and curves that are not
  ``SimmSpline``\\ s are refused, naming the property.
* Schutte's tendon curve is zero at and below zero strain (OpenSim: below); the
  curves' knots put 0 there in every file we know, so the two agree.
* ``RigidTendonMuscle`` normalises the fibre velocity by the MTU lengthening speed
  without the pennation projection; carpus's rigid tendon projects it. No effect
  in static equilibrium.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from lxml import etree

from carpus.activation.dynamics import (
    AbstractActivation,
    DeGrooteActivation,
    OpenSimFirstOrderActivation,
    Schutte1993Activation,
)
from carpus.errors import CarpusError, FileFormatError
from carpus.muscles import curves as C
from carpus.muscles.fiber_dynamics import (
    AbstractFiberVelocity,
    InverseForceVelocity,
    Millard2012FiberVelocity,
    RigidTendon,
    Schutte1993FiberVelocity,
    Thelen2003FiberVelocity,
)

__all__ = [
    "REFUSED",
    "RIGID_TENDON_DEFAULT_CURVES",
    "SCHUTTE_DEFAULT_CURVES",
    "SUPPORTED",
    "OsimMuscle",
    "opensim_muscle",
]

#: The muscle classes :func:`opensim_muscle` maps.
SUPPORTED = ("Schutte1993Muscle_Deprecated", "Thelen2003Muscle", "Millard2012EquilibriumMuscle",
             "DeGrooteFregly2016Muscle", "RigidTendonMuscle")
#: Muscle classes refused with a reason.
REFUSED = {
    "Millard2012AccelerationMuscle": "it has fibre mass (a second-order fibre state); carpus "
                                     "does not map it to Millard2012EquilibriumMuscle",
}

_PHI_MAX = math.acos(0.1)  # OpenSim's default maximum_pennation_angle

#: OpenSim 4.6's default SimmSpline points (x, y) of ``Schutte1993Muscle_Deprecated``
#: (``constructProperties``): tendon and active curves (the passive default is a formula).
SCHUTTE_DEFAULT_CURVES: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "tendon_force_length_curve": (
        (-10.0, -0.002, -0.001, 0.0, 0.00131, 0.00281, 0.00431, 0.00581, 0.00731, 0.00881,
         0.0103, 0.0118, 0.0123, 9.2, 9.201, 9.202, 20.0),
        (0.0, 0.0, 0.0, 0.0, 0.0108, 0.0257, 0.0435, 0.0652, 0.0915, 0.123, 0.161, 0.208,
         0.227, 345.0, 345.0, 345.0, 345.0)),
    "active_force_length_curve": (
        (-5.307692, -4.307692, -1.923077, -0.884615, -0.269231, 0.230769, 0.461538, 0.52725,
         0.62875, 0.71875, 0.86125, 1.045, 1.2175, 1.43875, 1.5, 1.615385, 2.0, 2.961538,
         3.692308, 5.461538, 9.901902),
        (0.012188, 0.021899, 0.036466, 0.052493, 0.075312, 0.114158, 0.157859, 0.226667,
         0.636667, 0.856667, 0.95, 0.993333, 0.77, 0.246667, 0.193821, 0.133252, 0.072683,
         0.044417, 0.036341, 0.021899, 0.007332)),
}
_PASSIVE_DEFAULT = (
    (-5.0, 0.998, 0.999, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.601, 1.602, 5.0),
    (0.0, 0.0, 0.0, 0.0, 0.035, 0.12, 0.26, 0.55, 1.17, 2.0, 2.0, 2.0, 2.0))
_FV_DEFAULT = (
    (-1.001, -1.0, -0.95, -0.9, -0.85, -0.8, -0.75, -0.7, -0.65, -0.6, -0.55, -0.5, -0.45,
     -0.4, -0.35, -0.3, -0.25, -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3,
     0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0),
    (0.0, 0.0, 0.010417, 0.021739, 0.034091, 0.047619, 0.0625, 0.078947, 0.097222, 0.117647,
     0.140625, 0.166667, 0.196429, 0.230769, 0.270833, 0.318182, 0.375, 0.444444, 0.53125,
     0.642857, 0.791667, 1.0, 1.482014, 1.601571, 1.655791, 1.686739, 1.706751, 1.720753,
     1.731099, 1.739055, 1.745365, 1.75049, 1.754736, 1.758312, 1.761364, 1.763999, 1.766298,
     1.768321, 1.770115, 1.771717, 1.773155, 1.774455))
#: OpenSim 4.6's default SimmSpline points of ``RigidTendonMuscle``.
RIGID_TENDON_DEFAULT_CURVES: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "active_force_length_curve": SCHUTTE_DEFAULT_CURVES["active_force_length_curve"],
    "passive_force_length_curve": _PASSIVE_DEFAULT,
    "force_velocity_curve": _FV_DEFAULT,
}

_MILLARD_CURVES = {
    "ActiveForceLengthCurve": (C.MillardActiveForceLength, (
        "min_norm_active_fiber_length", "transition_norm_fiber_length",
        "max_norm_active_fiber_length", "shallow_ascending_slope", "minimum_value")),
    "ForceVelocityCurve": (C.MillardForceVelocity, (
        "concentric_slope_at_vmax", "concentric_slope_near_vmax", "isometric_slope",
        "eccentric_slope_at_vmax", "eccentric_slope_near_vmax",
        "max_eccentric_velocity_force_multiplier", "concentric_curviness",
        "eccentric_curviness")),
    "FiberForceLengthCurve": (C.MillardPassiveForceLength, (
        "strain_at_zero_force", "strain_at_one_norm_force", "stiffness_at_low_force",
        "stiffness_at_one_norm_force", "curviness")),
    "TendonForceLengthCurve": (C.MillardTendonForceStrain, (
        "strain_at_one_norm_force", "stiffness_at_one_norm_force", "norm_force_at_toe_end",
        "curviness")),
}


@dataclass(frozen=True, slots=True, kw_only=True)
class OsimMuscle:
    """What an OpenSim muscle class and its properties make in carpus.

    Attributes
    ----------
    curves : the muscle's :class:`~carpus.muscles.curves.CurveSet`.
    fiber_velocity : its fibre-velocity rule.
    activation : its activation dynamics, or None (activation = control).
    rigid_tendon : True for an inextensible tendon.
    fiber_damping : normalised fibre damping (1), >= 0.
    """

    curves: C.CurveSet
    fiber_velocity: AbstractFiberVelocity
    activation: AbstractActivation | None
    rigid_tendon: bool
    fiber_damping: float

    def spec_fields(self) -> dict[str, Any]:
        """These five fields by name: the keywords of :class:`~carpus.spec.MuscleSpec`
        that they fill (the same names there)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


Fail = Callable[[Any, str], Exception]


class _Props:
    """Typed access to the property elements of one muscle element."""

    def __init__(self, el: Any, fail: Fail) -> None:
        self.el = el
        self.fail = fail

    def child(self, tag: str) -> Any:
        return self.el.find(tag)

    def number(self, tag: str, default: float, parent: Any = None) -> float:
        holder = self.el if parent is None else parent
        child = holder.find(tag)
        if child is None or child.text is None or not child.text.strip():
            return float(default)
        try:
            v = float(child.text)
        except ValueError:
            raise self.fail(child, f"<{tag}> must be a number; got {child.text.strip()!r}") from None
        if not math.isfinite(v):
            raise self.fail(child, f"<{tag}> must be finite; got {child.text.strip()!r}")
        return v

    def optional(self, tag: str, parent: Any) -> float | None:
        child = parent.find(tag)
        if child is None or child.text is None or not child.text.strip():
            return None
        return self.number(tag, 0.0, parent)

    def flag(self, tag: str, default: bool) -> bool:
        child = self.el.find(tag)
        if child is None or child.text is None or not child.text.strip():
            return default
        t = child.text.strip().lower()
        if t not in ("true", "false"):
            raise self.fail(child, f"<{tag}> must be true or false; got {child.text.strip()!r}")
        return t == "true"

    def spline(self, name: str, default: tuple[tuple[float, ...], tuple[float, ...]] | None,
               **clip: Any) -> C.SimmSplineCurve:
        found = [c for c in self.el if c.get("name") == name or c.tag == name]
        if not found:
            if default is None:
                raise self.fail(self.el, f"<{name}> is missing; OpenSim's default for it (a "
                                         "formula, not a curve) is not supported")
            return C.SimmSplineCurve(x=default[0], y=default[1], name=name, **clip)
        el = found[0]
        if el.tag == name:  # <name><SimmSpline>...</SimmSpline></name>
            inner = list(el)
            if len(inner) != 1:
                raise self.fail(el, f"<{name}> must hold one function")
            el = inner[0]
        if el.tag != "SimmSpline":
            raise self.fail(el, f"{name}: only SimmSpline curves are supported; got {el.tag}")
        try:
            x = tuple(float(v) for v in (el.findtext("x") or "").split())
            y = tuple(float(v) for v in (el.findtext("y") or "").split())
            return C.SimmSplineCurve(x=x, y=y, name=name, **clip)
        except (ValueError, CarpusError) as exc:
            raise self.fail(el, f"{name}: {exc}") from None


def _activation(p: _Props, tau_act: float, tau_deact: float,
                make: Callable[[float, float], AbstractActivation]) -> AbstractActivation | None:
    if p.flag("ignore_activation_dynamics", False):
        return None
    return make(p.number("activation_time_constant", tau_act),
                p.number("deactivation_time_constant", tau_deact))


def _schutte(p: _Props) -> OsimMuscle:
    d = SCHUTTE_DEFAULT_CURVES
    curves = C.CurveSet(
        active_force_length=p.spline("active_force_length_curve",
                                     d["active_force_length_curve"]),
        passive_force_length=p.spline("passive_force_length_curve", None),
        force_velocity=C.ConstantCurve(level=1.0),
        tendon_force_strain=p.spline("tendon_force_length_curve",
                                     d["tendon_force_length_curve"], zero_below=0.0),
        family="schutte1993")
    damping = p.number("damping", 0.1)
    time_scale = p.number("time_scale", 0.1)
    return OsimMuscle(
        curves=curves,
        fiber_velocity=(RigidTendon() if p.flag("ignore_tendon_compliance", False) else
                        Schutte1993FiberVelocity(damping=damping, time_scale=time_scale)),
        activation=Schutte1993Activation(activation1=p.number("activation1", 7.667),
                                         activation2=p.number("activation2", 1.459854),
                                         time_scale=time_scale),
        rigid_tendon=p.flag("ignore_tendon_compliance", False),
        fiber_damping=damping)


def _thelen(p: _Props) -> OsimMuscle:
    af, flen = p.number("Af", 0.25), p.number("Flen", 1.4)
    a_min = p.number("minimum_activation", 0.01)
    curves = C.thelen2003_curves(
        tendon_strain_at_one=p.number("FmaxTendonStrain", 0.04),
        active_shape=p.number("KshapeActive", 0.45),
        passive_shape=p.number("KshapePassive", 5.0),
        passive_strain_at_one=p.number("FmaxMuscleStrain", 0.6), af=af, flen=flen)
    rigid = p.flag("ignore_tendon_compliance", False)
    fvel: AbstractFiberVelocity = RigidTendon() if rigid else Thelen2003FiberVelocity(
        Af=af, Flen=flen, fv_linear_extrap_threshold=p.number("fv_linear_extrap_threshold", 0.95),
        minimum_activation=a_min,
        maximum_pennation_angle=p.number("maximum_pennation_angle", _PHI_MAX))
    return OsimMuscle(
        curves=curves, fiber_velocity=fvel,
        activation=_activation(p, 0.015, 0.050, lambda ta, td: OpenSimFirstOrderActivation(
            tau_act=ta, tau_deact=td, min_activation=a_min)),
        rigid_tendon=rigid, fiber_damping=0.0)


def _millard_curve(p: _Props, tag: str) -> Any:
    cls, names = _MILLARD_CURVES[tag]
    el = p.child(tag)
    if el is None:
        return cls()
    kw = {}
    for n in names:
        v = p.optional(n, el)
        if v is not None:
            kw[n] = v
    try:
        return cls(**kw)
    except CarpusError as exc:
        raise p.fail(el, str(exc)) from None


def _millard(p: _Props) -> OsimMuscle:
    raw_damping = p.number("fiber_damping", 0.1)
    damping = raw_damping if raw_damping >= 0.001 else 0.0  # OpenSim's switch
    rigid = p.flag("ignore_tendon_compliance", False)
    variant = "classic" if (not rigid and damping == 0.0) else "damped"
    fal = _millard_curve(p, "ActiveForceLengthCurve")
    fv = _millard_curve(p, "ForceVelocityCurve")
    curves = C.millard2012_curves(
        variant, active_force_length=fal, force_velocity=fv,
        fiber_force_length=_millard_curve(p, "FiberForceLengthCurve"),
        tendon_force_length=_millard_curve(p, "TendonForceLengthCurve"))
    a_min = p.number("minimum_activation", 0.01)
    if variant == "damped":
        a_min = min(max(a_min, 0.0), 1.0)
    fvel: AbstractFiberVelocity = RigidTendon() if rigid else \
        Millard2012FiberVelocity.from_force_velocity(
            fv, fiber_damping=damping, minimum_activation=a_min,
            maximum_pennation_angle=p.number("maximum_pennation_angle", _PHI_MAX),
            min_norm_active_fiber_length=fal.min_norm_active_fiber_length)
    return OsimMuscle(
        curves=curves, fiber_velocity=fvel,
        activation=_activation(p, 0.01, 0.04, lambda ta, td: OpenSimFirstOrderActivation(
            tau_act=ta, tau_deact=td, min_activation=a_min)),
        rigid_tendon=rigid, fiber_damping=damping)


def _degroote(p: _Props) -> OsimMuscle:
    curves = C.degroote2016_curves(
        "opensim",
        active_force_width_scale=p.number("active_force_width_scale", 1.0),
        passive_fiber_strain_at_one_norm_force=p.number("passive_fiber_strain_at_one_norm_force",
                                                        0.6),
        tendon_strain_at_one_norm_force=p.number("tendon_strain_at_one_norm_force", 0.049),
        ignore_passive_fiber_force=p.flag("ignore_passive_fiber_force", False))
    damping = p.number("fiber_damping", 0.0)
    rigid = p.flag("ignore_tendon_compliance", False)
    smoothing = p.number("activation_dynamics_smoothing", 0.1)
    return OsimMuscle(
        curves=curves,
        fiber_velocity=RigidTendon() if rigid else InverseForceVelocity(damping=damping),
        activation=_activation(p, 0.015, 0.060, lambda ta, td: DeGrooteActivation(
            tau_act=ta, tau_deact=td, b=smoothing)),
        rigid_tendon=rigid, fiber_damping=damping)


def _rigid(p: _Props) -> OsimMuscle:
    d = RIGID_TENDON_DEFAULT_CURVES
    curves = C.CurveSet(
        active_force_length=p.spline("active_force_length_curve", d["active_force_length_curve"]),
        passive_force_length=p.spline("passive_force_length_curve",
                                      d["passive_force_length_curve"], floor=0.0, ceiling=10.0),
        force_velocity=p.spline("force_velocity_curve", d["force_velocity_curve"]),
        tendon_force_strain=C.ThelenTendonForceStrain(),  # unused: the tendon is rigid
        family="rigid_tendon")
    return OsimMuscle(curves=curves, fiber_velocity=RigidTendon(), activation=None,
                      rigid_tendon=True, fiber_damping=0.0)


_BUILDERS: Mapping[str, Callable[[_Props], OsimMuscle]] = {
    "Schutte1993Muscle_Deprecated": _schutte,
    "Thelen2003Muscle": _thelen,
    "Millard2012EquilibriumMuscle": _millard,
    "DeGrooteFregly2016Muscle": _degroote,
    "RigidTendonMuscle": _rigid,
}


def opensim_muscle(el: Any, fail: Fail) -> OsimMuscle:
    """The carpus physiology of the OpenSim muscle element ``el`` (an lxml element).

    Parameters
    ----------
    el : the muscle element; its tag is the OpenSim class (one of :data:`SUPPORTED`).
    fail : ``fail(element, message)`` returns the exception to raise (the reader's,
        naming the file, line and element).

    Raises
    ------
    FileFormatError (from ``fail``)
        For an unsupported class (its name and line), a property that is not a
        number, or curve parameters that the curve classes reject.
    """
    if el.tag in REFUSED:
        raise fail(el, f"muscle class {el.tag} is not supported: {REFUSED[el.tag]}")
    builder = _BUILDERS.get(el.tag)
    if builder is None:
        raise fail(el, f"muscle class {el.tag} is not supported (supported: "
                       f"{', '.join(SUPPORTED)})")
    try:
        return builder(_Props(el, fail))
    except FileFormatError:
        raise
    except CarpusError as exc:
        raise fail(el, str(exc)) from None


# --- the inverse: carpus objects -> OpenSim property elements ----------------------------
def _text(v: float | bool) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return format(float(v), ".17g")


def _leaf(tag: str, value: float | bool, name: str | None = None) -> Any:
    el = etree.Element(tag, **({"name": name} if name else {}))
    el.text = _text(value)
    return el


def _spline_el(name: str, curve: Any) -> Any:
    el = etree.Element("SimmSpline", name=name)
    etree.SubElement(el, "x").text = " ".join(_text(v) for v in curve.x)
    etree.SubElement(el, "y").text = " ".join(_text(v) for v in curve.y)
    return el


def _activation_props(activation: AbstractActivation | None, make: type) -> list[Any]:
    if activation is None:
        return [_leaf("ignore_activation_dynamics", True)]
    if not isinstance(activation, make):
        return []
    out = [_leaf("ignore_activation_dynamics", False),
           _leaf("activation_time_constant", activation.tau_act),
           _leaf("deactivation_time_constant", activation.tau_deact)]
    if isinstance(activation, OpenSimFirstOrderActivation):
        out.append(_leaf("minimum_activation", activation.min_activation))
    if isinstance(activation, DeGrooteActivation):
        out.append(_leaf("activation_dynamics_smoothing", activation.b))
    return out


def opensim_properties(osim_class: str, *, curves: C.CurveSet | None, fiber_velocity: Any,
                       activation: AbstractActivation | None, rigid_tendon: bool,
                       fiber_damping: float) -> list[Any]:
    """OpenSim property elements (lxml) expressing carpus's objects for ``osim_class``.

    The inverse of :func:`opensim_muscle`, best effort: an object of a type the class
    cannot hold contributes nothing (the caller reads the written element back with
    :func:`opensim_muscle` to see what OpenSim will use). Millard curves are written
    as carpus holds them, i.e. after OpenSim's classic / damped adjustment, which
    OpenSim applies again identically.
    """
    props: list[Any] = [_leaf("ignore_tendon_compliance", bool(rigid_tendon))]
    if osim_class in ("Thelen2003Muscle", "Millard2012EquilibriumMuscle"):
        props += _activation_props(activation, OpenSimFirstOrderActivation)
    elif osim_class == "DeGrooteFregly2016Muscle":
        props += _activation_props(activation, DeGrooteActivation)
    fv = fiber_velocity
    if osim_class == "Thelen2003Muscle":
        if curves is not None:
            fal, fpe, fvc, fse = (curves.active_force_length, curves.passive_force_length,
                                  curves.force_velocity, curves.tendon_force_strain)
            if isinstance(fal, C.ThelenActiveForceLength):
                props.append(_leaf("KshapeActive", fal.shape))
            if isinstance(fpe, C.ThelenPassiveForceLength):
                props += [_leaf("KshapePassive", fpe.shape),
                          _leaf("FmaxMuscleStrain", fpe.strain_at_one)]
            if isinstance(fse, C.ThelenTendonForceStrain):
                props.append(_leaf("FmaxTendonStrain", fse.strain_at_one))
            if isinstance(fvc, C.ThelenForceVelocity):
                props += [_leaf("Af", fvc.af), _leaf("Flen", fvc.flen)]
        if isinstance(fv, Thelen2003FiberVelocity):
            props += [_leaf("fv_linear_extrap_threshold", fv.fv_linear_extrap_threshold),
                      _leaf("maximum_pennation_angle", fv.maximum_pennation_angle)]
    elif osim_class == "Millard2012EquilibriumMuscle":
        props.append(_leaf("fiber_damping", fiber_damping))
        if isinstance(fv, Millard2012FiberVelocity):
            props.append(_leaf("maximum_pennation_angle", fv.maximum_pennation_angle))
        if curves is not None:
            objs = {"ActiveForceLengthCurve": curves.active_force_length,
                    "ForceVelocityCurve": curves.force_velocity,
                    "FiberForceLengthCurve": curves.passive_force_length,
                    "TendonForceLengthCurve": curves.tendon_force_strain}
            for tag, obj in objs.items():
                cls, names = _MILLARD_CURVES[tag]
                if type(obj) is not cls:
                    continue
                el = etree.Element(tag, name=tag)
                for n in names:
                    v = getattr(obj, n)
                    if v is not None:
                        el.append(_leaf(n, v))
                props.append(el)
    elif osim_class == "DeGrooteFregly2016Muscle":
        props.append(_leaf("fiber_damping", fiber_damping))
        if curves is not None:
            fal, fpe, fse = (curves.active_force_length, curves.passive_force_length,
                             curves.tendon_force_strain)
            if isinstance(fal, C.DeGrooteActiveForceLength):
                props.append(_leaf("active_force_width_scale", fal.width_scale))
            if isinstance(fpe, C.ConstantCurve) and fpe.level == 0.0:
                props.append(_leaf("ignore_passive_fiber_force", True))
            elif isinstance(fpe, C.DeGrootePassiveForceLength):
                props += [_leaf("ignore_passive_fiber_force", False),
                          _leaf("passive_fiber_strain_at_one_norm_force", fpe.strain_at_one)]
            if isinstance(fse, C.DeGrooteTendonForceStrain):
                props.append(_leaf("tendon_strain_at_one_norm_force",
                                   math.log((1.0 + fse.c3) / fse.c1) / fse.stiffness))
    elif osim_class in ("Schutte1993Muscle_Deprecated", "RigidTendonMuscle"):
        if osim_class == "Schutte1993Muscle_Deprecated":
            props.append(_leaf("damping", fiber_damping))
            if isinstance(activation, Schutte1993Activation):
                props += [_leaf("activation1", activation.activation1),
                          _leaf("activation2", activation.activation2),
                          _leaf("time_scale", activation.time_scale)]
        if curves is not None:
            roles = {"active_force_length_curve": curves.active_force_length,
                     "passive_force_length_curve": curves.passive_force_length}
            if osim_class == "Schutte1993Muscle_Deprecated":
                roles["tendon_force_length_curve"] = curves.tendon_force_strain
            else:
                roles["force_velocity_curve"] = curves.force_velocity
            props += [_spline_el(n, c) for n, c in roles.items()
                      if isinstance(c, C.SimmSplineCurve)]
    return props
