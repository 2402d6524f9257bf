"""The 2-DoF, 7-muscle cadaver wrist of Goislard de Monsabert et al. 2018.

Goislard de Monsabert B, Edwards D, Shah D, Kedgley A (2018). Importance of
consistent datasets in musculoskeletal modelling: a study of the hand and wrist.
Ann Biomed Eng 46(1):71-85. Data: Tables 1-7 of the paper, shipped as
``carpus/models/data/monsabert2018_*.csv`` (reconstruction in spec section 3).

Frames and conventions
----------------------
Everything is expressed in the specimen's ISB ulna frame (left forearm,
reference posture): +X radial, +Y proximal, +Z palmar. The forearm (humerus,
ulna and radius rigidly joined) is the ground segment ``forearm``; the hand
(MC1-MC5) is the segment ``hand``, joined to the forearm by two hinges on the
functional axes of Table 4, flexion-extension first (radius → FE → RUD → MC3).

Coordinates follow the carpus convention shared with OpenSim's wrist models:
``flexion`` (+ = palmar flexion) and ``deviation`` (+ = ulnar deviation). Table 1
(and the printed RUD axis) count radial deviation as positive; the RUD hinge axis
and the passive-moment branches are converted where they are read here.

Departures from the published model
-----------------------------------
* Table 7 gives cylinder points in a frame the paper does not name. They are read
  as ulna-frame axes with the origin at the lateral epicondyle LE (spec 3.4,
  about 80 % confidence); ``cylinder_origin`` overrides the offset.
* Both cylinders of a muscle are active at every angle and the more constraining
  wrap wins (spec 3.12.2), with a fixed side per cylinder: every tendon passes
  dorsal of its C_flex and palmar of its C_ext (spec 3.12.1). ``wrap_rule="switch"``
  gives the paper's literal rule (C_flex in flexion, C_ext in extension);
  ``wrap_rule="opensim"`` computes the same cylinders with OpenSim's rules instead
  (:mod:`carpus.models.opensim_rules`), so that the ``.osim`` export agrees with carpus.
* Hand inertia: the paper's regression (ref. 30) is unknown; de Leva 1996 male
  proportions scaled to the specimen are the documented default (spec 3.6).
* Passive-moment ``k`` of Table 1 is applied per radian (spec 3.7).
* Tendon slack lengths: Table 6's tendon lengths do not fit these paths (at neutral
  the path exceeds ``l_ts + l_opt cos φ0`` by up to 87 mm, PL), so by default
  ``l_ts`` is refitted to the model's own paths (:func:`fit_tendon_slack_lengths`,
  shipped as ``monsabert2018_fitted_tendon_slack.csv``); ``mtu_parameters="paper"``
  restores Table 6. F_max, l_opt and φ0 stay the paper's.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, replace
from importlib import resources
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from carpus._deprecated import renamed
from carpus.compiler import compile
from carpus.dynamics.passive import ExponentialBranch, MonsabertPassiveMoment
from carpus.errors import SpecError
from carpus.geometry.paths import length
from carpus.models.opensim_rules import with_opensim_wraps
from carpus.spec import (
    CoordinateSpec,
    FrameSpec,
    HingeSpec,
    MarkerSpec,
    ModelSpec,
    MuscleSpec,
    PathCondition,
    PathPointSpec,
    PointPathSpec,
    PostureSpec,
    SegmentSpec,
    WrapCylinderSpec,
    WrapSpec,
)

__all__ = [
    "MTU_PARAMETERS",
    "PAPER_RANGE_DEG",
    "Monsabert2018Settings",
    "fit_tendon_slack_lengths",
    "fitted_tendon_slack_table",
    "joint_centre",
    "monsabert2018_spec",
    "read_table",
]

MM = 1e-3
FOREARM_BONES = ("HUM", "ULN", "RAD")
HAND_BONES = ("MC1", "MC2", "MC3", "MC5")
SIGMA_MAX = 35.0e4  # N/m^2 (35 N/cm^2), Monsabert 2018
LATERAL_EPICONDYLE_MM = (0.0, 274.4, -34.0)
MTU_PARAMETERS = ("fitted", "paper")
PAPER_RANGE_DEG = {"flexion": (-50.0, 50.0), "deviation": (-15.0, 15.0)}  # the paper's Results
FIT_STEP_DEG = 1.0
FITTED_TABLE = "monsabert2018_fitted_tendon_slack"
CITATION = (
    "Goislard de Monsabert B, Edwards D, Shah D, Kedgley A (2018). Importance of consistent "
    "datasets in musculoskeletal modelling: a study of the hand and wrist. "
    "Ann Biomed Eng 46(1):71-85."
)


def read_table(name: str) -> list[dict[str, str]]:
    """Rows of a packaged data file ``carpus/models/data/<name>.csv``.

    Lines starting with ``#`` (a header comment naming a table's origin) are skipped.
    """
    path = resources.files("carpus.models") / "data" / f"{name}.csv"
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def _mm(row: dict[str, str], *keys: str) -> NDArray[np.float64]:
    return np.array([float(row[k]) for k in keys]) * MM


@dataclass(frozen=True, slots=True, kw_only=True)
class Monsabert2018Settings:
    """Configurable choices the paper left open (all documented defaults).

    Attributes
    ----------
    wrap_rule : "both", "switch" or "opensim"
        "both" (default, spec 3.12.2): both cylinders always active, longest path
        wins. "switch": C_flex for flexion >= 0, C_ext for flexion <= 0. "opensim":
        the cylinders as OpenSim ``WrapCylinder`` objects (quadrant on the carpus side,
        C_flex then C_ext), wrapped by OpenSim's rules; this is what the model's
        ``.osim`` export computes in OpenSim.
    cylinder_origin : (3,) m
        Origin of the Table-7 frame in the ulna frame; default the lateral epicondyle.
    hinge_order : tuple of str
        Order of the two hinges from the radius; default ``("flexion", "deviation")``.
    rud_through_joint_centre : bool
        Put the RUD hinge through O_w instead of the Table-4 point (spec 3.12.3).
    sigma_max : float
        Maximal muscle stress (N/m^2); F_max = sigma_max * PCSA.
    body_mass : float
        kg, for the de Leva hand mass (0.61 %).
    mtu_parameters : "fitted" or "paper"
        Tendon slack lengths. "fitted" (default): refitted to the model's own paths by
        the rule of :func:`fit_tendon_slack_lengths` (the fibre at l_opt, rigid tendon,
        in the middle of each muscle's length range over the paper's FE -50..50°,
        RUD -15..15°), read from ``monsabert2018_fitted_tendon_slack.csv``. "paper":
        Table 6's tendon lengths, which leave the fibres far too long (ECRB over
        2 F_max at half activation). F_max, l_opt and φ0 are the paper's either way.
    """

    wrap_rule: Literal["both", "switch", "opensim"] = "both"
    cylinder_origin: tuple[float, float, float] = tuple(v * MM for v in LATERAL_EPICONDYLE_MM)  # type: ignore[assignment]
    hinge_order: tuple[str, str] = ("flexion", "deviation")
    rud_through_joint_centre: bool = False
    sigma_max: float = SIGMA_MAX
    body_mass: float = 115.0
    mtu_parameters: Literal["fitted", "paper"] = "fitted"

    def __post_init__(self) -> None:
        def fail(name: str, expected: str) -> SpecError:
            return SpecError(f"monsabert2018: {name} must be {expected}; got {getattr(self, name)!r}")

        if self.wrap_rule not in ("both", "switch", "opensim"):
            raise fail("wrap_rule", "'both', 'switch' or 'opensim'")
        if self.mtu_parameters not in MTU_PARAMETERS:
            raise fail("mtu_parameters", "'fitted' or 'paper'")
        if not isinstance(self.rud_through_joint_centre, bool | np.bool_):
            raise fail("rud_through_joint_centre", "true or false")
        for name in ("sigma_max", "body_mass"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.number) \
                    or not (np.isfinite(value) and value > 0):
                raise fail(name, "a finite number > 0")
            object.__setattr__(self, name, float(value))
        origin = self.cylinder_origin
        if isinstance(origin, str) or np.ndim(origin) != 1 or len(origin) != 3 or not all(
                isinstance(v, int | float | np.number) and not isinstance(v, bool) and np.isfinite(v)
                for v in origin):
            raise fail("cylinder_origin", "three finite numbers (m)")
        object.__setattr__(self, "cylinder_origin", tuple(float(v) for v in origin))
        order = self.hinge_order
        if isinstance(order, str) or sorted(map(str, order)) != ["deviation", "flexion"]:
            raise fail("hinge_order", "flexion and deviation in some order")
        object.__setattr__(self, "hinge_order", tuple(order))


def _landmarks() -> dict[str, NDArray[np.float64]]:
    return {r["landmark"]: _mm(r, "x_mm", "y_mm", "z_mm") for r in read_table("monsabert2018_landmarks")}


def radius_frame(lm: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
    """ISB radius axes (rows x_r palmar, y_r proximal, z_r ulnar) from Table 3 (spec 3.1)."""
    y = lm["LE"] - lm["RS"]
    y /= np.linalg.norm(y)
    x = np.cross(lm["RS"] - lm["US"], lm["LE"] - lm["US"])
    x /= np.linalg.norm(x)
    if x[2] < 0:  # palmar is +Z in the ulna frame
        x = -x
    z = np.cross(x, y)
    return np.array([x, y, z])


def joint_centre(lm: dict[str, NDArray[np.float64]], fe_point: NDArray[np.float64],
                 fe_axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """O_w: the FE axis met by the plane through mid-styloid MS normal to z_r (m)."""
    z_r = radius_frame(lm)[2]
    ms = 0.5 * (lm["RS"] + lm["US"])
    t = (ms - fe_point) @ z_r / (fe_axis @ z_r)
    return fe_point + t * fe_axis


def _hand_inertia(
    mass: float, com_frac: float, o_w: NDArray[np.float64], mc3h: NDArray[np.float64],
    fe_axis: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """de Leva 1996 male hand: CoM at 79 % of O_w→MC3h, radii of gyration 62.8/51.3/40.1 %."""
    seg = mc3h - o_w
    length = float(np.linalg.norm(seg))
    e_long = seg / length
    e_fe = fe_axis - (fe_axis @ e_long) * e_long
    e_fe /= np.linalg.norm(e_fe)
    e_ap = np.cross(e_long, e_fe)
    inertia = mass * length**2 * (
        0.628**2 * np.outer(e_ap, e_ap) + 0.513**2 * np.outer(e_fe, e_fe)
        + 0.401**2 * np.outer(e_long, e_long)
    )
    return o_w + com_frac * seg, inertia


def _segment_of(bone: str) -> str:
    if bone in FOREARM_BONES:
        return "forearm"
    if bone in HAND_BONES:
        return "hand"
    raise SpecError(f"monsabert2018_muscle_points.csv: unknown segment {bone!r}")


def monsabert2018_spec(options: Monsabert2018Settings | None = None) -> ModelSpec:
    """The editable spec of the Monsabert 2018 wrist (SI units, radians).

    Parameters
    ----------
    options : Monsabert2018Settings, optional
        The choices the paper did not state; defaults as documented there.

    Returns
    -------
    ModelSpec
        Segments ``forearm`` (ground) and ``hand``; coordinates ``flexion`` and
        ``deviation``; muscles FCU, FCR, PL, ECU, ECRL, ECRB, APL; 14 cylinders;
        markers for the Table-3 landmarks and the joint centre ``O_w``.

    Departures from the published model
    -----------------------------------
    Besides those of the module docstring (frame of Table 7, wrap rule, hand inertia,
    passive-moment units), the tendon slack lengths are not Table 6's by default.
    Table 6's measured tendon lengths do not fit this model's paths: at neutral the
    path length exceeds ``l_ts + l_opt cos φ0`` by FCR 57, PL 87, ECU 24, ECRL 66,
    ECRB 67 and APL 47 mm (FCU -0.5 mm), so every muscle but FCU works far past its
    optimal length; with Thelen 2003 curves and an elastic tendon ECRB pulls over
    2 F_max at half activation and PL's passive force alone reaches 5.6 F_max over
    the paper's range. With ``mtu_parameters="fitted"`` (the default) each muscle's
    ``l_ts`` is set so that a rigid-tendon fibre sits at l_opt in the middle of its
    length range over the paper's range (FE -50..50°, RUD -15..15°, 1° grid):
    ``l_ts = (L_min + L_max) / 2 - l_opt cos φ0`` (:func:`fit_tendon_slack_lengths`).
    F_max, l_opt (Table 6's fibre length) and φ0 are kept. With the fitted values and
    Thelen 2003, Millard 2012 or De Groote 2016 curves with an elastic tendon, no
    passive force exceeds 5.6 % of F_max and no force at full activation 0.96 F_max
    over that range. The model's ``curve_family`` tag, "monsabert2018", names no
    curve set (the paper bounds forces by σ_max·PCSA and uses no force-length
    curves); the fit itself uses none, and the checks use ``thelen2003``, the family
    of the ``Thelen2003Muscle`` the ``.osim`` export writes. The fit was made on the
    default geometry; other geometry options keep the same ``l_ts``, and still meet
    those bounds (measured with Thelen 2003: passive <= 4.9 % of F_max, full activation
    <= 0.96 F_max for ``wrap_rule`` "switch" and "opensim", ``rud_through_joint_centre``
    and the other hinge order); :func:`fit_tendon_slack_lengths` refits for them.
    """
    opt = options or Monsabert2018Settings()
    lm = _landmarks()
    axes = {r["motion"]: r for r in read_table("monsabert2018_joint_axes")}
    fe_axis = np.array([float(axes["FE"][k]) for k in ("axis_x", "axis_y", "axis_z")])
    fe_axis /= np.linalg.norm(fe_axis)
    fe_point = _mm(axes["FE"], "point_x_mm", "point_y_mm", "point_z_mm")
    rud_printed = np.array([float(axes["RUD"][k]) for k in ("axis_x", "axis_y", "axis_z")])
    rud_axis = -rud_printed / np.linalg.norm(rud_printed)  # printed: + = radial; carpus: + = ulnar
    rud_point = _mm(axes["RUD"], "point_x_mm", "point_y_mm", "point_z_mm")
    o_w = joint_centre(lm, fe_point, fe_axis)
    if opt.rud_through_joint_centre:
        rud_point = o_w
    hinges = {
        "flexion": HingeSpec("flexion", tuple(fe_axis), tuple(fe_point)),
        "deviation": HingeSpec("deviation", tuple(rud_axis), tuple(rud_point)),
    }
    hand_mass = 0.0061 * opt.body_mass
    com, inertia = _hand_inertia(hand_mass, 0.79, o_w, lm["MC3h"], fe_axis)
    segments = [
        SegmentSpec("forearm", None),
        SegmentSpec(
            "hand",
            "forearm",
            hinges=[hinges[n] for n in opt.hinge_order],
            mass=hand_mass,
            com=tuple(com),
            inertia=tuple(map(tuple, inertia)),
        ),
    ]
    coordinates = [
        CoordinateSpec("flexion", (np.deg2rad(-90.0), np.deg2rad(90.0)), 0.0,
                       description="+ = palmar flexion, about the Table-4 FE axis"),
        CoordinateSpec("deviation", (np.deg2rad(-30.0), np.deg2rad(40.0)), 0.0,
                       description="+ = ulnar deviation, about the Table-4 RUD axis (sign flipped)"),
    ]

    origin = np.asarray(opt.cylinder_origin, dtype=float)
    palmar = np.array([0.0, 0.0, 1.0])
    cylinders: list[WrapCylinderSpec] = []
    by_muscle: dict[str, list[str]] = {}
    for r in read_table("monsabert2018_wrap_cylinders"):
        kind = "flex" if "flex" in r["cylinder"] else "ext"
        name = f"{r['muscle']}_{kind}"
        axis = tuple(float(r[k]) for k in ("axis_x", "axis_y", "axis_z"))
        cylinders.append(
            WrapCylinderSpec(
                name=name,
                segment="forearm",
                point=tuple(_mm(r, "px_printed_mm", "py_printed_mm", "pz_printed_mm") + origin),
                axis=axis,  # type: ignore[arg-type]
                radius=float(r["radius_mm"]) * MM,
                side=tuple(-palmar if kind == "flex" else palmar),
            )
        )
        by_muscle.setdefault(r["muscle"], []).append(name)

    points: dict[str, list[PathPointSpec]] = {}
    for r in sorted(read_table("monsabert2018_muscle_points"), key=lambda r: int(r["order_in_path"])):
        points.setdefault(r["muscle"], []).append(
            PathPointSpec(_segment_of(r["segment"]), tuple(_mm(r, "x_mm", "y_mm", "z_mm")), r["point"])
        )
    morphology = read_table("monsabert2018_morphology")
    if opt.mtu_parameters == "fitted":
        tendon_slack = _fitted_tendon_slack([r["muscle"] for r in morphology])
    else:
        tendon_slack = {r["muscle"]: float(r["tendon_length_mm"]) * MM for r in morphology}
    muscles = []
    for r in morphology:
        name = r["muscle"]
        pts = points[name]
        crossing = next(i for i in range(len(pts) - 1)
                        if pts[i].segment == "forearm" and pts[i + 1].segment == "hand")
        cyls = sorted(by_muscle[name], key=lambda c: c.endswith("_ext"))  # flex first
        conds = None
        if opt.wrap_rule == "switch":
            conds = [PathCondition("flexion", (0.0, np.pi)), PathCondition("flexion", (-np.pi, 0.0))]
        pcsa = float(r["pcsa_cm2"]) * 1e-4
        muscles.append(
            MuscleSpec(
                name=name,
                path=PointPathSpec(pts, [WrapSpec(crossing, cyls, conds)]),
                max_isometric_force=opt.sigma_max * pcsa,
                optimal_fiber_length=float(r["fibre_length_mm"]) * MM,
                tendon_slack_length=tendon_slack[name],
                pennation_angle=float(np.deg2rad(float(r["pennation_deg"]))),
                pcsa=pcsa,
                curve_family="monsabert2018",
            )
        )

    passive = _passive_moments()
    x_r = radius_frame(lm)[0]
    markers = [MarkerSpec(k, "hand" if k.startswith("MC") else "forearm", tuple(v)) for k, v in lm.items()]
    markers.append(MarkerSpec("O_w", "forearm", tuple(o_w)))
    spec = ModelSpec(
        name="monsabert2018",
        coordinates=coordinates,
        segments=segments,
        muscles=muscles,
        wrap_cylinders=cylinders,
        markers=markers,
        passive_moments=passive,
        gravity=tuple(9.81 * x_r),  # palm-down: gravity toward the palmar side
        frames=[FrameSpec("radius", "forearm", axes=tuple(map(tuple, radius_frame(lm))),  # type: ignore[arg-type]
                          origin=tuple(lm["RS"]),
                          description="ISB radius frame from Table 3 (spec 3.1): x palmar, "
                          "y proximal, z ulnar; origin at the radial styloid RS")],
        postures=[PostureSpec("palm-down", (1.0, 0.0, 0.0), "radius",
                              "forearm horizontal, palm down: gravity toward the palmar side"),
                  PostureSpec("thumb-up", (0.0, 0.0, 1.0), "radius",
                              "forearm horizontal, thumb up (Yao 2012's posture): gravity "
                              "toward the ulnar side")],
        gravity_posture="palm-down",
        description="Goislard de Monsabert 2018 cadaver wrist: 2 DoF (FE, RUD), 7 muscles, "
        "14 wrapping cylinders",
        citation=CITATION,
    )
    if opt.wrap_rule == "opensim":
        spec, _ = with_opensim_wraps(spec)
    return spec


def _fitted_tendon_slack(names: list[str]) -> dict[str, float]:
    """Fitted ``l_ts`` (m) by muscle name from the packaged CSV, checked."""
    rows = {r["muscle"]: r for r in read_table(FITTED_TABLE)}
    out: dict[str, float] = {}
    for name in names:
        if name not in rows:
            raise SpecError(f"{FITTED_TABLE}.csv: no row for muscle {name!r}")
        value = float(rows[name]["tendon_slack_length_mm"]) * MM
        if not (np.isfinite(value) and value > 0):
            raise SpecError(f"{FITTED_TABLE}.csv: tendon_slack_length_mm of {name} must be "
                            f"> 0; got {rows[name]['tendon_slack_length_mm']!r}")
        out[name] = value
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class _SlackFit:
    names: tuple[str, ...]
    l_mt_min: NDArray[np.float64]
    l_mt_max: NDArray[np.float64]
    optimal_fiber_length: NDArray[np.float64]
    pennation_angle: NDArray[np.float64]
    tendon_slack_length: NDArray[np.float64]


def _fit(options: Monsabert2018Settings | None, step_deg: float) -> _SlackFit:
    if isinstance(step_deg, bool) or not isinstance(step_deg, int | float | np.number) \
            or not (np.isfinite(step_deg) and 0 < step_deg <= 15.0):
        raise SpecError(f"fit_tendon_slack_lengths: step_deg must be in (0, 15]; got {step_deg!r}")
    opt = options or Monsabert2018Settings()
    model = compile(monsabert2018_spec(replace(opt, mtu_parameters="paper")))
    axes = []
    for coordinate in model.coordinate_names:
        lo, hi = PAPER_RANGE_DEG[coordinate]
        axes.append(np.deg2rad(np.linspace(lo, hi, int(round((hi - lo) / step_deg)) + 1)))
    q = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))
    lengths = length(model, q)
    l_min, l_max = lengths.min(axis=0), lengths.max(axis=0)
    fibre_along_path = model.optimal_fiber_length * np.cos(model.pennation_angle)
    slack = 0.5 * (l_min + l_max) - fibre_along_path
    if not np.all(slack > 0):
        bad = model.muscle_names[int(np.argmin(slack))]
        raise SpecError(f"fit_tendon_slack_lengths: muscle {bad} would get l_ts <= 0 "
                        f"({float(slack.min())} m)")
    return _SlackFit(names=model.muscle_names, l_mt_min=l_min, l_mt_max=l_max,
                     optimal_fiber_length=np.array(model.optimal_fiber_length),
                     pennation_angle=np.array(model.pennation_angle), tendon_slack_length=slack)


def fit_tendon_slack_lengths(options: Monsabert2018Settings | None = None, *,
                             step_deg: float = FIT_STEP_DEG) -> dict[str, float]:
    """Tendon slack lengths (m) fitted to the model's own paths.

    The rule: over the paper's range (FE -50..50°, RUD -15..15°, a grid of
    ``step_deg``), take each muscle's shortest and longest path length ``L_min``,
    ``L_max`` and put the rigid-tendon fibre at its optimal length in the middle::

        l_ts = (L_min + L_max) / 2 - l_opt cos φ0

    (with the constant-thickness pennation of :mod:`carpus.muscles.hill`, a fibre
    whose projection on the path is ``l_opt cos φ0`` has length ``l_opt``). l_opt and
    φ0 are Table 6's. This is how ``monsabert2018_fitted_tendon_slack.csv`` was made
    (:func:`fitted_tendon_slack_table`); the model reads the CSV, not this function.

    Parameters
    ----------
    options : Monsabert2018Settings, optional
        Geometry to fit (its ``mtu_parameters`` is ignored); default the default model.
    step_deg : float
        Grid spacing in degrees on both coordinates, in (0, 15]; default 1°.

    Returns
    -------
    dict of str to float
        Muscle name to ``l_ts`` (m).

    Raises
    ------
    SpecError
        For a bad ``step_deg`` or a path too short for its fibre (``l_ts ≤ 0``).
    """
    fit = _fit(options, step_deg)
    return {n: float(v) for n, v in zip(fit.names, fit.tendon_slack_length, strict=True)}


def fitted_tendon_slack_table(options: Monsabert2018Settings | None = None, *,
                              step_deg: float = FIT_STEP_DEG) -> str:
    """The CSV text of ``monsabert2018_fitted_tendon_slack.csv`` (mm, degrees).

    A ``#`` header names the rule of :func:`fit_tendon_slack_lengths`; the columns are
    ``muscle``, ``l_mt_min_mm``, ``l_mt_max_mm`` (path length range over the paper's
    range), ``optimal_fibre_length_mm``, ``pennation_deg`` (Table 6),
    ``tendon_slack_length_mm`` (fitted) and ``paper_tendon_length_mm`` (Table 6).
    """
    fit = _fit(options, step_deg)
    paper = {r["muscle"]: r["tendon_length_mm"] for r in read_table("monsabert2018_morphology")}
    lines = [
        "# Tendon slack lengths of monsabert2018 fitted to its own paths (carpus, not the paper).",
        "# Rule: l_ts = (L_min + L_max)/2 - l_opt cos(phi0), L over FE -50..50 deg x RUD -15..15 deg"
        f" ({step_deg:g} deg grid),",
        "# default geometry: the rigid-tendon fibre is at l_opt in the middle of the length range.",
        "# l_opt and phi0 are Table 6's. Made by carpus.models.monsabert2018.fitted_tendon_slack_table().",
        "muscle,l_mt_min_mm,l_mt_max_mm,optimal_fibre_length_mm,pennation_deg,"
        "tendon_slack_length_mm,paper_tendon_length_mm",
    ]
    for i, name in enumerate(fit.names):
        lines.append(",".join([
            name, f"{fit.l_mt_min[i] / MM:.9f}", f"{fit.l_mt_max[i] / MM:.9f}",
            f"{fit.optimal_fiber_length[i] / MM:.9f}", f"{np.rad2deg(fit.pennation_angle[i]):.9f}",
            f"{fit.tendon_slack_length[i] / MM:.9f}", paper[name]]))
    return "\n".join(lines) + "\n"


def _passive_moments() -> list[MonsabertPassiveMoment]:
    """Table 1 converted to the carpus signs (deviation: + = ulnar)."""
    rows = {r["direction"]: r for r in read_table("monsabert2018_passive_moment")}

    def branch(row: dict[str, str], flip: bool) -> ExponentialBranch:
        s = -1.0 if flip else 1.0
        return ExponentialBranch(
            m_max=s * float(row["Mp_max_Nm"]),
            theta_max=s * float(np.deg2rad(float(row["theta_max_deg"]))),
            k=float(row["k_recommended_Nm_per_rad"]),
            zeta=float(row["zeta"]),
        )

    return [
        MonsabertPassiveMoment(
            coordinate="flexion",
            positive=branch(rows["Flexion"], False),
            negative=branch(rows["Extension"], False),
        ),
        MonsabertPassiveMoment(
            coordinate="deviation",
            positive=branch(rows["Ulnar deviation"], True),
            negative=branch(rows["Radial deviation"], True),
        ),
    ]


#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"Monsabert2018Options": "Monsabert2018Settings"})
