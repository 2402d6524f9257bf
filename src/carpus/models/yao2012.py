"""The 3-DoF, 4-muscle FES wrist of Yao, Zhang & Hayashibe 2012 (tremor generation).

Yao P, Zhang D, Hayashibe M (2012). Simulation of tremor on 3-dimensional
musculoskeletal model of wrist joint and experimental verification. EMBC 2012,
pp. 4823-4826 (spec section 1). The model is a Zhang et al. (2011, Control Eng.
Pract. 19:74) FES muscle model put on the OpenSim wrist of Gonzalez et al. 1997.

Every number lives in one frozen record, :class:`Yao2012Parameters`, whose field
names are the symbols of ``yao2012_parameters.csv`` (``activation/data``); its
defaults equal that table and each field's metadata carries unit, status
(``paper``, ``default``, ``guess``, ``placeholder``) and a description.
:func:`yao2012_spec` turns a parameter record into a :class:`carpus.spec.ModelSpec`
(coordinates, segments, muscles with polynomial paths, passive moments), and
:func:`carpus.models.yao2012_tremor.simulate_yao2012` runs it (the ``decoupled``
skeleton with Yao's FES model) on the forward-dynamics core, :func:`carpus.simulate`.

Coordinates: ``flexion`` (+ = palmar flexion), ``deviation`` (+ = ulnar deviation),
``pro_sup`` (+ = pronation); the three DoFs are uncoupled (Yao: no coupling
stiffness, damping or inertia), each a hinge of inertia ``J_FE``, ``J_RUD``,
``J_PS``. Gravity acts on RUD only, ``m g d cos(theta_RUD)`` (forearm horizontal,
thumb up).

Departures from the published model
-----------------------------------
* Passive-moment constants k1..k5 are lost: FE and RUD are fits to the Monsabert
  2018 curves, PS reuses FE (placeholder); damping ``B`` = 0.03 N m s/rad is a
  guess (spec 1.4, 1.7).
* The moment-arm matrix is recomputed from ``wrist.osim`` at neutral (OpenSim 4.6),
  the neutral fibre lengths ``ltilde0_*`` are wrist.osim rigid-tendon estimates
  (spec 1.2); ``moment_arms="monsabert2018"`` swaps FE/RUD moment arms for a
  polynomial fit of the Monsabert 2018 geometry (an option, not Yao's model).
* The arctan force-velocity law is clipped at 0 for shortening faster than
  ``v_max`` (the unclipped law turns negative there).
"""

from __future__ import annotations

import csv
import dataclasses
import math
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

from carpus._types import FloatArray
from carpus.activation.dynamics import FirstOrderActivation
from carpus.dynamics.passive import CosineMoment, EdrichPassiveMoment, LinearSpringMoment
from carpus.errors import CarpusError, SpecError, unknown
from carpus.muscles.fiber_dynamics import RigidTendon
from carpus.spec import (
    CoordinateSpec,
    HingeSpec,
    MarkerSpec,
    ModelSpec,
    MuscleSpec,
    PolynomialPathSpec,
    PostureSpec,
    SegmentSpec,
)

__all__ = [
    "COORDINATES",
    "DOFS",
    "MUSCLES",
    "Yao2012Parameters",
    "moment_arm_matrix",
    "parameter_info",
    "parameter_names",
    "with_overrides",
    "yao2012_model",
    "yao2012_spec",
]


#: Coordinate names, in state order.
COORDINATES = ("flexion", "deviation", "pro_sup")
#: Yao's DoF tags, same order as :data:`COORDINATES`.
DOFS = ("FE", "RUD", "PS")
#: Muscle names, in state order (ECRB stands for ECRB + ECRL, stimulated together).
MUSCLES = ("ECRB", "ECU", "FCR", "FCU")


def _p(default: float, unit: str, status: str, description: str) -> Any:
    return field(default=default, metadata={"unit": unit, "status": status,
                                            "description": description})


@lru_cache(maxsize=1)
def _table_moment_arms() -> dict[str, tuple[float, float, float]]:
    path = resources.files("carpus.models") / "data" / "yao2012_moment_arms.csv"
    with path.open(newline="", encoding="utf-8") as fh:
        return {r["muscle"]: (float(r["r_FE_m"]), float(r["r_RUD_m"]),
                              float(r["r_PS_m(elbow 0 deg)"])) for r in csv.DictReader(fh)}


