"""Forward dynamics of any compiled model: one core for every workflow.

:func:`simulate` integrates, for ``N`` members (parameter sets, controls, initial
states), the multibody dynamics of the model's chain
(:mod:`carpus.dynamics.multibody`: mass matrix, bias and gravity forces, coupled
coordinates, locked coordinates held) driven by its muscles and passive moments::

    M(q) q̈ = Σ_i r_i(q) F_T,i + Σ_p M_p(q, q̇) + τ_ext − h(q, q̇)
    da_i/dt  = the muscle's activation law (its OpenSim class's, or the model's)
    dl_m,i/dt = the muscle's fibre-velocity rule (elastic tendon with a fibre state)

State layout per member: ``[q_free (n_f), q̇_free (n_f), a (n_mus), l_m (n_fib), p (n_fat)]``
(rad or m, per s, unit-free, m, unit-free), where ``n_fat`` counts the muscles with
Yao's FES fatigue (fitness ``p``, which scales the active force) and ``n_fib`` the muscles whose fibre
length is a state. Tendon modes: ``"model"`` (each muscle as its class defines:
a fibre state for an elastic tendon, none for a rigid one), ``"rigid"``, or
``"equilibrium"`` (elastic tendon in static equilibrium at every instant, with the
rigid-tendon fibre velocity; CEINMS's choice).

The integrators are :mod:`carpus.dynamics.integrators` (error-controlled
Dormand-Prince 5(4) or DOP853, an implicit stiff method, or MuJoCo's fixed-step
semi-implicit Euler); members run in threads, each with its own step size and status.

Departures
----------
Joint and coupler functions must be linear (see
:func:`carpus.dynamics.multibody.skeleton`); paths over OpenSim wrap objects are
supported, paths with moving points not yet (a named error). External loads are
constant generalised forces.
"""

from __future__ import annotations

import math
import os
import time as _time
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from carpus._deprecated import renamed
from carpus.activation.dynamics import AbstractActivation, FirstOrderActivation
from carpus.dynamics import _forward_kernels as FK
from carpus.dynamics import integrators as I
from carpus.dynamics.controls import (
    HOLD,
    AbstractControls,
    CallbackControls,
    FESControls,
    as_controls,
)
from carpus.dynamics.multibody import (
    Skeleton,
    constant_mass_matrix,
    lumped_mass_properties,
    skeleton,
)
from carpus.dynamics.passive import (
    CosineMoment,
    EdrichPassiveMoment,
    LinearSpringMoment,
    MonsabertPassiveMoment,
)
from carpus.errors import SpecError
from carpus.geometry._kernels import N_WRAP_OUT
from carpus.geometry.paths import CONDITION_TOLERANCE, PointPathSet, PolynomialPathSet
from carpus.model import Model
from carpus.muscles import _kernels as MK
from carpus.muscles.curves import CURVE_FAMILIES, CurveSet, curve_set
from carpus.muscles.fiber_dynamics import AbstractFiberVelocity, RigidTendon
from carpus.muscles.params import MuscleTendonParameters
from carpus.state import State

