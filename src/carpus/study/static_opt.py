"""The ``static-opt`` study workflow: Monsabert 2018's static optimisation per sample.

Each sample changes the base model (PCSAs and F_max, moment-arm factors, the
wrap-cylinder origin, passive-moment branches, sigma_max, or a dataset swapped) and
solves the 1-s sine task with the joint-reaction limits
(:func:`carpus.optimization.static_optimization`'s problem). A chunk is one batched
solve: every sample's QP is the geometry's assembled QP (memoised per cylinder origin
and moment-arm dataset) with its cost, bounds, moment-arm scaling and passive moments
patched in, and with ``batch = "samples"`` every frame of every sample goes to one
:class:`~carpus.optimization.qp.QPBatch` solve. Paths, settings and outputs are listed
in :mod:`carpus.study.workflows`; this module implements the
:class:`~carpus.study.protocol.Workflow` protocol for them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError
from carpus.study.protocol import base_model, checked_settings, model_options, stamp

__all__ = ["SETTINGS", "WORKFLOW", "StaticOptWorkflow"]

FloatArray = NDArray[np.float64]

#: Settings and their defaults.
SETTINGS: Mapping[str, Any] = {"posture": "palm-down", "amplitude_deg": 70.0, "rate": 20.0,
                               "jrf": True, "tolerance": 1e-8, "batch": "samples"}
#: Bytes per sample and frame of a chunk (measured 2.7-3.0 kB; x1.3).
FRAME_BYTES = 4.0e3
_PASSIVE = {"flexion": ("flexion", "positive"), "extension": ("flexion", "negative"),
            "ulnar": ("deviation", "positive"), "radial": ("deviation", "negative")}
_BRANCH_FIELDS = ("k", "m_max", "theta_max", "zeta")


def _settings(definition: Any, source: str = "study") -> dict[str, Any]:
    return checked_settings(definition, SETTINGS, source)


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class StaticOptWorkflow:
    """Monsabert 2018's static optimisation as a study workflow
    (:class:`~carpus.study.protocol.Workflow`); status 0 ok, 1 some frames infeasible
    (outputs over the solved frames), 2 no frame solved."""

    name: str = "static-opt"

    def settings(self, definition: Any, source: str = "study") -> dict[str, Any]:
        return _settings(definition, source)

    def parameter_paths(self, definition: Any) -> tuple[str, ...]:
        model = base_model(definition.model, model_options(definition))
        paths = [f"pcsa.{m}" for m in model.muscle_names]
        paths += [f"moment_arm_scale.{m}" for m in model.muscle_names]
        paths += [f"cylinder_origin.{a}" for a in "xyz"]
        paths += [f"passive.{f}_{d}" for f in _BRANCH_FIELDS for d in _PASSIVE]
        paths += ["model.sigma_max", "dataset.pcsa", "dataset.moment_arms"]
        return tuple(paths)

    def output_names(self, definition: Any) -> tuple[str, ...]:
        model = base_model(definition.model, model_options(definition))
        return tuple([f"peak_force_N.{m}" for m in model.muscle_names]
                     + ["alpha_range_deg", "beta_range_deg", "infeasible_frames"])

    def check(self, definition: Any, settings: Mapping[str, Any], source: str) -> None:
        if settings["batch"] not in ("samples", "loop"):
            raise CarpusError(f"{source}: [settings] batch must be 'samples' or 'loop'; got "
                              f"{settings['batch']!r}")
        from carpus.dynamics.gravity import gravity_vector

        gravity_vector(base_model(definition.model, model_options(definition)),
                       settings["posture"])

    def check_sample(self, definition: Any, assignments: tuple[tuple[str, float], ...]) -> None:
        _prepare(definition, assignments)

    def evaluate_chunk(self, definition: Any, values: FloatArray,
                       threads: int) -> dict[str, FloatArray]:
        return _evaluate_static(definition, values, threads)

    def sample_bytes(self, definition: Any) -> float:
        return FRAME_BYTES * (round(float(_settings(definition)["rate"])) + 1)


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class _Prepared:
    """One static-opt sample, ready to be patched into the geometry's assembled QP."""

    geometry_key: tuple[Any, ...]
    model: Any            # the model with this sample's PCSA, F_max and passive moments
    geometry: Any         # model of the JRF lines of action (None: model)
    scale: FloatArray     # (n_mus,) moment-arm factors
    passive_changed: bool