_R_DOC = "moment arm (r = -dL/dq) from wrist.osim at neutral, OpenSim 4.6 (spec 1.2)"


@dataclass(frozen=True, slots=True, kw_only=True)
class Yao2012Parameters:
    """Every parameter of the Yao 2012 wrist, SI units, with its status (spec 1.1-1.7).

    Field names are the symbols of ``yao2012_parameters.csv``; the metadata of each
    field (``dataclasses.fields(Yao2012Parameters)[i].metadata``) gives ``unit``,
    ``status`` and ``description``. Change any of them with
    :func:`with_overrides` (names checked) or ``dataclasses.replace``.

    Attributes
    ----------
    J_FE, J_RUD, J_PS : float
        Hinge inertias (kg m^2), Table 1 [PAPER]: de Leva 1996 male hand (FE, RUD),
        hand + forearm about the long axis (PS). The mapping of de Leva's radii to
        FE/RUD follows the paper's column order (spec 1.1, flagged ambiguous).
    m, d, g : float
        Hand mass (kg) and wrist-to-CoM distance (m) [PAPER Table 1]; gravity
        (m/s^2) [DEFAULT 9.81]. Gravity moment on RUD: ``m g d cos(theta_RUD)``.
    Fmax_*, lopt_* : float
        Maximal isometric force (N) and optimal fibre length (m), Table 2 [PAPER].
    vmax : float
        Maximal shortening velocity in optimal lengths per second [PAPER, unit
        inferred: OpenSim's ``max_contraction_velocity``].
    ltilde0_* : float
        Normalised fibre length at neutral [DEFAULT: wrist.osim rigid-tendon estimate].
    eps_FL : float
        Width of the Gaussian force-length curve [GUESS 0.4, Table 3 unlabeled value].
    fv_a, fv_b, fv_c, fv_d : float
        ``f_v = a atan(b v~ + c) + d`` [GUESS, classical FES arctan law].
    tau_act, tau_deact : float
        Calcium dynamics (s) [PAPER 40 / 70 ms].
    PWd, PWs : float
        Recruitment threshold and saturation pulse widths (s) [PAPER 100 / 500 us].
    q : float
        Force-frequency factor (s) [GUESS 0.1 s].
    beta, p_min, T_fat, T_rec, f_ref : float
        Fatigue shaping factor [PAPER value, label inferred], minimum fitness,
        fatigue and recovery time constants (s), reference frequency (Hz) [GUESS].
    fatigue : float
        1 to integrate fatigue, 0 to hold ``p = 1``.
    k1_*..k5_* : float
        Edrich/Riener passive moment per DoF, ``exp(k1 + k2 th) - exp(k3 + k4 th) +
        k5`` with ``th`` in degrees [DEFAULT fits, PS placeholder; spec 1.4].
    B_FE, B_RUD, B_PS : float
        Viscous damping (N m s/rad) [GUESS 0.03].
    K_FE, K_RUD, K_PS : float
        Extra linear joint stiffness (N m/rad), ``-K theta``; not in Yao (0). Useful
        for a linearised plant.
    r_FE_*, r_RUD_*, r_PS_* : float
        The constant 3x4 moment-arm matrix (m), from ``wrist.osim`` [RECOVERED].
    """

    J_FE: float = _p(1.305e-3, "kg m^2", "paper", "hand inertia for FE (Table 1)")
    J_RUD: float = _p(0.871e-3, "kg m^2", "paper", "hand inertia for RUD (Table 1)")
    J_PS: float = _p(1.784e-3, "kg m^2", "paper", "hand+forearm inertia for PS (Table 1)")
    m: float = _p(0.4453, "kg", "paper", "hand mass (Table 1)")
    d: float = _p(0.086, "m", "paper", "wrist-to-hand-CoM distance in the gravity moment")
    g: float = _p(9.81, "m/s^2", "default", "gravity")
    Fmax_ECRB: float = _p(122.9, "N", "paper", "max isometric force ECRB (Table 2)")
    Fmax_ECU: float = _p(117.0, "N", "paper", "max isometric force ECU (Table 2)")
    Fmax_FCR: float = _p(59.7, "N", "paper", "max isometric force FCR (Table 2)")
    Fmax_FCU: float = _p(102.6, "N", "paper", "max isometric force FCU (Table 2)")
    lopt_ECRB: float = _p(0.0585, "m", "paper", "optimal fibre length ECRB (Table 2)")
    lopt_ECU: float = _p(0.0622, "m", "paper", "optimal fibre length ECU (Table 2)")
    lopt_FCR: float = _p(0.0628, "m", "paper", "optimal fibre length FCR (Table 2)")
    lopt_FCU: float = _p(0.0509, "m", "paper", "optimal fibre length FCU (Table 2)")
    vmax: float = _p(10.0, "l_opt/s", "paper", "max contraction velocity (all muscles)")
    ltilde0_ECRB: float = _p(1.067, "-", "default", "normalised fibre length at neutral ECRB")
    ltilde0_ECU: float = _p(0.981, "-", "default", "normalised fibre length at neutral ECU")
    ltilde0_FCR: float = _p(1.072, "-", "default", "normalised fibre length at neutral FCR")
    ltilde0_FCU: float = _p(0.911, "-", "default", "normalised fibre length at neutral FCU")
    eps_FL: float = _p(0.4, "-", "guess", "width of the Gaussian force-length curve")
    fv_a: float = _p(0.54, "-", "guess", "force-velocity gain a in a atan(b v + c) + d")
    fv_b: float = _p(5.69, "-", "guess", "force-velocity slope b")
    fv_c: float = _p(0.51, "-", "guess", "force-velocity offset c")
    fv_d: float = _p(0.745, "-", "guess", "force-velocity shift d")
    tau_act: float = _p(0.04, "s", "paper", "calcium activation time constant (Table 3)")
    tau_deact: float = _p(0.07, "s", "paper", "calcium deactivation time constant (Table 3)")
    PWd: float = _p(100e-6, "s", "paper", "recruitment threshold pulse width (Table 3)")
    PWs: float = _p(500e-6, "s", "paper", "recruitment saturation pulse width (Table 3)")
    q: float = _p(0.1, "s", "guess", "force-frequency factor, a_f = (q f)^2/(1+(q f)^2)")
    beta: float = _p(0.6, "-", "paper(label inferred)", "fatigue shaping factor")
    p_min: float = _p(0.2, "-", "guess", "minimum fitness")
    T_fat: float = _p(18.0, "s", "guess", "fatigue time constant")
    T_rec: float = _p(30.0, "s", "guess", "recovery time constant")
    f_ref: float = _p(100.0, "Hz", "guess", "reference frequency in lambda(f)")
    fatigue: float = _p(1.0, "-", "default", "1: integrate fatigue; 0: fitness held at 1")
    k1_FE: float = _p(-15.47, "-", "default(fit)", "Edrich k1, FE")
    k2_FE: float = _p(-0.2212, "1/deg", "default(fit)", "Edrich k2, FE")
    k3_FE: float = _p(-4.458, "-", "default(fit)", "Edrich k3, FE")
    k4_FE: float = _p(0.065, "1/deg", "default(fit)", "Edrich k4, FE")
    k5_FE: float = _p(-0.001075, "N m", "default(fit)", "Edrich k5, FE")
    k1_RUD: float = _p(-4.283, "-", "default(fit)", "Edrich k1, RUD")
    k2_RUD: float = _p(-0.2175, "1/deg", "default(fit)", "Edrich k2, RUD")
    k3_RUD: float = _p(-7.034, "-", "default(fit)", "Edrich k3, RUD")
    k4_RUD: float = _p(0.2316, "1/deg", "default(fit)", "Edrich k4, RUD")
    k5_RUD: float = _p(-0.02316, "N m", "default(fit)", "Edrich k5, RUD")
    k1_PS: float = _p(-15.47, "-", "placeholder", "Edrich k1, PS (= FE, no source)")
    k2_PS: float = _p(-0.2212, "1/deg", "placeholder", "Edrich k2, PS (= FE, no source)")
    k3_PS: float = _p(-4.458, "-", "placeholder", "Edrich k3, PS (= FE, no source)")
    k4_PS: float = _p(0.065, "1/deg", "placeholder", "Edrich k4, PS (= FE, no source)")
    k5_PS: float = _p(-0.001075, "N m", "placeholder", "Edrich k5, PS (= FE, no source)")
    B_FE: float = _p(0.03, "N m s/rad", "guess", "viscous damping, FE")
    B_RUD: float = _p(0.03, "N m s/rad", "guess", "viscous damping, RUD")
    B_PS: float = _p(0.03, "N m s/rad", "guess", "viscous damping, PS")
    K_FE: float = _p(0.0, "N m/rad", "default", "extra linear stiffness, FE (not in Yao)")
    K_RUD: float = _p(0.0, "N m/rad", "default", "extra linear stiffness, RUD (not in Yao)")
    K_PS: float = _p(0.0, "N m/rad", "default", "extra linear stiffness, PS (not in Yao)")
    r_FE_ECRB: float = _p(-0.0163, "m", "recovered", _R_DOC)
    r_FE_ECU: float = _p(-0.00595, "m", "recovered", _R_DOC)
    r_FE_FCR: float = _p(0.01547, "m", "recovered", _R_DOC)
    r_FE_FCU: float = _p(0.01391, "m", "recovered", _R_DOC)
    r_RUD_ECRB: float = _p(-0.01393, "m", "recovered", _R_DOC)
    r_RUD_ECU: float = _p(0.02464, "m", "recovered", _R_DOC)
    r_RUD_FCR: float = _p(-0.00716, "m", "recovered", _R_DOC)
    r_RUD_FCU: float = _p(0.01774, "m", "recovered", _R_DOC)
    r_PS_ECRB: float = _p(0.0033, "m", "recovered", _R_DOC)
    r_PS_ECU: float = _p(0.00025, "m", "recovered", _R_DOC)
    r_PS_FCR: float = _p(0.0046, "m", "recovered", _R_DOC)
    r_PS_FCU: float = _p(0.00218, "m", "recovered", _R_DOC)

    def __post_init__(self) -> None:
        name = type(self).__name__
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise SpecError(f"{name}.{f.name} must be a number; got {value!r}")
            if not math.isfinite(value):
                raise SpecError(f"{name}.{f.name} must be finite; got {value!r}")
        positive = ["J_FE", "J_RUD", "J_PS", "vmax", "eps_FL", "fv_a", "fv_b", "tau_act",
                    "tau_deact", "q", "T_fat", "T_rec", "f_ref"]
        positive += [f"lopt_{m}" for m in MUSCLES] + [f"ltilde0_{m}" for m in MUSCLES]
        nonneg = ["m", "d", "g", "PWd", "B_FE", "B_RUD", "B_PS", "K_FE", "K_RUD", "K_PS"]
        nonneg += [f"Fmax_{m}" for m in MUSCLES]
        for f in positive:
            if getattr(self, f) <= 0:
                raise SpecError(f"{name}.{f} must be > 0; got {getattr(self, f)!r}")
        for f in nonneg:
            if getattr(self, f) < 0:
                raise SpecError(f"{name}.{f} must be >= 0; got {getattr(self, f)!r}")
        if self.PWs <= self.PWd:
            raise SpecError(f"{name}.PWs must be > PWd ({self.PWd!r} s); got {self.PWs!r}")
        if not 0.0 <= self.beta <= 1.0:
            raise SpecError(f"{name}.beta must be in [0, 1]; got {self.beta!r}")
        if not 0.0 <= self.p_min < 1.0:
            raise SpecError(f"{name}.p_min must be in [0, 1); got {self.p_min!r}")
        if self.fatigue not in (0, 1):
            raise SpecError(f"{name}.fatigue must be 0 or 1; got {self.fatigue!r}")
        for k in ("k2", "k4"):  # exponent slopes per degree: keep exp() finite at |theta| < 2 pi
            for dof in DOFS:
                v = getattr(self, f"{k}_{dof}")
                if abs(v) > 1.5:
                    raise SpecError(f"{name}.{k}_{dof} must be within +-1.5 1/deg; got {v!r}")

    # ------------------------------------------------------------------ views
    def moment_arms(self) -> FloatArray:
        """The constant moment-arm matrix ``R`` (3, 4), m: rows FE, RUD, PS; columns
        ECRB, ECU, FCR, FCU (spec 1.2)."""
        return np.array([[getattr(self, f"r_{d}_{m}") for m in MUSCLES] for d in DOFS])

    def inertia(self) -> FloatArray:
        """Hinge inertias (3,) kg m^2 in coordinate order."""
        return np.array([self.J_FE, self.J_RUD, self.J_PS])

    def passive_moment(self, dof: str) -> EdrichPassiveMoment:
        """The Edrich passive moment about ``dof`` ("FE", "RUD" or "PS")."""
        if dof not in DOFS:
            raise unknown("Yao 2012 degree of freedom", dof, DOFS)
        k = [getattr(self, f"k{i}_{dof}") for i in range(1, 6)]
        return EdrichPassiveMoment(coordinate=COORDINATES[DOFS.index(dof)], k1=k[0], k2=k[1],
                                   k3=k[2], k4=k[3], k5=k[4], damping=getattr(self, f"B_{dof}"))