__all__ = [
    "STATUS_MESSAGES",
    "TENDON_MODES",
    "ControlClampWarning",
    "MemberStates",
    "SimulationResult",
    "simulate",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

TENDON_MODES = ("model", "rigid", "equilibrium")
METHOD_CODES = {"dopri5": 0, "radau5": 1, "dop853": 2, "semi_implicit": 3}
METHOD_NAMES = {v: k for k, v in METHOD_CODES.items()}

#: Member status: the integrator's codes, plus the model's own failures.
STATUS_MESSAGES: dict[int, str] = dict(I.STATUS_MESSAGES)
STATUS_MESSAGES[1] = ("the model could not be evaluated (a fibre collapsed to its pennation "
                      "height, a non-finite force or a singular mass matrix)")


class ControlClampWarning(UserWarning):
    """Excitations outside the muscles' control limits were clamped (as OpenSim does)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class MemberStates:
    """States of every member at one instant (what a control callback receives).

    Attributes
    ----------
    t : float, s
    q, qdot : (N, n_dof) rad (m), rad/s (m/s); locked coordinates at their values.
    activation : (N, n_mus)
    fiber_length : (N, n_mus) m, NaN for muscles without a fibre state.
    """

    t: float
    q: FloatArray
    qdot: FloatArray
    activation: FloatArray
    fiber_length: FloatArray


@dataclass(frozen=True, slots=True, kw_only=True)
class SimulationResult:
    """Result of :func:`simulate`: trajectories of ``N`` members at ``n_t`` times.

    Attributes
    ----------
    t : (n_t,) s
    q, qdot, qddot : (N, n_t, n_dof) rad (m for sliders), rad/s, rad/s^2; every
        coordinate of the model, locked ones at their held values.
    activation, excitation : (N, n_t, n_mus) unit-free; the excitation after clamping.
    fitness : (N, n_t, n_mus) Yao's FES fatigue state ``p`` (1 where the muscle does not
        fatigue: only the muscles an ``FESControls`` with ``fes.fatigue`` stimulates).
    fiber_length : (N, n_t, n_mus) m (the equilibrium or rigid-tendon fibre when the
        fibre is not a state; with ``derived=False`` NaN there, as in
        :class:`MemberStates`).
    mtu_length : (N, n_t, n_mus) m; tendon_force : (N, n_t, n_mus) N.
    qddot, excitation, mtu_length, tendon_force : None when :func:`simulate` ran with
        ``derived=False`` (states only).
    status : (N,) int, 0 for a member that reached the end; see :data:`STATUS_MESSAGES`.
    message : N strings: "ok" or what went wrong, with the time and state.
    t_reached : (N,) s; n_steps, n_rejected, n_rhs : (N,) int.
    coordinate_names, muscle_names : the model's names.
    method : "dopri5", "dop853", "radau5" or "semi_implicit"; wall_time : s spent
        integrating.
    Rows past a member's ``t_reached`` are NaN.
    """

    t: FloatArray
    q: FloatArray
    qdot: FloatArray
    qddot: FloatArray | None
    activation: FloatArray
    fitness: FloatArray
    excitation: FloatArray | None
    fiber_length: FloatArray
    mtu_length: FloatArray | None
    tendon_force: FloatArray | None
    status: IntArray
    message: tuple[str, ...]
    t_reached: FloatArray
    n_steps: IntArray
    n_rejected: IntArray
    n_rhs: IntArray
    coordinate_names: tuple[str, ...]
    muscle_names: tuple[str, ...]
    method: str
    wall_time: float

    @property
    def ok(self) -> bool:
        """True when every member reached the end."""
        return bool(np.all(self.status == 0))

    @property
    def n_members(self) -> int:
        """Number of members."""
        return int(self.status.shape[0])

    def state(self, index: int = -1, member: int = 0) -> State:
        """The :class:`carpus.State` of ``member`` at output ``index``."""
        return State(q=self.q[member, index], qdot=self.qdot[member, index],
                     activation=self.activation[member, index],
                     fiber_length=self.fiber_length[member, index],
                     fitness=self.fitness[member, index], time=float(self.t[index]))


# ----------------------------------------------------------------------------- physiology
def _physiology(model: Model) -> Any:
    return getattr(model, "physiology", None)


def _curves(model: Model, curves: CurveSet | str | Sequence[CurveSet] | None) -> tuple[CurveSet, ...]:
    n = model.n_muscles
    if isinstance(curves, CurveSet):
        return (curves,) * n
    if isinstance(curves, str):
        return (curve_set(curves),) * n
    if curves is not None:
        sets = tuple(curves)
        if len(sets) != n or not all(isinstance(c, CurveSet) for c in sets):
            raise SpecError(f"simulate: curves must be one CurveSet or {n} of them")
        return sets
    own = getattr(_physiology(model), "curves", None)
    out = []
    for i, tag in enumerate(model.curve_family):
        c = own[i] if own is not None else None
        if c is None and tag in CURVE_FAMILIES:
            c = curve_set(tag)
        if c is None:
            raise SpecError(
                f"simulate: muscle {model.muscle_names[i]!r} of model {model.name!r} has no "
                f"force curves (family tag {tag!r}); pass curves= one of "
                f"{', '.join(sorted(CURVE_FAMILIES))} or CurveSet objects")
        out.append(c)
    return tuple(out)


def _per_muscle(model: Model, value: Any, field_name: str, default: Any, kind: type) -> list:
    n = model.n_muscles
    own = getattr(_physiology(model), field_name, None)
    if value is None:
        return [(own[i] if own is not None and own[i] is not None else default) for i in range(n)]
    if isinstance(value, kind):
        return [value] * n
    if isinstance(value, Mapping):
        base = _per_muscle(model, None, field_name, default, kind)
        for name, v in value.items():
            base[model.muscle(name)] = v
        return base
    vals = list(value)
    if len(vals) != n:
        raise SpecError(f"simulate: {field_name} must be one object, a mapping by muscle name, "
                        f"or {n} objects; got {len(vals)}")
    return vals


def _pad(rows: list[FloatArray]) -> FloatArray:
    width = max([1] + [len(r) for r in rows])
    out = np.zeros((len(rows), width))
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    return out


# ----------------------------------------------------------------------------- packing
def _path_arrays(model: Model, n_free: int) -> tuple:
    from carpus.geometry.osim_wrap import OsimWrappedPathSet

    pp = [s for s in model.paths if isinstance(s, PointPathSet)]
    poly = [s for s in model.paths if isinstance(s, PolynomialPathSet)]
    osim = [s for s in model.paths if isinstance(s, OsimWrappedPathSet)]
    other = [s for s in model.paths
             if not isinstance(s, (PointPathSet, PolynomialPathSet, OsimWrappedPathSet))]
    moving = [s for s in osim if len(s.arrays.moving_point)]
    if other or moving:
        names = [model.muscle_names[int(m)] for s in other + moving for m in s.muscles]
        raise SpecError(
            f"simulate: model {model.name!r}: muscles {', '.join(names[:6])}"
            f"{' ...' if len(names) > 6 else ''} have moving path points or a path kind "
            "that forward dynamics does not support yet")
    if len(pp) > 1 or len(poly) > 1 or len(osim) > 1:
        raise SpecError("simulate: a model with more than one path set of a kind is not supported")
    tol = CONDITION_TOLERANCE
    if pp:
        s = pp[0]
        n_m, n_p = s.point_segment.shape
        n_s = len(s.slot_row)
        ppa = (np.ascontiguousarray(s.muscles, np.int64), s.point_segment, s.point_local,
               s.n_points, s.condition_coordinate, s.condition_range[..., 0] - tol,
               s.condition_range[..., 1] + tol, s.slot_row, s.slot_after, s.slot_cylinders,
               s.slot_condition_coordinate, s.slot_condition_range[..., 0] - tol,
               s.slot_condition_range[..., 1] + tol, s.cylinder_segment, s.cylinder_point,
               s.cylinder_axis, s.cylinder_side, s.cylinder_radius)
    else:
        n_m, n_p, n_s = 0, 1, 0
        zi, zf = np.zeros((0, 1), np.int64), np.zeros((0, 1))
        ppa = (np.zeros(0, np.int64), zi, np.zeros((0, 1, 3)), np.zeros(0, np.int64), zi, zf, zf,
               np.zeros(0, np.int64), np.zeros(0, np.int64), zi, zi, zf, zf,
               np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
               np.zeros(0))
    ppa = tuple(np.ascontiguousarray(a) for a in ppa)
    if poly:
        s = poly[0]
        polya = (np.ascontiguousarray(s.muscles, np.int64),
                 np.ascontiguousarray(s.exponents, np.int64),
                 np.ascontiguousarray(s.coefficients, np.float64))
    else:
        polya = (np.zeros(0, np.int64), np.zeros((0, model.n_dof), np.int64), np.zeros((0, 0)))
    if osim:
        s = osim[0]
        osa = (np.ascontiguousarray(s.muscles, np.int64),) + tuple(
            np.ascontiguousarray(a) for a in s.arrays.kernel_args())
    else:
        osa = _no_osim_paths()
    return ppa, polya, osa, (n_m, n_p, n_s)


def _no_osim_paths() -> tuple:
    """Empty OpenSim wrap-path arrays (the kernel's argument types, no muscle)."""
    i0, f0 = np.zeros(0, np.int64), np.zeros(0)
    return (i0, np.zeros(1, np.int64), i0, np.zeros((0, 3)), i0, f0, f0, i0,
            np.zeros(1, np.int64), i0, i0, i0, i0, i0, i0, np.zeros((0, 3, 3)), np.zeros((0, 3)),
            np.zeros((0, 3)), i0, i0, np.zeros(0, np.bool_))


def _osim_work_sizes(osa: tuple) -> tuple[int, int, int]:
    """(muscles, most points of one muscle, most wraps of one muscle) of the wrap paths."""
    pt0, wr0 = osa[1], osa[8]
    max_pt = max([1] + [int(pt0[m + 1] - pt0[m]) for m in range(len(pt0) - 1)])
    max_w = max([1] + [int(wr0[m + 1] - wr0[m]) for m in range(len(wr0) - 1)])
    return len(osa[0]), max_pt, max_w


_KINEMATIC_FIELDS = ("parent", "hinge_first", "hinge_count", "hinge_axis", "hinge_point",
                     "hinge_translation", "segment_rotation", "segment_offset", "hinge_offset",
                     "hinge_gradient", "all_offset", "all_gradient", "free")


def _check_same_geometry(n: int, model: Model, base: Model, msk: Any, sk: Any, n_f: int) -> None:
    """Members share member 0's paths and joints (only their mass properties, muscles,
    passive moments and gravity are their own): refuse a member whose geometry differs
    rather than integrate it silently on member 0's."""
    for name in _KINEMATIC_FIELDS:
        if not np.array_equal(getattr(msk, name), getattr(sk, name)):
            raise SpecError(f"simulate: member {n}'s model {model.name!r} has other joints than "
                            f"member 0's ({name} differs); run models with different joints "
                            "in separate calls")
    mine, theirs = _path_arrays(model, n_f), _path_arrays(base, n_f)
    for a_set, b_set in zip(mine[:3], theirs[:3], strict=True):
        for a, b in zip(a_set, b_set, strict=True):
            if a.shape != b.shape or not np.array_equal(a, b):
                raise SpecError(f"simulate: member {n}'s model {model.name!r} has other muscle "
                                "paths than member 0's; members of one call share their "
                                "geometry (run models with different paths in separate calls)")


def _passive_arrays(model: Model, free: IntArray) -> tuple[IntArray, IntArray, FloatArray]:
    codes, coords, params = [], [], []
    where = {int(c): k for k, c in enumerate(free)}
    for pm in model.passive_moments:
        j = where.get(model.coordinate(pm.coordinate), -1)
        if isinstance(pm, MonsabertPassiveMoment):
            codes.append(FK.PASSIVE_MONSABERT)
            b = [pm.positive, pm.negative]
            params.append([v for br in b for v in (br.m_max, br.theta_max, br.k, br.zeta)]
                          + [pm.damping])
        elif isinstance(pm, EdrichPassiveMoment):
            codes.append(FK.PASSIVE_EDRICH)
            params.append([pm.k1, pm.k2, pm.k3, pm.k4, pm.k5, pm.damping])
        elif isinstance(pm, LinearSpringMoment):
            codes.append(FK.PASSIVE_LINEAR)
            params.append([pm.stiffness, pm.rest, pm.damping])
        elif isinstance(pm, CosineMoment):
            codes.append(FK.PASSIVE_COSINE)
            params.append([pm.amplitude, pm.phase])
        else:
            raise SpecError(f"simulate: passive moment {type(pm).__name__} on {pm.coordinate!r} "
                            "has no compiled form (supported: MonsabertPassiveMoment, "
                            "EdrichPassiveMoment, LinearSpringMoment, CosineMoment)")
        coords.append(j)
    return (np.array(codes, np.int64), np.array(coords, np.int64),
            _pad([np.asarray(p, float) for p in params]) if params else np.zeros((0, 1)))


@dataclass(frozen=True, slots=True)
class _Packed:
    shared: tuple
    members: list[tuple]
    n_free: int
    n_fib: int
    fiber_muscles: IntArray
    free: IntArray
    q_fixed: FloatArray
    dims: tuple[int, ...]
    knots: list[tuple[FloatArray, FloatArray, int]]
    equilibrium: list[tuple]
    fatigue_muscles: IntArray
    osim_dims: tuple[int, int, int]


def _writeable(a: Any) -> Any:
    """A C-contiguous, writeable copy: one array type per argument, one compilation."""
    return np.array(a, order="C", copy=True) if isinstance(a, np.ndarray) else a


def _massless_check(model: Model, sk: Skeleton, shared_geo: tuple, n_f: int) -> None:
    from carpus.dynamics.multibody import _many
    g = np.zeros(3)
    mm = np.empty((1, n_f, n_f))
    h = np.empty((1, n_f))
    q = np.zeros((1, n_f))
    _many(*shared_geo, sk.mass, sk.com, sk.inertia, g, q, q.copy(), mm, h)
    diag = np.diag(mm[0])
    scale = max(float(diag.max(initial=0.0)), 1e-300)
    eig = np.linalg.eigvalsh(mm[0]) if n_f else np.zeros(0)
    if n_f and (diag.max() <= 0.0 or eig.min() <= 1e-12 * scale):
        bad = [model.coordinate_names[int(sk.free[j])] for j in range(n_f) if diag[j] <= 1e-12 * scale] \
            or [model.coordinate_names[int(c)] for c in sk.free]
        massless = [model.segment_names[s] for s in range(model.n_segments)
                    if model.segment_mass[s] == 0.0 and np.all(np.diag(model.segment_inertia[s]) == 0)]
        raise SpecError(
            f"simulate: model {model.name!r} has no inertia along {', '.join(bad)}: the bodies "
            f"these coordinates move are massless ({', '.join(massless[:8])}"
            f"{' ...' if len(massless) > 8 else ''}); give them mass and inertia (e.g. "
            "wrist_hand_wrist6.osim's 0.45 kg hand) or lock the coordinates")


def _pack(models: Sequence[Model], controls: Sequence[AbstractControls], t_span: tuple[float, float],
          curves: Any, activation: Any, fiber_velocity: Any, tendon: str,
          loads: Sequence[FloatArray | None]) -> _Packed:
    base = models[0]
    sk = skeleton(base)
    free = sk.free
    n_f = len(free)
    if n_f == 0:
        raise SpecError(f"simulate: every coordinate of model {base.name!r} is locked")
    locked = np.setdiff1d(np.arange(base.n_dof), free)
    q_fixed = np.array(base.coordinate_default, dtype=np.float64)
    hoff = sk.hinge_offset + sk.hinge_gradient[:, locked] @ q_fixed[locked]
    hgrad = np.ascontiguousarray(sk.hinge_gradient[:, free])
    all_off = sk.all_offset + sk.all_gradient[:, locked] @ q_fixed[locked]
    all_grad = np.ascontiguousarray(sk.all_gradient[:, free])
    geo = (sk.parent, sk.hinge_first, sk.hinge_count, sk.hinge_axis, sk.hinge_point,
           sk.hinge_translation, sk.segment_rotation, sk.segment_offset, hoff, hgrad)
    _massless_check(base, sk, geo, n_f)
    ppa, polya, osa, dims = _path_arrays(base, n_f)
    n_mus = base.n_muscles
    fibre_rules = _per_muscle(base, fiber_velocity, "fiber_velocity", RigidTendon(),
                              AbstractFiberVelocity)
    rigid_flags = getattr(_physiology(base), "rigid_tendon", None)
    mode = np.empty(n_mus, np.int64)
    for i in range(n_mus):
        rigid = isinstance(fibre_rules[i], RigidTendon) or (rigid_flags is not None and rigid_flags[i])
        if tendon == "rigid" or (tendon == "model" and rigid):
            mode[i] = FK.RIGID
        elif tendon == "equilibrium":
            mode[i] = FK.EQUILIBRIUM
        else:
            mode[i] = FK.FIBER_STATE
    fiber_muscles = np.flatnonzero(mode == FK.FIBER_STATE).astype(np.int64)
    state_index = np.full(n_mus, -1, np.int64)
    state_index[fiber_muscles] = np.arange(len(fiber_muscles))
    acts = _per_muscle(base, activation, "activation", FirstOrderActivation(), AbstractActivation)
    akern = []
    for i, a in enumerate(acts):
        k = a.kernel if isinstance(a, AbstractActivation) else None
        if k is None:
            raise SpecError(f"simulate: activation law of muscle {base.muscle_names[i]!r} "
                            f"({type(a).__name__}) has no compiled kernel")
        akern.append(k)
    fkern = [f.kernel for f in fibre_rules]
    pm_code, pm_free, _ = _passive_arrays(base, free)
    knot_cache: dict[tuple[int, int], tuple] = {
        (id(ctl), id(base)): ctl.knots(base, t_span) for ctl in controls}
    fat_index, fat_muscles, fat_rows = _fatigue_layout(base, controls, mode, n_f,
                                                       len(fiber_muscles))
    shared = (geo + (all_off, all_grad, free, q_fixed) + ppa + polya
              + (mode, state_index, np.array([k[0] for k in fkern], np.int64),
                 np.array([k[0] for k in akern], np.int64), pm_code, pm_free, fat_index)
              + (osa,))
    members = []
    knots = []
    first = None
    cache: dict[int, tuple] = {}
    eq_tables: dict[int, tuple] = {}
    const_of: dict[int, FloatArray | None] = {}
    all_constant = True
    for n, model in enumerate(models):
        if n and (model.n_muscles != n_mus or model.n_dof != base.n_dof
                  or model.n_segments != base.n_segments):
            raise SpecError(f"simulate: member {n}'s model {model.name!r} differs in shape from "
                            f"member 0's {base.name!r}; members must share coordinates, segments "
                            "and muscles")
        if id(model) not in cache:
            cs = _curves(model, curves) if n_mus else ()
            if n_mus:
                kinds, cp, mp = MuscleTendonParameters.from_model(model, curves=cs)._packed
            else:
                kinds, cp, mp = (np.zeros((0, 4), np.int64), np.zeros((0, 4, 1)),
                                 np.zeros((0, MK.N_PARAM)))
            if first is None:
                first = (kinds, cp, mp)
            elif kinds.shape != first[0].shape or cp.shape != first[1].shape:
                raise SpecError(f"simulate: member {n}'s muscles use curve kinds of another shape")
            fr = fibre_rules if model is base else _per_muscle(
                model, fiber_velocity, "fiber_velocity", RigidTendon(), AbstractFiberVelocity)
            ac = acts if model is base else _per_muscle(
                model, activation, "activation", FirstOrderActivation(), AbstractActivation)
            msk = skeleton(model) if model is not base else sk
            if model is not base:
                _check_same_geometry(n, model, base, msk, sk, n_f)
            eq_curves = [r.equilibrium_curves(c) for r, c in zip(fr, cs, strict=True)]
            same = all(e is c for e, c in zip(eq_curves, cs, strict=True))
            eq_tables[id(model)] = ((kinds, cp, mp) if same else
                                    MuscleTendonParameters.from_model(model, curves=eq_curves)._packed)
            lumped = lumped_mass_properties(*geo, msk.mass, msk.com, msk.inertia)
            grav = np.ascontiguousarray(model.gravity, np.float64)
            m_const = constant_mass_matrix(*geo, *lumped, grav)
            if m_const is None:
                all_constant = False
            const_of[id(model)] = m_const
            cache[id(model)] = (*lumped,
                                np.ascontiguousarray(model.gravity, np.float64), kinds, cp, mp,
                                _pad([f.kernel[1] for f in fr]), _pad([a.kernel[1] for a in ac]),
                                np.ascontiguousarray(model.min_activation, np.float64),
                                np.ascontiguousarray(model.max_activation, np.float64),
                                _passive_arrays(model, free)[2])
        ctl = controls[n if len(controls) > 1 else 0]
        key = (id(ctl), id(model))
        if key not in knot_cache:
            knot_cache[key] = ctl.knots(model, t_span)
        tk, uk, cm = knot_cache[key]
        knots.append((tk, uk, cm))
        tau_ext = np.zeros(n_f) if loads[n] is None else np.asarray(loads[n], float)[free]
        members.append(cache[id(model)] + (tau_ext, np.ascontiguousarray(tk),
                                           np.array(uk, dtype=np.float64, order="C"),
                                           np.int64(HOLD if cm == HOLD else FK.LINEAR),
                                           fat_rows[n if len(fat_rows) > 1 else 0]))
    # a mass matrix that no pose changes (and no bias forces): the chain's dynamics are
    # skipped in the right-hand side (Yao 2012's rotors); every member must have one
    members = [mem + (const_of[id(models[k])] if all_constant else np.zeros((n_f, n_f)),)
               for k, mem in enumerate(members)]
    shared = shared + (np.array([all_constant]),)
    return _Packed(shared=tuple(tuple(_writeable(b) for b in a) if isinstance(a, tuple)
                                else _writeable(a) for a in shared),
                   members=[tuple(_writeable(a) for a in mem) for mem in members], n_free=n_f, n_fib=len(fiber_muscles),
                   fiber_muscles=fiber_muscles, free=free, q_fixed=q_fixed, dims=dims + (n_mus,),
                   knots=knots,
                   equilibrium=[eq_tables[id(m)] for m in models],
                   fatigue_muscles=fat_muscles, osim_dims=_osim_work_sizes(osa))


def _fatigue_layout(model: Model, controls: Sequence[AbstractControls], mode: IntArray,
                    n_f: int, n_fib: int) -> tuple[IntArray, IntArray, list[FloatArray]]:
    """Fitness states of Yao's FES fatigue: the stimulated muscles of FESControls whose
    ``fes.fatigue`` is set. Returns each muscle's state index (-1: none), the fatigued
    muscles, and per controls record the (n_mus, 4) rows [p_min, T_fat, T_rec, lambda]."""
    n_mus = model.n_muscles
    index = np.full(n_mus, -1, np.int64)
    sets, rows = [], []
    for ctl in controls:
        fes = getattr(ctl, "fes", None)
        fatigue = getattr(fes, "fatigue", None) if isinstance(ctl, FESControls) else None
        row = np.zeros((n_mus, 4))
        row[:, 1:3] = 1.0
        names: tuple[str, ...] = ()
        if fatigue is not None:
            names = tuple(ctl.protocol.muscle_names)
            lam = fatigue.frequency_factor(np.asarray(ctl.protocol.frequency, dtype=np.float64))
            for c, name in enumerate(names):
                i = model.muscle(name)
                row[i] = (fatigue.p_min, fatigue.t_fat, fatigue.t_rec, float(lam[c]))
        sets.append(names)
        rows.append(row)
    if len(set(sets)) > 1:
        raise SpecError("simulate: members must fatigue the same muscles (one FES protocol's "
                        "muscle set for every member)")
    muscles = np.array([model.muscle(nm) for nm in sets[0]], np.int64)
    for k, i in enumerate(muscles):
        if mode[i] == FK.FIBER_STATE:
            raise SpecError(f"simulate: FES fatigue of muscle {model.muscle_names[i]!r} needs a "
                            "rigid or equilibrium tendon (tendon='rigid' or 'equilibrium')")
        index[i] = 2 * n_f + n_mus + n_fib + k
    return index, muscles, rows


def _work(packed: _Packed, base: Model) -> tuple:
    n_f = packed.n_free
    n_m, n_p, n_s, n_mus = packed.dims
    n_seg, n_h = base.n_segments, len(base.hinge_segment)
    n_all = len(base.all_coordinate_names)
    return (np.empty(n_h), np.empty((1, n_seg, 3, 3)), np.empty((1, n_seg, 3)),
            np.empty((1, n_seg, 3, n_f)), np.empty((1, n_seg, 3, n_f)), np.empty((n_h, 3)),
            np.empty((n_h, 3)), np.empty((n_f, n_f)), np.empty(n_f), np.empty(n_f),
            np.empty(n_f), np.empty((1, n_all)), np.empty((1, max(n_m, 1))),
            np.empty((1, max(n_m, 1), n_f)), np.empty((1, max(n_s, 1)), np.int64),
            np.zeros((1, max(n_s, 1), N_WRAP_OUT)), np.empty((n_p, 3)), np.empty((n_p, 3, n_f)),
            np.empty((3, n_f)), np.empty((3, n_f)), np.empty(N_WRAP_OUT), np.empty(N_WRAP_OUT),
            np.empty(9), np.zeros(n_seg, np.bool_), np.empty(n_p, np.int64), np.zeros((1, 1, 6)),
            np.zeros(n_mus), np.zeros((n_mus, n_f)), np.empty(n_f), np.empty(base.n_dof),
            np.empty(MK.N_OUT), np.empty((n_seg, 25)), np.empty((6, n_f)),
            _osim_work(packed.osim_dims, n_f, n_seg))


def _osim_work(dims: tuple[int, int, int], n_f: int, n_seg: int) -> tuple:
    """Scratch of the OpenSim wrap-path kernel (``_osim_wrap_kernels._poses``), one pose."""
    from carpus.geometry import _osim_wrap_kernels as OK

    n_om, max_pt, max_w = dims
    return (np.empty((1, max(n_om, 1))), np.empty((1, max(n_om, 1), n_f)), np.empty((1, 1, 6)),
            np.empty((1, 0, 3)), np.empty((1, 0, 3, n_f)), np.zeros(n_seg, np.bool_),
            np.empty((max_pt, 3)), np.empty(max_pt, np.bool_),
            np.empty(max_pt + 2 * max_w, np.int64), np.empty((max_w, 2, 3)), np.empty(max_w),
            np.empty((max_w, 2), np.bool_), np.empty((max_w, 2, 3)), np.empty((max_w, 3, 3)),
            np.empty((max_w, 3)), np.empty(max_w, np.int64), np.empty(max_w, np.int64),
            np.empty((3, 4, 4)), np.empty(OK.FAN_ROWS * OK.FAN_SAMPLES), np.empty((3, n_f)),
            np.empty((3, n_f)))


# ----------------------------------------------------------------------------- initial state
def _initial(model: Model, packed: _Packed, member: tuple, x0: State | None, t0: float,
             work: tuple, tables: tuple) -> FloatArray:
    n_f, n_mus, n_fib = packed.n_free, model.n_muscles, packed.n_fib
    y = np.zeros(2 * n_f + n_mus + n_fib + len(packed.fatigue_muscles))
    y[2 * n_f + n_mus + n_fib:] = 1.0  # fitness (Yao's p): fresh muscles
    if x0 is not None and x0.fitness is not None and len(packed.fatigue_muscles):
        fit0 = np.asarray(x0.fitness, dtype=np.float64)
        if fit0.shape != (n_mus,) or not np.all((fit0 > 0) & (fit0 <= 1)):
            raise SpecError(f"simulate: x0.fitness must hold {n_mus} values in (0, 1]; "
                            f"got {fit0!r:.80}")
        y[2 * n_f + n_mus + n_fib:] = fit0[packed.fatigue_muscles]
    q = np.array(model.coordinate_default, dtype=np.float64) if x0 is None else \
        model.check_q(x0.q, "x0.q")
    qd = np.zeros(model.n_dof) if x0 is None else model.check_q(x0.qdot, "x0.qdot")
    if q.ndim != 1:
        raise SpecError(f"simulate: x0.q must be one pose of shape ({model.n_dof},); got {q.shape}")
    locked = np.setdiff1d(np.arange(model.n_dof), packed.free)
    if locked.size and np.any(np.abs(q[locked] - packed.q_fixed[locked]) > 1e-12):
        j = int(locked[np.argmax(np.abs(q[locked] - packed.q_fixed[locked]))])
        raise SpecError(f"simulate: x0 moves locked coordinate {model.coordinate_names[j]!r} "
                        f"({q[j]!r} rad; it is held at {packed.q_fixed[j]!r})")
    y[:n_f] = q[packed.free]
    y[n_f:2 * n_f] = qd[packed.free]
    uk = member[14]
    u0 = np.clip(uk[0], model.min_activation, model.max_activation)
    act = u0 if x0 is None or x0.activation is None else np.asarray(x0.activation, float)
    if act.shape != (n_mus,) or not np.all(np.isfinite(act)):
        raise SpecError(f"simulate: x0.activation must hold {n_mus} finite values; got {act!r:.80}")
    y[2 * n_f:2 * n_f + n_mus] = act
    if n_fib:
        # static equilibrium of every fibre at the initial pose (OpenSim's equilibrateMuscles)
        dy = np.empty_like(y)
        fout = np.zeros((4, n_mus))
        FK.evaluate(t0, y, dy, packed.shared, member, work, True, fout)
        lmt = fout[0]
        kinds, cp, mp = tables  # the muscle class's equilibrium curves
        given = None if x0 is None else x0.fiber_length
        for k, i in enumerate(packed.fiber_muscles):
            if given is not None and np.isfinite(given[i]):
                y[2 * n_f + n_mus + k] = float(given[i])
                continue
            out = np.empty(MK.N_OUT)
            MK._one(kinds[i], cp[i], mp[i], float(lmt[i]), 0.0, float(act[i]), True, False, 0.3,
                    1.8, 1e-12, 100, out)
            y[2 * n_f + n_mus + k] = out[MK.O_LM]
    return y


# ----------------------------------------------------------------------------- driver
def _clamp_warning(model: Model, knots: list) -> None:
    lo, hi = model.min_activation, model.max_activation
    bad = set()
    for _, uk, _ in knots:
        for i in np.flatnonzero(np.any((uk < lo - 1e-15) | (uk > hi + 1e-15), axis=0)):
            bad.add(model.muscle_names[int(i)])
    if bad:
        warnings.warn(f"excitations outside the control limits were clamped for "
                      f"{', '.join(sorted(bad))} (as OpenSim clamps controls)",
                      ControlClampWarning, stacklevel=3)


def _source_tag() -> str:
    """A name for the right-hand side's current source (see :func:`integrators.bind`)."""
    import hashlib
    from pathlib import Path

    from carpus.activation import dynamics as act_dyn
    from carpus.dynamics import multibody
    from carpus.geometry import _kernels as geo_kernels
    from carpus.geometry import _osim_wrap_kernels as osim_kernels
    from carpus.muscles import fiber_dynamics

    digest = hashlib.sha1()
    for mod in (FK, multibody, geo_kernels, MK, fiber_dynamics, act_dyn, osim_kernels):
        digest.update(Path(mod.__file__).read_bytes())
    return "forward_" + digest.hexdigest()[:12]


_BOUND = I.bind(FK.rhs, _source_tag())


def _free_count(shared: tuple) -> int:
    """The number of free coordinates (the state's positions) of a packed ``shared``."""
    return int(shared[12].shape[0])


def _run(method: int, shared: tuple, member: tuple, work: tuple, y0: FloatArray,
         t_out: FloatArray, breaks: FloatArray, rtol: float, atol: FloatArray, h0: float,
         max_step: float, max_steps: int, detect: bool, out: FloatArray, y_end: FloatArray,
         fout: FloatArray, fixed_step: float = 0.0) -> tuple:
    data = (shared, member, work, fout)
    if method == 3:  # positions: the free coordinates, whose derivatives are the speeds
        return _BOUND.semi_implicit_euler(data, y0, t_out, breaks, fixed_step, _free_count(shared),
                                          max_steps, out, y_end)
    if method in (0, 2):
        kernel = _BOUND.dopri5 if method == 0 else _BOUND.dop853
        if fixed_step > 0.0:
            return kernel(data, y0, t_out, breaks, rtol, atol, fixed_step, fixed_step,
                          max_steps, out, y_end, False, True)
        return kernel(data, y0, t_out, breaks, rtol, atol, h0, max_step, max_steps, out, y_end,
                      detect, False)
    return _BOUND.radau5(data, y0, t_out, breaks, rtol, atol, h0, max_step, max_steps, out,
                         y_end, False)


def _integrate_member(method: int, packed: _Packed, member: tuple, work: tuple, y0: FloatArray,
                      t_out: FloatArray, settings: Any, n_mus: int, derived: bool = True) -> tuple:
    n_y = y0.size
    out = np.full((t_out.size, n_y), np.nan)
    atol = np.broadcast_to(np.asarray(getattr(settings, "atol", 1.0), float), (n_y,)).copy()
    fout = np.zeros((4, n_mus))
    detect = bool(getattr(settings, "detect_stiffness", False))
    fixed = float(settings.step if method == 3 else getattr(settings, "fixed_step", 0.0))
    knots = member[13]
    # every knot is a breakpoint: held controls jump there, interpolated ones kink
    breaks = np.ascontiguousarray(knots[(knots > t_out[0]) & (knots < t_out[-1])])
    y_end = np.empty(n_y)
    status, ns, nr, nf, t_reached = _run(method, packed.shared, member, work, y0.copy(), t_out,
                                         breaks, float(getattr(settings, "rtol", 1.0)), atol,
                                         float(getattr(settings, "h0", 0.0)),
                                         float(getattr(settings, "max_step", 0.0)),
                                         int(settings.max_steps), detect, out, y_end, fout, fixed)
    total = np.array([ns, nr, nf], np.int64)
    y = y_end
    res, acc = _outputs(packed, member, work, t_out, out, n_mus) if derived else (None, None)
    return out, y, int(status), float(t_reached), total, res, acc


@numba.njit(cache=True, nogil=True)
def _outputs_kernel(t, ys, shared, member, work, n_f, res, acc):  # pragma: no cover
    """MTU length, tendon force, excitation, fibre length (res (n_t, 4, n_mus)) and the
    free accelerations (acc (n_t, n_f)) at each output row that was reached."""
    dy = np.empty(ys.shape[1])
    fout = np.zeros((res.shape[1], res.shape[2]))
    for k in range(t.shape[0]):
        reached = True
        for c in range(ys.shape[1]):
            if not np.isfinite(ys[k, c]):
                reached = False
                break
        if not reached:
            continue
        FK.evaluate(t[k], ys[k], dy, shared, member, work, True, fout)
        res[k] = fout
        for j in range(n_f):
            acc[k, j] = dy[n_f + j]


def _outputs(packed: _Packed, member: tuple, work: tuple, t: FloatArray, ys: FloatArray,
             n_mus: int) -> tuple[FloatArray, FloatArray]:
    res = np.full((t.size, 4, n_mus), np.nan)
    acc = np.full((t.size, packed.n_free), np.nan)
    _outputs_kernel(np.ascontiguousarray(t, np.float64), np.ascontiguousarray(ys), packed.shared,
                    member, work, packed.n_free, res, acc)
    return res, acc


def _as_list(value: Any, kind: type | tuple) -> list:
    if value is None or isinstance(value, kind):
        return [value]
    vals = list(value)
    if not vals:
        raise SpecError("simulate: an empty batch")
    return vals


def simulate(
    model: Model | Sequence[Model],
    controls: Any = None,
    t_span: tuple[float, float] = (0.0, 1.0),
    x0: State | Sequence[State] | None = None,
    *,
    settings: Any = None,
    report_interval: float = 0.001,
    t_out: FloatArray | None = None,
    tendon: str = "model",
    curves: Any = None,
    activation: Any = None,
    fiber_velocity: Any = None,
    generalized_forces: FloatArray | None = None,
    threads: int | None = None,
    progress: Callable[[int, int, Mapping[str, Any]], None] | None = None,
    derived: bool = True,
) -> SimulationResult:
    """Integrate a model's forward dynamics for one or many members.

    Parameters
    ----------
    model : Model, or a sequence of N models with the same coordinates, segments and
        muscles (parameter sets: muscle parameters, curves, inertia, gravity, passive
        moments may differ; geometry is member 0's).
    controls : excitations: a mapping muscle -> constant, a
        :class:`~carpus.dynamics.controls.ConstantControls`, ``TableControls`` or
        ``CallbackControls``, or a sequence of N of them; None is all zero.
    t_span : (t0, t1) s.
    x0 : initial :class:`carpus.State` (q, qdot, optional activation and
        fiber_length), or N of them. Default: the model's default pose at rest,
        activations equal to the first excitations, fibres in static equilibrium.
    settings : ``carpus.dynamics.integrators.ExplicitSettings`` (default),
        ``ImplicitSettings`` (tolerances, step limits) or ``SemiImplicitSettings``
        (fixed-step semi-implicit Euler, MuJoCo's integrator).
    report_interval : s between outputs (ignored with ``t_out``).
    t_out : (n_t,) output times within t_span, increasing.
    tendon : "model", "rigid" or "equilibrium" (see the module docstring).
    curves, activation, fiber_velocity : override the muscles' own (one object, a
        mapping by muscle name, or one per muscle).
    generalized_forces : (n_dof,) or (N, n_dof) constant external generalised forces
        (N m, N) added to the balance.
    threads : worker threads for batches (default: the machine's cores).
    progress : ``progress(done, total, info)`` after each member or control period.
    derived : False: states only (as OpenSim's ``Manager`` records them): the outputs that
        need the right-hand side at each output time (``qddot``, ``excitation``,
        ``mtu_length``, ``tendon_force``, non-state fibre lengths) are not computed, and
        their fields are None (the states are the same as with ``derived=True``).

    Returns
    -------
    SimulationResult
        With one status and message per member; a failing member stops at its
        ``t_reached`` and leaves NaN rows after it, the others go on.
    """
    models = _as_list(model, Model)
    if not all(isinstance(m, Model) for m in models):
        raise SpecError("simulate: model must be a compiled carpus.Model or a sequence of them")
    if tendon not in TENDON_MODES:
        raise SpecError(f"simulate: tendon must be one of {', '.join(TENDON_MODES)}; got {tendon!r}")
    t0, t1 = (float(v) for v in t_span)
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise SpecError(f"simulate: t_span must be two finite times with t1 > t0; got {t_span!r}")
    if isinstance(controls, (AbstractControls, Mapping)) or controls is None:
        ctl_list = [as_controls(controls)]
    else:
        ctl_list = [as_controls(c) for c in controls]
    x0_list = _as_list(x0, State)
    n = max(len(models), len(ctl_list), len(x0_list))
    for what, lst in (("model", models), ("controls", ctl_list), ("x0", x0_list)):
        if len(lst) not in (1, n):
            raise SpecError(f"simulate: {len(lst)} {what} for a batch of {n} members")
    models = models * n if len(models) == 1 else models
    ctl_list_n = ctl_list * n if len(ctl_list) == 1 else ctl_list
    x0_list = x0_list * n if len(x0_list) == 1 else x0_list
    if settings is None:
        settings = I.ExplicitSettings()
    method = METHOD_CODES[settings.method]
    if t_out is None:
        step = float(report_interval)
        if not (step > 0 and math.isfinite(step)):
            raise SpecError(f"simulate: report_interval must be > 0 s; got {report_interval!r}")
        k = int(math.floor((t1 - t0) / step + 1e-9))
        times = t0 + step * np.arange(k + 1)
        if times[-1] < t1 - 1e-12 * max(1.0, abs(t1)):
            times = np.append(times, t1)
    else:
        times = np.asarray(t_out, dtype=np.float64)
        if times.ndim != 1 or times.size < 2 or np.any(np.diff(times) <= 0) \
                or times[0] < t0 - 1e-12 or times[-1] > t1 + 1e-12:
            raise SpecError("simulate: t_out must increase within t_span and hold >= 2 times")
        times = np.unique(np.concatenate([[t0], times, [t1]]))
    gen = np.zeros(models[0].n_dof) if generalized_forces is None else \
        np.asarray(generalized_forces, dtype=np.float64)
    if gen.shape not in ((models[0].n_dof,), (n, models[0].n_dof)) or not np.all(np.isfinite(gen)):
        raise SpecError(f"simulate: generalized_forces must be finite with shape "
                        f"({models[0].n_dof},) or ({n}, {models[0].n_dof}); got {gen.shape}")
    loads = [gen if gen.ndim == 1 else gen[i] for i in range(n)]
    closed_loop = [c for c in ctl_list_n if isinstance(c, CallbackControls)]
    if closed_loop and len({id(c) for c in ctl_list_n}) != 1:
        raise SpecError("simulate: a callback controller drives every member (pass one)")
    packed = _pack(models, ctl_list_n if not closed_loop else ctl_list_n[:1], (t0, t1), curves,
                   activation, fiber_velocity, tendon, loads)
    if not closed_loop:
        _clamp_warning(models[0], packed.knots)
    members = packed.members
    works = [_work(packed, models[0]) for _ in range(n)]
    y0s = [_initial(models[i], packed, members[i], x0_list[i], t0, works[i],
                    packed.equilibrium[i]) for i in range(n)]
    wall = _time.perf_counter()
    if closed_loop:
        result = _closed_loop(closed_loop[0], models, packed, members, works, y0s, times,
                              settings, method, progress, derived)
    else:
        result = _open_loop(packed, members, works, y0s, times, settings, method, n,
                            models[0].n_muscles, threads, progress, derived)
    wall = _time.perf_counter() - wall
    return _assemble(models[0], packed, members, works, times, result, method, wall)


def _open_loop(packed, members, works, y0s, times, settings, method, n, n_mus, threads,
               progress, derived) -> list:
    def one(i: int) -> tuple:
        return _integrate_member(method, packed, members[i], works[i], y0s[i], times, settings,
                                 n_mus, derived)

    n_threads = min(n, threads or os.cpu_count() or 1)
    if n == 1 or n_threads == 1:
        out = []
        for i in range(n):
            out.append(one(i))
            if progress is not None:
                progress(i + 1, n, {"member": i})
        return out
    results: list = [None] * n
    done = 0
    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        futures = {pool.submit(one, i): i for i in range(n)}
        for fut in futures:
            results[futures[fut]] = fut.result()
            done += 1
            if progress is not None:
                progress(done, n, {"member": futures[fut]})
    return results


def _closed_loop(ctl: CallbackControls, models, packed, members, works, y0s, times, settings,
                 method, progress, derived) -> list:
    n = len(members)
    base = models[0]
    period = 1.0 / ctl.rate
    t0, t1 = float(times[0]), float(times[-1])
    edges = t0 + period * np.arange(int(math.floor((t1 - t0) / period + 1e-9)) + 1)
    if edges[-1] < t1 - 1e-12:
        edges = np.append(edges, t1)
    n_y = y0s[0].size
    outs = [np.full((times.size, n_y), np.nan) for _ in range(n)]
    n_mus = base.n_muscles
    ress = [np.full((times.size, 4, n_mus), np.nan) if derived else None for _ in range(n)]
    accs = [np.full((times.size, packed.n_free), np.nan) if derived else None for _ in range(n)]
    ys = [y.copy() for y in y0s]
    status = [0] * n
    t_reached = [t0] * n
    totals = [np.zeros(3, np.int64) for _ in range(n)]
    for k in range(len(edges) - 1):
        a, b = float(edges[k]), float(edges[k + 1])
        u = ctl.call(base, a, _member_states(base, packed, ys, a), n)
        for i in range(n):
            members[i][14][:] = u[i][None, :]
        seg_t = np.concatenate([[a], times[(times > a) & (times < b)], [b]])
        for i in range(n):
            if status[i] != 0:
                continue
            out, y, st, tr, tot, res, acc = _integrate_member(
                method, packed, members[i], works[i], ys[i], seg_t, settings, base.n_muscles,
                derived)
            idx = np.searchsorted(times, seg_t)
            # each period's outputs with that period's excitations; a period's end is the
            # next one's start, which overwrites it
            keep = (idx < times.size) & (times[np.minimum(idx, times.size - 1)] == seg_t)
            keep[-1] = keep[-1] and b >= float(times[-1])
            outs[i][idx[keep]] = out[keep]
            if derived:
                ress[i][idx[keep]] = res[keep]
                accs[i][idx[keep]] = acc[keep]
            ys[i], status[i], t_reached[i] = y, st, tr
            totals[i] += tot
        if progress is not None:
            progress(k + 1, len(edges) - 1, {"t": b})
    return [(outs[i], ys[i], status[i], t_reached[i], totals[i], ress[i], accs[i])
            for i in range(n)]


def _member_states(model: Model, packed: _Packed, ys: list, t: float) -> MemberStates:
    n_f, n_mus = packed.n_free, model.n_muscles
    q = np.tile(packed.q_fixed, (len(ys), 1))
    qd = np.zeros_like(q)
    lm = np.full((len(ys), n_mus), np.nan)
    act = np.empty((len(ys), n_mus))
    for i, y in enumerate(ys):
        q[i, packed.free] = y[:n_f]
        qd[i, packed.free] = y[n_f:2 * n_f]
        act[i] = y[2 * n_f:2 * n_f + n_mus]
        lm[i, packed.fiber_muscles] = y[2 * n_f + n_mus:2 * n_f + n_mus + packed.n_fib]
    for a in (q, qd, act, lm):
        a.setflags(write=False)
    return MemberStates(t=t, q=q, qdot=qd, activation=act, fiber_length=lm)


def _describe_failure(model: Model, packed: _Packed, status: int, t: float, y: FloatArray) -> str:
    n_f = packed.n_free
    names = [model.coordinate_names[int(j)] for j in packed.free]
    q = ", ".join(f"{nm}={float(np.rad2deg(v)) if model.coordinate_rotational[int(j)] else float(v):.4g}"
                  f"{' deg' if model.coordinate_rotational[int(j)] else ' m'}"
                  for nm, v, j in zip(names, y[:n_f], packed.free, strict=True))
    return f"{STATUS_MESSAGES.get(status, 'failed')} at t={t:.6g} s ({q})"


def _assemble(model: Model, packed: _Packed, members, works, times, results, method,
              wall) -> SimulationResult:
    n = len(results)
    n_f, n_mus, n_dof = packed.n_free, model.n_muscles, model.n_dof
    q = np.tile(packed.q_fixed, (n, times.size, 1))
    qd = np.zeros((n, times.size, n_dof))
    act = np.empty((n, times.size, n_mus))
    fit = np.ones((n, times.size, n_mus))
    derived = results[0][5] is not None
    # the outputs of the right-hand side at the output times: only with ``derived``
    qdd = exc = lmt = ft = None
    if derived:
        qdd = np.zeros((n, times.size, n_dof))
        exc, lmt, ft = np.empty_like(act), np.empty_like(act), np.empty_like(act)
    lm = np.empty_like(act) if derived else np.full_like(act, np.nan)  # NaN: not computed
    status = np.empty(n, np.int64)
    t_reached = np.empty(n)
    stats = np.empty((n, 3), np.int64)
    messages = []
    for i, (out, y_end, st, tr, tot, o, acc) in enumerate(results):
        q[i][:, packed.free] = out[:, :n_f]
        qd[i][:, packed.free] = out[:, n_f:2 * n_f]
        bad = ~np.all(np.isfinite(out), axis=1)
        q[i][bad] = np.nan
        qd[i][bad] = np.nan
        act[i] = out[:, 2 * n_f:2 * n_f + n_mus]
        if qdd is not None and exc is not None and lmt is not None and ft is not None:
            qdd[i][bad] = np.nan
            qdd[i][:, packed.free] = acc
            lmt[i], ft[i], exc[i], lm[i] = o[:, 0], o[:, 1], o[:, 2], o[:, 3]
        lm[i][:, packed.fiber_muscles] = out[:, 2 * n_f + n_mus:2 * n_f + n_mus + packed.n_fib]
        fit[i][:, packed.fatigue_muscles] = out[:, 2 * n_f + n_mus + packed.n_fib:]
        status[i], t_reached[i], stats[i] = st, tr, tot
        messages.append("ok" if st == 0 else _describe_failure(model, packed, st, tr, y_end))
    for i, (out, *_rest) in enumerate(results):
        fit[i][~np.all(np.isfinite(out), axis=1)] = np.nan
    for a in (q, qd, qdd, act, fit, exc, lm, lmt, ft, status, t_reached, stats):
        if a is not None:
            a.setflags(write=False)
    t = times.copy()
    t.setflags(write=False)
    return SimulationResult(t=t, q=q, qdot=qd, qddot=qdd, activation=act, fitness=fit, excitation=exc, fiber_length=lm,
                            mtu_length=lmt, tendon_force=ft, status=status, message=tuple(messages),
                            t_reached=t_reached, n_steps=stats[:, 0], n_rejected=stats[:, 1],
                            n_rhs=stats[:, 2], coordinate_names=model.coordinate_names,
                            muscle_names=model.muscle_names,
                            method=METHOD_NAMES[method], wall_time=wall)


#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"Simulation": "SimulationResult"})