def _dataset_value(definition: Any, path: str, v: float) -> str:
    for p in definition.parameters:
        if p.path == path:
            return str(p.distribution.values[int(v)])
    raise AssertionError(path)  # pragma: no cover


def _geometry(name: str, options: tuple[tuple[str, Any], ...], origin: tuple[float, ...] | None,
              moment_arms: str) -> tuple[Any, Any]:
    return _geometry_cached(name, options, origin, moment_arms, stamp(name), stamp(moment_arms))


@functools.lru_cache(maxsize=16)
def _geometry_cached(name: str, options: tuple[tuple[str, Any], ...], origin: tuple[float, ...] | None,
                     moment_arms: str, file_stamp: tuple[Any, ...], ma_stamp: tuple[Any, ...]) -> tuple[Any, Any]:
    """(model, geometry for the JRF or None) for a cylinder origin and moment-arm dataset."""
    from carpus.compiler import compile
    from carpus.models import model_spec, variants

    opts = dict(options)
    if origin is not None:
        opts["cylinder_origin"] = origin
    try:
        spec = model_spec(name, **opts)
    except TypeError as exc:
        raise CarpusError(f"model {name!r}: bad option: {exc}") from None
    base = compile(spec)
    if moment_arms == "geometry":
        return base, None
    from carpus.io.validate import read_moment_arm_csv

    coefs = variants.lemay_crago_placeholder() if moment_arms == "regression" else \
        read_moment_arm_csv(moment_arms, base.muscle_names, base.coordinate_names)
    return variants.with_moment_arm_polynomials(spec, coefs), base


def _prepare(definition: Any, assignments: tuple[tuple[str, float], ...]) -> _Prepared:
    from carpus.models import variants

    opts = model_options(definition)
    base_model(definition.model, opts)  # the base model loads (memoised)
    vals = dict(assignments)
    origin = None
    if any(p.startswith("cylinder_origin.") for p in vals):
        default = dict(opts).get("cylinder_origin")
        if default is None:
            from carpus.models.monsabert2018 import Monsabert2018Settings

            default = Monsabert2018Settings().cylinder_origin
        origin = tuple(float(vals.get(f"cylinder_origin.{a}", default[i])) for i, a in enumerate("xyz"))
    ma = _dataset_value(definition, "dataset.moment_arms", vals["dataset.moment_arms"]) \
        if "dataset.moment_arms" in vals else "geometry"
    key = (origin, ma)
    model, geometry = _geometry(definition.model, opts, origin, ma)
    sigma = float(vals.get("model.sigma_max", dict(opts).get("sigma_max", 35.0e4)))
    if not (math.isfinite(sigma) and sigma > 0):
        raise CarpusError(f"model.sigma_max must be > 0; got {sigma!r}")
    pcsa = dict(zip(model.muscle_names, map(float, model.pcsa), strict=True))
    if "dataset.pcsa" in vals:
        name = _dataset_value(definition, "dataset.pcsa", vals["dataset.pcsa"])
        if name != "paper":
            from carpus.io.validate import read_pcsa_csv

            pcsa.update(read_pcsa_csv(name, model.muscle_names))
    for p, v in vals.items():
        if p.startswith("pcsa."):
            pcsa[p.split(".", 1)[1]] = v
    model = variants.with_pcsa(model, pcsa, sigma_max=sigma)
    scale = np.ones(model.n_muscles)
    for p, v in vals.items():
        if p.startswith("moment_arm_scale."):
            if not math.isfinite(v):
                raise CarpusError(f"{p} must be finite; got {v!r}")
            scale[model.muscle(p.split(".", 1)[1])] = v
    passive = [(p.split(".", 1)[1], v) for p, v in vals.items() if p.startswith("passive.")]
    if passive:
        pms = list(model.passive_moments)
        for name, v in passive:
            fld, direction = name.rsplit("_", 1)
            coord, side = _PASSIVE[direction]
            hits = [i for i, pm in enumerate(pms) if getattr(pm, "coordinate", None) == coord
                    and hasattr(pm, side)]
            if not hits:
                raise CarpusError(f"passive.{name}: model {model.name!r} has no exponential passive "
                                  f"moment about {coord!r}")
            pm = pms[hits[0]]
            try:
                branch = dataclasses.replace(getattr(pm, side), **{fld: v})
            except CarpusError as exc:
                raise CarpusError(f"passive.{name}: {exc}") from None
            pms[hits[0]] = dataclasses.replace(pm, **{side: branch})
        model = dataclasses.replace(model, passive_moments=tuple(pms))
    return _Prepared(geometry_key=key, model=model, geometry=geometry, scale=scale,
                     passive_changed=bool(passive))