def parameter_names() -> tuple[str, ...]:
    """All field names of :class:`Yao2012Parameters`, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(Yao2012Parameters))


def parameter_info() -> dict[str, dict[str, Any]]:
    """Name → ``{"value", "unit", "status", "description"}`` of every default."""
    default = Yao2012Parameters()
    return {f.name: {"value": getattr(default, f.name), **dict(f.metadata)}
            for f in dataclasses.fields(Yao2012Parameters)}


def with_overrides(params: Yao2012Parameters, overrides: dict[str, float]) -> Yao2012Parameters:
    """``params`` with named fields replaced; unknown names list the valid ones.

    Raises
    ------
    UnknownNameError
        A name that is not a field of :class:`Yao2012Parameters`.
    SpecError
        A value out of its bounds.
    """
    names = parameter_names()
    for key in overrides:
        if key not in names:
            raise unknown("Yao 2012 parameter", key, names)
    return dataclasses.replace(params, **{k: float(v) for k, v in overrides.items()})


def moment_arm_matrix() -> FloatArray:
    """The shipped wrist.osim moment-arm matrix (3, 4) m (``data/yao2012_moment_arms.csv``)."""
    table = _table_moment_arms()
    return np.array([[table[m][j] for m in MUSCLES] for j in range(3)])


# ---------------------------------------------------------------------- geometry options
_FIT_DEG = 5
_FIT_RANGE_DEG = ((-60.0, 60.0), (-20.0, 25.0))


@lru_cache(maxsize=2)
def _monsabert_fit(degree: int = _FIT_DEG) -> tuple[tuple[tuple[int, int, int], ...],
                                                    dict[str, tuple[float, ...]]]:
    """Least-squares polynomial fit of Monsabert 2018 MTU lengths in (FE, RUD)."""
    from carpus.geometry import length
    from carpus.models import load_model

    mons = load_model("monsabert2018")
    fe = np.deg2rad(np.linspace(*_FIT_RANGE_DEG[0], 49))
    rud = np.deg2rad(np.linspace(*_FIT_RANGE_DEG[1], 19))
    grid = np.stack(np.meshgrid(fe, rud, indexing="ij"), -1).reshape(-1, 2)
    lengths = length(mons, grid)
    exps = tuple((i, j, 0) for i in range(degree + 1) for j in range(degree + 1 - i))
    design = np.stack([grid[:, 0] ** i * grid[:, 1] ** j for i, j, _ in exps], -1)
    coefs = {}
    for m in MUSCLES:
        sol, *_ = np.linalg.lstsq(design, lengths[:, mons.muscle(m)], rcond=None)
        coefs[m] = tuple(float(c) for c in sol)
    return exps, coefs


#: Yao's muscles in OpenSim's wrist.osim (Gonzalez 1997), from which Yao took them.
WRIST_OSIM_NAMES = {"ECRB": "ECRB", "ECU": "ECU_pre-surgery", "FCR": "FCR", "FCU": "FCU"}


@lru_cache(maxsize=4)
def _osim_fit(path: str, degree: int = 4) -> tuple[tuple[tuple[int, int, int], ...],
                                                    dict[str, tuple[float, ...]]]:
    """Least-squares polynomial of a wrist.osim-like model's MTU lengths in (FE, RUD, PS)."""
    import warnings

    from carpus._readers import ModelFileWarning
    from carpus.geometry import length
    from carpus.models import load_model

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelFileWarning)
        model = load_model(path)
    missing = [n for n in (*WRIST_OSIM_NAMES.values(),) if n not in model.muscle_index]
    missing += [c for c in COORDINATES if c not in model.coordinate_index]
    if missing:
        raise SpecError(f"yao2012: {path} lacks {', '.join(missing)} "
                        f"(needs muscles {', '.join(WRIST_OSIM_NAMES.values())} and coordinates "
                        f"{', '.join(COORDINATES)})")
    axes = [np.deg2rad(np.linspace(*rng, n)) for rng, n in
            zip((*_FIT_RANGE_DEG, (-60.0, 60.0)), (25, 12, 13), strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    q = np.tile(model.coordinate_default, (len(grid), 1))
    for k, c in enumerate(COORDINATES):
        q[:, model.coordinate(c)] = grid[:, k]
    lengths = length(model, q)
    exps = tuple((i, j, k) for i in range(degree + 1) for j in range(degree + 1 - i)
                 for k in range(degree + 1 - i - j))
    design = np.stack([grid[:, 0] ** i * grid[:, 1] ** j * grid[:, 2] ** k for i, j, k in exps], -1)
    coefs = {}
    for m, name in WRIST_OSIM_NAMES.items():
        sol, *_ = np.linalg.lstsq(design, lengths[:, model.muscle(name)], rcond=None)
        coefs[m] = tuple(float(c) for c in sol)
    return exps, coefs


def yao2012_spec(
    params: Yao2012Parameters | None = None,
    *,
    moment_arms: str = "constant",
    skeleton: str = "chain",
) -> ModelSpec:
    """The editable spec of the Yao 2012 wrist (SI units, radians).

    Parameters
    ----------
    params : Yao2012Parameters, optional
        Default: the documented defaults.
    moment_arms : "constant" or "monsabert2018"
        ``"constant"`` (Yao): each muscle's MTU length is ``L = l0 - R[:, i] . q``
        with ``l0 = ltilde0 * lopt`` (a degree-1 :class:`PolynomialPathSpec`), so
        :func:`carpus.moment_arms` returns ``R`` at every posture.
        ``"monsabert2018"``: FE and RUD moment arms become posture dependent, from a
        degree-5 least-squares polynomial of the Monsabert 2018 path lengths over
        FE -60..60 deg, RUD -20..25 deg (its exact gradient gives the moment
        arms); the neutral length is still ``l0`` and PS keeps ``r_PS_*``.
        A path to OpenSim's ``wrist.osim`` (the model Yao took its muscles from):
        all three moment arms become posture dependent, from a degree-4 polynomial
        of that model's ECRB, ECU_pre-surgery, FCR and FCU lengths over FE -60..60,
        RUD -20..25 and PS -60..60 deg (neutral length still ``l0``).
    skeleton : "chain" or "decoupled"
        ``"chain"``: the hand on a PS-FE-RUD hinge chain (for drawing, gravity checks
        and the Yao simulator, which uses its own uncoupled inertias). ``"decoupled"``:
        Yao's equations as a model of the forward-dynamics core
        (:func:`carpus.simulate`): three massless rotors on the forearm, one per
        coordinate, with the axial inertias ``J_FE``, ``J_RUD``, ``J_PS`` (no inertial
        coupling, as Yao), the hand kept massless for drawing, the joint stiffness
        ``K_j`` as :class:`~carpus.dynamics.passive.LinearSpringMoment` objects and the
        gravity term ``m g d cos θ_RUD`` as a
        :class:`~carpus.dynamics.passive.CosineMoment` (Yao's ``J_RUD`` excludes
        ``m d^2``, so no rigid hand carries both). The muscles get Yao's curves
        (``eps_FL``, ``fv_*``), rigid tendons (``l_ts`` = 1 nm: ``l~ = L / l_opt``)
        and Yao's calcium dynamics (``tau_act``, ``tau_deact``). Fatigue is not
        part of it.

    Returns
    -------
    ModelSpec
        Segments ``forearm`` (ground) and ``hand`` (mass ``m``, CoM at ``d`` along
        the hand's long axis, +y distal), coordinates ``flexion``, ``deviation``,
        ``pro_sup``, muscles ECRB, ECU, FCR, FCU, the Edrich passive moments and a
        ``hand_point`` marker at ``d`` (for accelerations in g). The hinge chain
        (PS, FE, RUD) is for drawing and gravity checks only: the simulator uses
        the uncoupled hinge inertias of ``params`` (Yao: no inertial coupling).
    """
    p = params or Yao2012Parameters()
    if not isinstance(p, Yao2012Parameters):
        raise SpecError(f"yao2012: params must be a Yao2012Parameters; got {type(p).__name__}")
    if skeleton not in ("chain", "decoupled"):
        raise SpecError(f"yao2012: skeleton must be 'chain' or 'decoupled'; got {skeleton!r}")
    decoupled = skeleton == "decoupled"
    osim = str(moment_arms).lower().endswith(".osim")
    if moment_arms not in ("constant", "monsabert2018") and not osim:
        raise SpecError(f"yao2012: moment_arms must be 'constant', 'monsabert2018' or a path to "
                        f"wrist.osim; got {moment_arms!r}")
    r = p.moment_arms()
    muscles = []
    for i, m in enumerate(MUSCLES):
        l0 = getattr(p, f"ltilde0_{m}") * getattr(p, f"lopt_{m}")
        if moment_arms == "constant":
            path = PolynomialPathSpec(list(COORDINATES), [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                                      [l0, -r[0, i], -r[1, i], -r[2, i]])
        elif osim:
            exps, coefs = _osim_fit(str(moment_arms))
            c = list(coefs[m])
            c[0] = l0
            path = PolynomialPathSpec(list(COORDINATES), [list(e) for e in exps], c)
        else:
            exps, coefs = _monsabert_fit()
            c = list(coefs[m])
            c[0] = l0  # keep the Yao neutral fibre length
            path = PolynomialPathSpec(list(COORDINATES), [list(e) for e in exps] + [[0, 0, 1]],
                                      c + [-r[2, i]])
        if decoupled:
            muscles.append(MuscleSpec(
                m, path, getattr(p, f"Fmax_{m}"), getattr(p, f"lopt_{m}"), 1e-9,
                max_contraction_velocity=p.vmax, curve_family="yao2012",
                curves=_yao_curves(p), fiber_velocity=RigidTendon(), rigid_tendon=True,
                activation=FirstOrderActivation(tau_act=p.tau_act, tau_deact=p.tau_deact)))
            continue
        muscles.append(MuscleSpec(m, path, getattr(p, f"Fmax_{m}"), getattr(p, f"lopt_{m}"), 0.0,
                                  max_contraction_velocity=p.vmax, curve_family="yao2012"))
    # Hand frame: +x palmar, +y distal, +z ulnar (forearm frame the same at q = 0).
    hinges = [HingeSpec("pro_sup", (0.0, -1.0, 0.0)), HingeSpec("flexion", (0.0, 0.0, -1.0)),
              HingeSpec("deviation", (1.0, 0.0, 0.0))]
    coords = [
        CoordinateSpec("flexion", (-np.deg2rad(80), np.deg2rad(80)), description="+ = palmar flexion"),
        CoordinateSpec("deviation", (-np.deg2rad(30), np.deg2rad(40)), description="+ = ulnar deviation"),
        CoordinateSpec("pro_sup", (-np.deg2rad(90), np.deg2rad(90)), description="+ = pronation"),
    ]
    segments = [SegmentSpec("forearm"),
                SegmentSpec("hand", "forearm", hinges, mass=0.0 if decoupled else p.m,
                            com=(0.0, p.d, 0.0))]
    passive: list[Any] = [p.passive_moment(dof) for dof in DOFS]
    if decoupled:
        inertias = dict(zip(COORDINATES, p.inertia(), strict=True))
        for hinge in hinges:
            inertia = inertias[hinge.coordinate]
            axis = np.asarray(hinge.axis, dtype=np.float64)
            axis = axis / np.linalg.norm(axis)
            # a thin disc: J about its axis, J/2 across it (a physical inertia, OpenSim's
            # triangle rule holds); it spins about its axis only, so only J acts
            disc = 0.5 * inertia * (np.eye(3) + np.outer(axis, axis))
            segments.append(SegmentSpec(f"rotor_{hinge.coordinate}", "forearm",
                                        [HingeSpec(hinge.coordinate, hinge.axis)],
                                        inertia=tuple(map(tuple, disc))))
        for name, k in zip(COORDINATES, (p.K_FE, p.K_RUD, p.K_PS), strict=True):
            passive.append(LinearSpringMoment(coordinate=name, stiffness=k))
        passive.append(CosineMoment(coordinate="deviation", amplitude=p.m * p.g * p.d))
    return ModelSpec(
        name="yao2012",
        coordinates=coords,
        segments=segments,
        muscles=muscles,
        markers=[MarkerSpec("hand_point", "hand", (0.0, p.d, 0.0))],
        passive_moments=passive,
        gravity=(0.0, 0.0, p.g),  # thumb up: gravity towards ulnar (+z), spec 1.1
        postures=[PostureSpec("thumb-up", (0.0, 0.0, 1.0), None,
                              "forearm horizontal, thumb up (spec 1.1): gravity toward the "
                              "ulnar side, +z")],
        description=("Yao 2012 FES wrist: 3 uncoupled DoF, 4 muscles, constant moment arms"
                     if moment_arms == "constant" else
                     "Yao 2012 FES wrist with Monsabert 2018 FE/RUD moment arms"
                     if moment_arms == "monsabert2018" else
                     f"Yao 2012 FES wrist with moment arms of {moment_arms}"),
        citation="Yao, Zhang, Hayashibe 2012, EMBC pp. 4823-4826",
    )


def _yao_curves(p: Yao2012Parameters) -> Any:
    from carpus.muscles.curves import (
        ArctanForceVelocity,
        ConstantCurve,
        CurveSet,
        GaussianForceLength,
        ThelenTendonForceStrain,
    )

    return CurveSet(active_force_length=GaussianForceLength(width=p.eps_FL),
                    passive_force_length=ConstantCurve(level=0.0),
                    force_velocity=ArctanForceVelocity(gain=p.fv_a, slope=p.fv_b,
                                                       offset=p.fv_c, shift=p.fv_d),
                    tendon_force_strain=ThelenTendonForceStrain(), family="yao2012")


def fes_activation(p: Yao2012Parameters) -> Any:
    """Yao's FES model with these parameters: recruitment, force-frequency, calcium
    dynamics and (unless ``p.fatigue`` is 0) fatigue; for
    :class:`carpus.dynamics.controls.FESControls` on the ``skeleton="decoupled"`` model."""
    from carpus.activation.fes import (
        FatigueModel,
        FESActivation,
        ForceFrequencyCurve,
        RecruitmentCurve,
    )

    fatigue = FatigueModel(beta=p.beta, p_min=p.p_min, t_fat=p.T_fat, t_rec=p.T_rec,
                           f_ref=p.f_ref) if p.fatigue else None
    return FESActivation(recruitment=RecruitmentCurve(pw_threshold=p.PWd, pw_saturation=p.PWs),
                         force_frequency=ForceFrequencyCurve(q=p.q),
                         calcium=FirstOrderActivation(tau_act=p.tau_act, tau_deact=p.tau_deact),
                         fatigue=fatigue)


def yao2012_model(params: Yao2012Parameters | None = None, **options: Any) -> Any:
    """Compile :func:`yao2012_spec` (a :class:`carpus.Model`)."""
    from carpus.compiler import compile

    return compile(yao2012_spec(params, **options))


def _check_table() -> None:  # used by the tests: defaults equal the parameter table
    from carpus.activation.parameters import yao2012_parameters

    rows = yao2012_parameters()
    default = Yao2012Parameters()
    for f in dataclasses.fields(Yao2012Parameters):
        if f.name in rows and len(rows[f.name].values) == 1:
            if not math.isclose(rows[f.name].values[0], getattr(default, f.name), rel_tol=1e-12):
                raise CarpusError(f"{f.name}: {getattr(default, f.name)} != table")
