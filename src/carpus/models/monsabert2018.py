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
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib import resources
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from carpus.dynamics.passive import ExponentialBranch, MonsabertPassiveMoment
from carpus.errors import SpecError
from carpus.models.opensim_rules import with_opensim_wraps
from carpus.spec import (
    CoordinateSpec,
    HingeSpec,
    MarkerSpec,
    ModelSpec,
    MuscleSpec,
    PathCondition,
    PathPointSpec,
    PointPathSpec,
    SegmentSpec,
    WrapCylinderSpec,
    WrapSpec,
)

__all__ = ["Monsabert2018Options", "monsabert2018_spec", "read_table", "joint_centre"]

MM = 1e-3
FOREARM_BONES = ("HUM", "ULN", "RAD")
HAND_BONES = ("MC1", "MC2", "MC3", "MC5")
SIGMA_MAX = 35.0e4  # N/m^2 (35 N/cm^2), Monsabert 2018
LATERAL_EPICONDYLE_MM = (0.0, 274.4, -34.0)
CITATION = (
    "Goislard de Monsabert B, Edwards D, Shah D, Kedgley A (2018). Importance of consistent "
    "datasets in musculoskeletal modelling: a study of the hand and wrist. "
    "Ann Biomed Eng 46(1):71-85."
)


def read_table(name: str) -> list[dict[str, str]]:
    """Rows of a packaged data file ``carpus/models/data/<name>.csv``."""
    path = resources.files("carpus.models") / "data" / f"{name}.csv"
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _mm(row: dict[str, str], *keys: str) -> NDArray[np.float64]:
    return np.array([float(row[k]) for k in keys]) * MM


@dataclass(frozen=True, slots=True, kw_only=True)
class Monsabert2018Options:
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
    """

    wrap_rule: Literal["both", "switch", "opensim"] = "both"
    cylinder_origin: tuple[float, float, float] = tuple(v * MM for v in LATERAL_EPICONDYLE_MM)  # type: ignore[assignment]
    hinge_order: tuple[str, str] = ("flexion", "deviation")
    rud_through_joint_centre: bool = False
    sigma_max: float = SIGMA_MAX
    body_mass: float = 115.0

    def __post_init__(self) -> None:
        def fail(name: str, expected: str) -> SpecError:
            return SpecError(f"monsabert2018: {name} must be {expected}; got {getattr(self, name)!r}")

        if self.wrap_rule not in ("both", "switch", "opensim"):
            raise fail("wrap_rule", "'both', 'switch' or 'opensim'")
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


def monsabert2018_spec(options: Monsabert2018Options | None = None) -> ModelSpec:
    """The editable spec of the Monsabert 2018 wrist (SI units, radians).

    Parameters
    ----------
    options : Monsabert2018Options, optional
        The choices the paper did not state; defaults as documented there.

    Returns
    -------
    ModelSpec
        Segments ``forearm`` (ground) and ``hand``; coordinates ``flexion`` and
        ``deviation``; muscles FCU, FCR, PL, ECU, ECRL, ECRB, APL; 14 cylinders;
        markers for the Table-3 landmarks and the joint centre ``O_w``.
    """
    opt = options or Monsabert2018Options()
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
    muscles = []
    for r in read_table("monsabert2018_morphology"):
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
                tendon_slack_length=float(r["tendon_length_mm"]) * MM,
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
        description="Goislard de Monsabert 2018 cadaver wrist: 2 DoF (FE, RUD), 7 muscles, "
        "14 wrapping cylinders",
        citation=CITATION,
    )
    if opt.wrap_rule == "opensim":
        spec, _ = with_opensim_wraps(spec)
    return spec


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