def _problem(definition: Any, model: Any, geometry: Any) -> Any:
    from carpus.dynamics.gravity import gravity_vector
    from carpus.dynamics.motion import sine_motion
    from carpus.optimization import JointReactionLimits, StaticOptimizationProblem

    s = _settings(definition)
    motion = sine_motion(model, amplitude=np.deg2rad(float(s["amplitude_deg"])), rate=float(s["rate"]))
    return StaticOptimizationProblem(
        model=model, motion=motion, gravity=gravity_vector(model, s["posture"]),
        jrf=JointReactionLimits.monsabert2018() if s["jrf"] else None, geometry=geometry)


@dataclasses.dataclass(frozen=True, slots=True)
class _Assembled:
    qp: Any
    passive: FloatArray  # (n_f, n_dof) passive joint moments of the geometry's model


_ASSEMBLED: dict[tuple[Any, ...], _Assembled] = {}


def _assembled(definition: Any, prep: _Prepared) -> _Assembled:
    from carpus.dynamics.passive import passive_moments
    from carpus.optimization.static import assemble

    key = (definition.fingerprint(), prep.geometry_key, stamp(definition.model),
           stamp(str(prep.geometry_key[1])))
    if key not in _ASSEMBLED:
        model, geometry = _geometry(definition.model, model_options(definition), *prep.geometry_key)
        prob = _problem(definition, model, geometry)
        mo = prob.motion
        if len(_ASSEMBLED) > 32:
            _ASSEMBLED.clear()
        _ASSEMBLED[key] = _Assembled(assemble(prob), passive_moments(model, mo.q, mo.qdot))
    return _ASSEMBLED[key]


def _sample_qp(definition: Any, prep: _Prepared) -> tuple[Any, Any]:
    """The sample's QPBatch: the geometry's assembled QP with H, bounds, b and A patched."""
    from carpus.dynamics.passive import passive_moments
    from carpus.optimization.qp import QPBatch

    asm = _assembled(definition, prep)
    qp, batch = asm.qp, asm.qp.batch
    m = prep.model
    n_f, n_x = batch.g.shape
    n_m = qp.n_muscles
    w = 1.0 / (np.asarray(m.pcsa) * 1e4) ** 2  # the stress objective (PCSA in cm^2)
    H = np.zeros((n_f, n_x, n_x))
    H[:, np.arange(n_m), np.arange(n_m)] = 2.0 * w
    upper = np.broadcast_to(m.max_activation * m.max_isometric_force, (n_f, n_m))
    lower = np.broadcast_to(m.min_activation * m.max_isometric_force, (n_f, n_m))
    A = batch.A.copy()
    A[:, :, :n_m] *= prep.scale
    b = batch.b
    if prep.passive_changed:
        mo_q = _problem_motion(definition, prep)
        new = passive_moments(m, mo_q.q, mo_q.qdot)
        b = b + (asm.passive - new)[:, qp.dofs]
    return QPBatch(H=H, g=batch.g, A=A, b=b, C=batch.C, u=batch.u, lb=np.minimum(lower, upper),
                   ub=upper), asm


def _problem_motion(definition: Any, prep: _Prepared) -> Any:
    from carpus.dynamics.motion import sine_motion

    s = _settings(definition)
    return sine_motion(prep.model, amplitude=np.deg2rad(float(s["amplitude_deg"])), rate=float(s["rate"]))


def _static_outputs(definition: Any, preps: list[_Prepared], asms: list[_Assembled],
                    res: Any, lbs: FloatArray, ubs: FloatArray, n_f: int) -> dict[str, FloatArray]:
    from carpus.optimization.qp import QPStatus

    n = len(preps)
    names = preps[0].model.muscle_names
    n_m = len(names)
    out = {f"peak_force_N.{m}": np.full(n, np.nan) for m in names}
    out.update(alpha_range_deg=np.full(n, np.nan), beta_range_deg=np.full(n, np.nan),
               infeasible_frames=np.zeros(n))
    status = np.zeros(n, np.int64)
    x = res.x.reshape(n, n_f, -1)
    ok = (res.status == QPStatus.SOLVED).reshape(n, n_f)
    x = np.clip(x, lbs.reshape(n, n_f, -1), ubs.reshape(n, n_f, -1))
    for i, asm in enumerate(asms):
        good = ok[i]
        out["infeasible_frames"][i] = float((~good).sum())
        if not good.any():
            status[i] = 2
            continue
        if not good.all():
            status[i] = 1
        f = x[i, good, :n_m] + asm.qp.passive[good]
        peak = f.max(axis=0)
        for k, m in enumerate(names):
            out[f"peak_force_N.{m}"][i] = peak[k]
        if asm.qp.jrf_net is not None:
            jrf = asm.qp.jrf_net[good] - np.einsum("nm,nmj->nj", f, asm.qp.jrf_lines[good])
            comp = np.einsum("nkj,nj->nk", asm.qp.frame_axes[good], jrf)
            ang = np.rad2deg(np.arctan(comp[:, [0, 2]] / comp[:, [1]]))
            rng = ang.max(axis=0) - ang.min(axis=0)
            out["alpha_range_deg"][i], out["beta_range_deg"][i] = rng
    out["status"] = status
    return out


def _evaluate_static(definition: Any, values: FloatArray, threads: int) -> dict[str, FloatArray]:
    from carpus.optimization.qp import ProxsuiteSolver, QPBatch

    s = _settings(definition)
    solver = ProxsuiteSolver(tolerance=float(s["tolerance"]), threads=max(1, threads))
    paths = definition.parameter_paths
    preps = [_prepare(definition, tuple(zip(paths, map(float, row), strict=True))) for row in values]
    qps = [_sample_qp(definition, p) for p in preps]
    n_f = qps[0][0].g.shape[0]
    if s["batch"] == "samples":
        big = QPBatch(**{f: np.concatenate([getattr(q, f) for q, _ in qps])
                         for f in ("H", "g", "A", "b", "C", "u", "lb", "ub")})
        res = solver.solve(big)
    else:
        parts = [solver.solve(q) for q, _ in qps]
        res = type(parts[0])(**{f: np.concatenate([getattr(r, f) for r in parts])
                                for f in ("x", "y", "z", "z_box", "status", "iterations")})
    lbs = np.concatenate([q.lb for q, _ in qps])
    ubs = np.concatenate([q.ub for q, _ in qps])
    return _static_outputs(definition, preps, [a for _, a in qps], res, lbs, ubs, n_f)


#: The registered instance.
WORKFLOW = StaticOptWorkflow()
