"""Subject-specific calibration as an estimator: :class:`EMGDrivenModel` (spec 2.6).

Free parameters (names as in ``free``) and bounds of spec 2.6 /
``ceinms_calibration_defaults.csv``:

=====================  =========  =================================
``c1``, ``c2``         per MTU    absolute [-0.95, -0.05]
``shape`` (A)          per MTU    absolute [-2.999, -0.001]
``tendon_slack_length``  per MTU  relative [0.85, 1.15] × initial
``optimal_fiber_length`` per MTU  relative [0.85, 1.15] × initial [DEFAULT]
``strength``           per group  [0.5, 2.5] (flexors, extensors), × the torque gain
                                  (``strength_scale="torque"``) or absolute
``delay``              shared     absolute [0, 0.1] s [DEFAULT], off by default
=====================  =========  =================================

Objective (CEINMS ``MinTorqueError``)::

    f = Σ_trials [ Σ_k (τ_exp - τ_est)^2 / Var(τ_exp) + P_trial ] / N_frames

Torque scale: excitations are normalised to 1, so the torque's scale is carried by the
strengths. With ``strength_scale="torque"`` (default) the starting strengths and their
bounds are multiplied by the least-squares gain of the measured torque on the initial
model's torque, so a participant weaker or stronger than the initial model is within
reach [DEFAULT; CEINMS bounds the strength absolutely].

Optimisers: ``"fast"`` (default) — projected Levenberg–Marquardt on the scaled
box (normal equations, so no large SVD) with a structured forward-difference
Jacobian (MTUs are independent, so one extra run per parameter *type* gives the
columns of all six MTUs; strength columns are exact, since the EET fibre length does
not depend on s) and multi-start; ``"annealing"`` — the Corana et al. 1987 simulated
annealing of CEINMS ``SimulatedAnnealing.cpp`` with its settings and seed, which warns
(:class:`AnnealingNotConvergedWarning`) when it stops at its evaluation budget before its
convergence test; :data:`BUDGET_ANNEALING` is carpus's budget for it.
"""

from __future__ import annotations

import math
import time as _time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import ConfigDict, Field, ValidationInfo, field_validator

from carpus.emg.evaluation import TrialEvaluationResult, evaluate_trial
from carpus.emg.forward import (
    ForwardResult,
    SubjectParameters,
    Trial,
    activations,
    default_parameters,
    forward,
    load_parameters,
    muscle_forces,
    penalties,
    save_parameters,
)
from carpus.emg.mapping import STRENGTH_GROUPS, GroupMapping
from carpus.errors import CarpusError, FileFormatError
from carpus.io.validate import StrictSchema
from carpus.status import ProgressCallback

__all__ = [
    "BUDGET_ANNEALING",
    "DEFAULT_FREE",
    "FAST_ANNEALING",
    "FITTED_ATTRIBUTES",
    "PER_MTU",
    "AnnealingNotConvergedWarning",
    "AnnealingSettings",
    "Bounds",
    "BoundsDocument",
    "EMGDrivenModel",
    "read_bounds",
]

FloatArray = NDArray[np.float64]
PER_MTU = ("c1", "c2", "shape", "tendon_slack_length", "optimal_fiber_length")
DEFAULT_FREE = ("c1", "c2", "shape", "tendon_slack_length", "optimal_fiber_length", "strength")
_ALL = PER_MTU + ("strength", "delay")


@dataclass(frozen=True, slots=True, kw_only=True)
class Bounds:
    """Calibration bounds (spec 2.6); ``relative`` ones multiply the initial value."""

    c1: tuple[float, float] = (-0.95, -0.05)
    c2: tuple[float, float] = (-0.95, -0.05)
    shape: tuple[float, float] = (-2.999, -0.001)
    tendon_slack_length: tuple[float, float] = (0.85, 1.15)
    optimal_fiber_length: tuple[float, float] = (0.85, 1.15)
    strength: tuple[float, float] = (0.5, 2.5)
    delay: tuple[float, float] = (0.0, 0.1)
    relative: tuple[str, ...] = ("tendon_slack_length", "optimal_fiber_length")

    def __post_init__(self) -> None:
        for name in _ALL:
            b = getattr(self, name)
            if len(b) != 2 or not all(math.isfinite(float(x)) for x in b) or not b[0] < b[1]:
                raise CarpusError(f"Bounds.{name} must be (low, high) with low < high, finite; "
                                  f"got {b!r}")
            object.__setattr__(self, name, (float(b[0]), float(b[1])))
        for name, (lo, hi) in (("c1", self.c1), ("c2", self.c2)):
            if not (-1 < lo and hi < 1):
                raise CarpusError(f"Bounds.{name} must lie in (-1, 1) (a stable filter); got "
                                  f"{(lo, hi)!r}")
        if not (-3 < self.shape[0] and self.shape[1] < 0):
            raise CarpusError(f"Bounds.shape must lie in (-3, 0); got {self.shape!r}")
        if self.strength[0] <= 0:
            raise CarpusError(f"Bounds.strength must be > 0; got {self.strength!r}")
        if self.delay[0] < 0 or self.delay[1] > 1.0:
            raise CarpusError(f"Bounds.delay must lie in [0, 1] s; got {self.delay!r}")
        bad = [r for r in self.relative if r not in ("tendon_slack_length", "optimal_fiber_length")]
        if bad:
            raise CarpusError(f"Bounds.relative: only tendon_slack_length and "
                              f"optimal_fiber_length can be relative; got {bad!r}")
        object.__setattr__(self, "relative", tuple(self.relative))
        for name in ("tendon_slack_length", "optimal_fiber_length"):
            if getattr(self, name)[0] <= 0:
                unit = "× initial" if name in self.relative else "m"
                raise CarpusError(f"Bounds.{name} must be > 0 ({unit}); got "
                                  f"{getattr(self, name)!r}")


class BoundsDocument(StrictSchema):
    """A bounds file (``emg calibrate --bounds bounds.toml``): each key optional, a
    ``[low, high]`` pair replacing :class:`Bounds`' default (see docs/emg.md).

    Units: ``c1``, ``c2``, ``shape``, ``strength`` dimensionless (``strength`` relative to
    the torque-matched strength unless ``strength_scale = "initial"`` is given to
    the estimator), ``tendon_slack_length`` and ``optimal_fiber_length`` × the initial
    value when listed in ``relative`` (default both), else m; ``delay`` s.
    """

    c1: list[float] | None = Field(default=None, min_length=2, max_length=2)
    c2: list[float] | None = Field(default=None, min_length=2, max_length=2)
    shape: list[float] | None = Field(default=None, min_length=2, max_length=2)
    tendon_slack_length: list[float] | None = Field(default=None, min_length=2, max_length=2)
    optimal_fiber_length: list[float] | None = Field(default=None, min_length=2, max_length=2)
    strength: list[float] | None = Field(default=None, min_length=2, max_length=2)
    delay: list[float] | None = Field(default=None, min_length=2, max_length=2)
    relative: list[str] | None = None

    model_config = ConfigDict(strict=True, allow_inf_nan=False, extra="forbid", frozen=True)

    @field_validator("c1", "c2", "shape", "tendon_slack_length", "optimal_fiber_length",
                     "strength", "delay")
    @classmethod
    def _pair(cls, v: list[float] | None, info: ValidationInfo) -> list[float] | None:
        if v is None:
            return v
        lo, hi = v
        if not lo < hi:
            raise ValueError("must be [low, high] with low < high")
        name = info.field_name
        limits = {"c1": (-1.0, 1.0, "in (-1, 1), a stable filter"),
                  "c2": (-1.0, 1.0, "in (-1, 1), a stable filter"),
                  "shape": (-3.0, 0.0, "in (-3, 0)")}
        if name in limits:
            a, b, why = limits[name]
            if not (a < lo and hi < b):
                raise ValueError(f"must lie {why}")
        elif name == "delay":
            if lo < 0 or hi > 1.0:
                raise ValueError("must lie in [0, 1] s")
        elif lo <= 0:
            raise ValueError("must be > 0")
        return v

    @field_validator("relative")
    @classmethod
    def _relative(cls, v: list[str] | None, info: ValidationInfo) -> list[str] | None:
        for r in v or ():
            if r not in ("tendon_slack_length", "optimal_fiber_length"):
                raise ValueError(f"{r!r} cannot be relative; only tendon_slack_length and "
                                 "optimal_fiber_length")
        for name in ("tendon_slack_length", "optimal_fiber_length"):
            if v is not None and name not in v and info.data.get(name) is None:
                raise ValueError(f"{name} is not relative, so its bounds are in m: give them "
                                 f"({name} = [low, high])")
        return v

    def bounds(self, base: Bounds | None = None) -> Bounds:
        """:class:`Bounds` with this file's entries over ``base`` (default the defaults)."""
        import dataclasses

        given = {k: tuple(v) for k, v in self.model_dump().items() if v is not None}
        return dataclasses.replace(base or Bounds(), **given)


def read_bounds(path: str | Path) -> Bounds:
    """The :class:`Bounds` of a TOML bounds file (:class:`BoundsDocument`).

    Raises
    ------
    FileFormatError
        Not UTF-8, not TOML (with its line), or a field out of range: one line naming
        the file, the field and the value.
    """
    import tomllib

    from carpus.io.validate import read_text, validated

    p = Path(path)
    text = read_text(p, "bounds file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FileFormatError(f"{p}: not valid TOML ({exc})") from None
    return validated(BoundsDocument, data, p).bounds()


class AnnealingNotConvergedWarning(UserWarning):
    """Simulated annealing stopped at its evaluation budget before its convergence test
    (the best objective unchanged to ``epsilon`` over ``n_epsilon`` temperatures) held."""


@dataclass(frozen=True, slots=True, kw_only=True)
class AnnealingSettings:
    """Corana simulated-annealing settings (defaults: CEINMS manual calibration example).

    n_epsilon, temperature_reduction r_T, initial_temperature T0, n_s, n_t, epsilon,
    max_evaluations, seed (CEINMS seeds its generator with 1; numpy's PCG64 here).
    ``relative_temperature``: T0 is a multiple of the objective at the start point
    (carpus's option; CEINMS's T0 is absolute, which makes its value depend on the
    scale of the objective).
    """

    n_epsilon: int = 4
    temperature_reduction: float = 0.1
    initial_temperature: float = 200000.0
    n_s: int = 30
    n_t: int = 20
    epsilon: float = 1e-5
    max_evaluations: int = 200000
    seed: int = 1
    relative_temperature: bool = False

    def __post_init__(self) -> None:
        for name in ("n_epsilon", "n_s", "n_t", "max_evaluations"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise CarpusError(f"AnnealingSettings.{name} must be an integer >= 1; got {v!r}")
        if not 0 < self.temperature_reduction < 1:
            raise CarpusError("AnnealingSettings.temperature_reduction must lie in (0, 1); got "
                              f"{self.temperature_reduction!r}")
        for name in ("initial_temperature", "epsilon"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise CarpusError(f"AnnealingSettings.{name} must be > 0; got {v!r}")


#: The faster set of the CEINMS execution example (4, 0.3, 20, 15, 5, 1e-3).
FAST_ANNEALING = AnnealingSettings(n_epsilon=4, temperature_reduction=0.3, initial_temperature=20.0,
                                   n_s=15, n_t=5, epsilon=1e-3)

#: carpus's annealing budget (``emg calibrate --optimizer annealing``): T0 = 0.1 × the
#: start objective, r_T 0.3, n_s 5, n_t 2, convergence to 1e-4 over 3 temperatures,
#: at most 16,000 evaluations [DEFAULT]. Measured on the 6 MTUs and 32 free parameters
#: of ``emg synth`` trials 4-5 (1943 frames): converged after 2,718 forward runs, 26 s of
#: CPU (docs/emg.md).
BUDGET_ANNEALING = AnnealingSettings(n_epsilon=3, temperature_reduction=0.3,
                                     initial_temperature=0.1, relative_temperature=True,
                                     n_s=5, n_t=2, epsilon=1e-4, max_evaluations=16000)


class _Problem:
    """Concatenated calibration trials and a parameter vector in [0, 1]^p (scaled bounds)."""

    def __init__(self, base: SubjectParameters, trials: Sequence[Trial], mapping: GroupMapping,
                 free: Sequence[str], bounds: Bounds, tendon: str,
                 strength_groups: Mapping[str, tuple[str, ...]]) -> None:
        self.base = base
        self.tendon = tendon
        names = base.names
        n = len(names)
        self.n = n
        self.trials = []
        for tr in trials:
            if tr.torque is None:
                raise CarpusError(f"trial {tr.name}: calibration needs the measured torque")
            if tr.flat_groups:
                raise CarpusError(f"trial {tr.name}: group(s) {', '.join(tr.flat_groups)} have no "
                                  "activity; exclude the trial from calibration")
            var = float(np.var(tr.torque))
            if not var > 0:
                raise CarpusError(f"trial {tr.name}: the measured torque is constant")
            self.trials.append(dict(e=tr.muscle_excitation(mapping, names), fs=tr.sample_rate,
                                    n=tr.time.size))
        self.length = np.concatenate([tr.kinematics.select(names).length for tr in trials])
        self.velocity = np.concatenate([tr.kinematics.select(names).velocity for tr in trials])
        self.arm = np.concatenate([tr.kinematics.select(names).moment_arm for tr in trials])
        self.torque = np.concatenate([tr.torque for tr in trials])
        self.weight = np.concatenate([np.full(tr.time.size, 1.0 / math.sqrt(np.var(tr.torque)
                                                                           * tr.time.size))
                                      for tr in trials])
        self.slices = np.cumsum([0] + [tr.time.size for tr in trials])
        # strength groups
        self.sgroups = {}
        for g, ms in strength_groups.items():
            idx = []
            for m in ms:
                if m not in names:
                    raise CarpusError(f"strength group {g!r}: unknown muscle {m!r}")
                idx.append(names.index(m))
            self.sgroups[g] = idx
        # free parameters
        for f in free:
            if f not in _ALL:
                raise CarpusError(f"unknown free parameter {f!r}; choose from {', '.join(_ALL)}")
        self.free = tuple(f for f in _ALL if f in free)
        labels, lo, hi, kind, index = [], [], [], [], []
        init = {"c1": base.c1, "c2": base.c2, "shape": base.shape,
                "tendon_slack_length": base.muscles.tendon_slack_length,
                "optimal_fiber_length": base.muscles.optimal_fiber_length}
        for f in self.free:
            b = getattr(bounds, f)
            if f in PER_MTU:
                for i, m in enumerate(names):
                    scale = init[f][i] if f in bounds.relative else 1.0
                    labels.append(f"{f}[{m}]")
                    lo.append(b[0] * scale)
                    hi.append(b[1] * scale)
                    kind.append(f)
                    index.append(i)
            elif f == "strength":
                for g in self.sgroups:
                    labels.append(f"strength[{g}]")
                    lo.append(b[0])
                    hi.append(b[1])
                    kind.append(f)
                    index.append(g)
            else:
                labels.append("delay")
                lo.append(b[0])
                hi.append(b[1])
                kind.append(f)
                index.append(None)
        self.labels, self.kind, self.index = labels, kind, index
        self.lo, self.hi = np.array(lo), np.array(hi)
        self.evaluations = 0

    def torque_gain(self, z: FloatArray) -> float:
        """The weighted least-squares gain ``g`` of the measured torque on the model's
        torque at ``z``: ``argmin_g Σ w² (τ_exp - g τ)²`` (the objective's weights)."""
        a = self.arrays(z)
        f1, _ = self.unit_forces(a, range(self.n))
        tau = (self.arm * f1) @ a["strength"]
        wt, wm = self.weight * self.torque, self.weight * tau
        den = float(wm @ wm)
        return float(wt @ wm) / den if den > 0 else math.nan

    def scale_strength(self, g: float) -> None:
        """Multiply the strength bounds and the base strengths by ``g``."""
        cols = [c for c, k in enumerate(self.kind) if k == "strength"]
        self.lo[cols] *= g
        self.hi[cols] *= g
        self.base = self.base.replace(strength=np.asarray(self.base.muscles.strength) * g)

    # -- parameter vector <-> arrays
    def x_from(self, p: SubjectParameters) -> FloatArray:
        vals = []
        for k, i in zip(self.kind, self.index, strict=True):
            if k in ("c1", "c2", "shape"):
                vals.append(getattr(p, k)[i])
            elif k in ("tendon_slack_length", "optimal_fiber_length"):
                vals.append(getattr(p.muscles, k)[i])
            elif k == "strength":
                vals.append(float(np.mean(p.muscles.strength[self.sgroups[i]])))
            else:
                vals.append(p.delay)
        x = np.array(vals, dtype=np.float64)
        return np.clip((x - self.lo) / (self.hi - self.lo), 0.0, 1.0)

    def arrays(self, z: FloatArray) -> dict[str, Any]:
        x = self.lo + np.asarray(z) * (self.hi - self.lo)
        b = self.base
        out = {"c1": np.array(b.c1), "c2": np.array(b.c2), "shape": np.array(b.shape),
               "tendon_slack_length": np.array(b.muscles.tendon_slack_length),
               "optimal_fiber_length": np.array(b.muscles.optimal_fiber_length),
               "strength": np.array(b.muscles.strength), "delay": float(b.delay)}
        for v, k, i in zip(x, self.kind, self.index, strict=True):
            if k == "strength":
                out["strength"][self.sgroups[i]] = v
            elif k == "delay":
                out["delay"] = float(v)
            else:
                out[k][i] = v
        return out

    def params(self, z: FloatArray) -> SubjectParameters:
        a = self.arrays(z)
        return self.base.replace(c1=a["c1"], c2=a["c2"], shape=np.clip(a["shape"], -2.9999, -1e-4),
                                 delay=a["delay"], strength=a["strength"],
                                 tendon_slack_length=a["tendon_slack_length"],
                                 optimal_fiber_length=a["optimal_fiber_length"])

    # -- forward pieces
    def unit_forces(self, a: Mapping[str, Any], idx: Sequence[int]) -> tuple[FloatArray, FloatArray]:
        """Unit-strength MTU forces (n_tot, len(idx)) and penalty sums per trial (n_trials, len(idx))."""
        self.evaluations += 1
        idx = list(idx)
        p = self.base.replace(c1=a["c1"], c2=a["c2"], shape=np.clip(a["shape"], -2.9999, -1e-4),
                              delay=a["delay"], strength=1.0,
                              tendon_slack_length=a["tendon_slack_length"],
                              optimal_fiber_length=a["optimal_fiber_length"])
        act = np.concatenate([activations(p, tr["e"][:, idx], tr["fs"], idx)[1]
                              for tr in self.trials])
        mtp = p.muscles
        if len(idx) < self.n:
            import dataclasses

            m = p.muscles
            mtp = dataclasses.replace(
                m, **{k: np.asarray(getattr(m, k))[idx] for k in (
                    "max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                    "pennation_angle", "max_contraction_velocity", "strength", "gamma", "damping")},
                curves=tuple(m.curves[i] for i in idx), names=tuple(m.names[i] for i in idx))
        st = muscle_forces(mtp, self.length[:, idx], self.velocity[:, idx], act, self.tendon)
        pen = penalties(np.asarray(st.normalized_fiber_length), np.asarray(st.converged))
        s = self.slices
        psum = np.stack([pen[s[t]:s[t + 1]].sum(axis=0) / (s[t + 1] - s[t])
                         for t in range(len(self.trials))])
        return np.asarray(st.tendon_force), psum

    def strength_vector(self, a: Mapping[str, Any]) -> FloatArray:
        return np.asarray(a["strength"], dtype=np.float64)

    def residuals_from(self, f1: FloatArray, psum: FloatArray, strength: FloatArray) -> FloatArray:
        tau = (self.arm * f1) @ strength
        return np.concatenate([self.weight * (self.torque - tau), np.sqrt(psum.ravel())])

    def objective_from(self, f1, psum, strength) -> float:
        r = self.residuals_from(f1, psum, strength)
        return float(r @ r)

    def residuals(self, z: FloatArray) -> FloatArray:
        a = self.arrays(z)
        f1, psum = self.unit_forces(a, range(self.n))
        return self.residuals_from(f1, psum, a["strength"])

    def objective(self, z: FloatArray) -> float:
        r = self.residuals(z)
        return float(r @ r)

    def jacobian(self, z: FloatArray, step: float = 1e-5) -> FloatArray:
        """Structured forward-difference Jacobian of :meth:`residuals` in scaled coordinates."""
        z = np.asarray(z, dtype=np.float64)
        a0 = self.arrays(z)
        f0, p0 = self.unit_forces(a0, range(self.n))
        s0 = a0["strength"]
        r0 = self.residuals_from(f0, p0, s0)
        n_t = self.torque.size
        n_tr = len(self.trials)
        J = np.zeros((r0.size, z.size))
        kinds = np.array(self.kind)
        for k in ("c1", "c2", "shape", "tendon_slack_length", "optimal_fiber_length", "delay"):
            cols = np.flatnonzero(kinds == k)
            if cols.size == 0:
                continue
            h = np.where(z[cols] + step <= 1.0, step, -step)
            zz = z.copy()
            zz[cols] += h
            a1 = self.arrays(zz)
            f1, p1 = self.unit_forces(a1, range(self.n))
            if k == "delay":
                J[:, cols[0]] = (self.residuals_from(f1, p1, s0) - r0) / h[0]
                continue
            for c, hc in zip(cols, h, strict=True):
                i = self.index[c]
                J[:n_t, c] = -self.weight * self.arm[:, i] * s0[i] * (f1[:, i] - f0[:, i]) / hc
                sq0 = np.sqrt(p0[:, i])
                sq1 = np.sqrt(p1[:, i])
                rows = n_t + np.arange(n_tr) * self.n + i
                J[rows, c] = (sq1 - sq0) / hc
        for c in np.flatnonzero(kinds == "strength"):
            idx = self.sgroups[self.index[c]]
            J[:n_t, c] = -self.weight * (self.arm[:, idx] * f0[:, idx]).sum(axis=1) * (
                self.hi[c] - self.lo[c])
        return J


def _projected_lm(problem: _Problem, z0: FloatArray, max_iterations: int, *,
                  ftol: float = 1e-10, xtol: float = 1e-8) -> tuple[FloatArray, float, bool]:
    """Levenberg–Marquardt on the box [0, 1]^p with projection and an active set.

    Steps solve ``(JᵀJ + λ diag(JᵀJ)) δ = -Jᵀr`` on the free variables (those not at a
    bound with the gradient pointing outwards), are projected on the box and accepted
    if the objective decreases (λ /= 3), else λ *= 4. Stops on a relative objective
    change below ``ftol``, a step below ``xtol`` or ``max_iterations`` iterations.
    """
    z = np.clip(np.asarray(z0, dtype=np.float64), 0.0, 1.0)
    r = problem.residuals(z)
    cost = float(r @ r)
    J = problem.jacobian(z)
    lam = 1e-3
    stalls = 0
    converged = False
    for _ in range(max_iterations):
        g = J.T @ r
        H = J.T @ J
        free = ~(((z <= 0.0) & (g > 0)) | ((z >= 1.0) & (g < 0)))
        if not free.any():
            converged = True
            break
        Hf = H[np.ix_(free, free)]
        d = np.diag(Hf).copy()
        d = np.maximum(d, 1e-4 * max(float(d.max()), 1e-12))
        try:
            step_f = np.linalg.solve(Hf + lam * np.diag(d), -g[free])
        except np.linalg.LinAlgError:
            lam *= 4.0
            continue
        step = np.zeros_like(z)
        step[free] = step_f
        zn = np.clip(z + step, 0.0, 1.0)
        rn = problem.residuals(zn)
        cn = float(rn @ rn)
        if cn < cost:
            small = (cost - cn) <= ftol * cost or np.max(np.abs(zn - z)) <= xtol
            stalls = stalls + 1 if small else 0
            done = stalls >= 3
            z, r, cost = zn, rn, cn
            lam = max(lam / 10.0, 1e-9)
            if done:
                converged = True
                break
            J = problem.jacobian(z)
        else:
            lam *= 4.0
            if lam > 1e10:
                converged = True  # no descent left at this point: a local minimum
                break
    return z, cost, converged


def _annealing(problem: _Problem, z0: FloatArray, s: AnnealingSettings,
               progress: ProgressCallback | None
               ) -> tuple[FloatArray, float, int, bool]:
    """Corana et al. 1987 simulated annealing as in CEINMS ``SimulatedAnnealing.cpp``.

    Returns the best point, its objective, the evaluations used and whether the
    convergence test held (False: stopped at ``max_evaluations``).
    """
    rng = np.random.default_rng(s.seed)
    n_p = z0.size
    z = z0.copy()
    a = problem.arrays(z)
    f1, psum = problem.unit_forces(a, range(problem.n))
    strength = a["strength"].copy()
    f = problem.objective_from(f1, psum, strength)
    zopt, fopt = z.copy(), f
    v = np.full(n_p, 0.5)  # (ub - lb) / 2 in scaled coordinates
    temp = s.initial_temperature * (f if s.relative_temperature else 1.0)
    fstar = [f] * s.n_epsilon
    nfev = 1
    kinds = problem.kind
    while True:
        for _m in range(s.n_t):
            nacp = np.zeros(n_p)
            for _j in range(s.n_s):
                for h in range(n_p):
                    zt = z.copy()
                    zt[h] = z[h] + (2.0 * rng.random() - 1.0) * v[h]
                    if zt[h] < 0.0 or zt[h] > 1.0:
                        zt[h] = rng.random()
                    at = problem.arrays(zt)
                    k = kinds[h]
                    f1t, pt = f1, psum
                    if k == "delay":
                        f1t, pt = problem.unit_forces(at, range(problem.n))
                    elif k != "strength":
                        i = problem.index[h]
                        fi, pi = problem.unit_forces(at, [i])
                        f1t = f1.copy()
                        f1t[:, i] = fi[:, 0]
                        pt = psum.copy()
                        pt[:, i] = pi[:, 0]
                    ft = problem.objective_from(f1t, pt, at["strength"])
                    nfev += 1
                    if ft <= f or rng.random() < math.exp(max((f - ft) / temp, -700.0)):
                        z, f, f1, psum = zt, ft, f1t, pt
                        nacp[h] += 1
                        if ft < fopt:
                            zopt, fopt = zt.copy(), ft
                    if nfev >= s.max_evaluations:
                        return zopt, fopt, nfev, False
            ratio = nacp / s.n_s
            up = ratio > 0.6
            down = ratio < 0.4
            v[up] *= 1.0 + 2.0 * (ratio[up] - 0.6) / 0.4
            v[down] /= 1.0 + 2.0 * (0.4 - ratio[down]) / 0.4
            v = np.minimum(v, 1.0)
        if progress is not None:
            progress(nfev, s.max_evaluations, {"best": float(fopt)})
        fstar = fstar[1:] + [f]
        if abs(f - fopt) <= s.epsilon and all(abs(x - f) <= s.epsilon for x in fstar):
            return zopt, fopt, nfev, True
        temp *= s.temperature_reduction
        z = zopt.copy()
        f = fopt
        a = problem.arrays(z)
        f1, psum = problem.unit_forces(a, range(problem.n))


#: The constructor's hyperparameters and their defaults (scikit-learn's ``get_params``).
_HYPERPARAMETERS: dict[str, Any] = {
    "parameters": None, "mapping": None, "free": DEFAULT_FREE, "bounds": None,
    "optimizer": "fast", "tendon": "elastic", "n_starts": 2, "max_evaluations": 100,
    "annealing": None, "strength_groups": None, "seed": 0, "progress": None,
    "strength_scale": "torque"}

#: What :meth:`EMGDrivenModel.fit` sets (scikit-learn's trailing underscore).
FITTED_ATTRIBUTES = ("parameters_", "objective_", "initial_objective_", "n_evaluations_",
                     "labels_", "x_", "identifiability_", "fit_time_", "strength_scale_",
                     "converged_")


class EMGDrivenModel:
    """EMG-driven wrist model with subject-specific calibration, a scikit-learn estimator.

    The constructor only stores its hyperparameters (:meth:`get_params`,
    :meth:`set_params`); :meth:`fit` validates them, calibrates, sets the fitted
    attributes (their names end in ``_``) and returns ``self``. Before :meth:`fit` the
    fitted attributes do not exist, and :meth:`predict`, :meth:`evaluate`,
    :meth:`score` and :meth:`save` raise a :class:`~carpus.errors.CarpusError` saying so.

    Parameters
    ----------
    parameters : initial :class:`SubjectParameters` (default :func:`default_parameters`).
    mapping : groups → MTUs (default Table I, :class:`GroupMapping`).
    free : calibrated parameter kinds, default ``DEFAULT_FREE`` (spec 2.6; add
        ``"delay"`` to calibrate the EMD).
    bounds : :class:`Bounds` (default ``Bounds()``).
    optimizer : "fast" (default) or "annealing".
    tendon : "elastic" (EET, default) or "rigid".
    n_starts : fast: number of starts (the initial guess, then seeded uniform draws).
    max_evaluations : fast: Levenberg–Marquardt iterations per start.
    annealing : :class:`AnnealingSettings` (default: CEINMS manual values).
    strength_groups : sharing of the strength coefficient (default ``STRENGTH_GROUPS``).
    strength_scale : "torque" (default) or "initial". With "torque", the initial strengths
        and the strength bounds are multiplied by the least-squares gain ``g`` of the
        measured torque on the initial model's torque (weighted as in the objective), so
        that ``Bounds.strength`` is relative to the strength that matches the data's
        torque scale and a weak participant (or a model with small F_max) can be fitted;
        with "initial", the bounds are CEINMS's absolute multipliers of F_max
        [DEFAULT "torque": carpus's choice, CEINMS has only the absolute bounds].
    seed : seed of the fast multi-start draws.
    progress : optional ``progress(done, total, info)`` (:class:`carpus.status.ProgressCallback`):
        fast: after each start (``done`` of ``n_starts``); annealing: after each
        temperature (``done`` of ``max_evaluations`` evaluations); ``info`` holds
        ``"best"``, the best objective so far.

    Attributes (set by :meth:`fit`)
    -------------------------------
    parameters_ : calibrated :class:`SubjectParameters`.
    objective_ : final objective; initial_objective_ : objective at the initial guess.
    n_evaluations_ : forward runs (one full or single-MTU run each).
    labels_ : names of the free parameters; x_ : their values (SI).
    identifiability_ : per-parameter local standard error as a fraction of the bound
        range (from the Jacobian at the optimum); > 0.1 means not identifiable.
    fit_time_ : s.
    strength_scale_ : the gain ``g`` applied to the strengths and their bounds (1 with
        ``strength_scale="initial"`` or strength not free).
    converged_ : annealing: the convergence test held (False: stopped at the budget,
        with an :class:`AnnealingNotConvergedWarning`); fast: the last start stopped on
        its tolerances rather than on ``max_evaluations``.

    Examples
    --------
    >>> from carpus import emg                                      # doctest: +SKIP
    >>> model = emg.EMGDrivenModel(n_starts=1).fit(trials)          # doctest: +SKIP
    >>> model.parameters_, model.score(held_out)                    # doctest: +SKIP
    """

    def __init__(self, parameters: SubjectParameters | None = None, *,
                 mapping: GroupMapping | None = None, free: Sequence[str] = DEFAULT_FREE,
                 bounds: Bounds | None = None, optimizer: Literal["fast", "annealing"] = "fast",
                 tendon: Literal["elastic", "rigid"] = "elastic", n_starts: int = 2,
                 max_evaluations: int = 100, annealing: AnnealingSettings | None = None,
                 strength_groups: Mapping[str, tuple[str, ...]] | None = None, seed: int = 0,
                 progress: ProgressCallback | None = None,
                 strength_scale: Literal["torque", "initial"] = "torque",
                 **fitted: Any) -> None:
        self.parameters = parameters
        self.mapping = mapping
        self.free = free
        self.bounds = bounds
        self.optimizer = optimizer
        self.tendon = tendon
        self.n_starts = n_starts
        self.max_evaluations = max_evaluations
        self.annealing = annealing
        self.strength_groups = strength_groups
        self.seed = seed
        self.progress = progress
        self.strength_scale = strength_scale
        if fitted:  # the old dataclass took the fitted attributes as constructor fields
            unknown = sorted(set(fitted) - set(FITTED_ATTRIBUTES))
            if unknown:
                raise TypeError(f"EMGDrivenModel() got unexpected keyword argument(s) "
                                f"{', '.join(unknown)}")
            warnings.warn(f"EMGDrivenModel({', '.join(sorted(fitted))}=...): fitted attributes "
                          "as constructor arguments are deprecated; fit() sets them "
                          "(EMGDrivenModel.load reads a saved fit)", DeprecationWarning,
                          stacklevel=2)
            for k, v in fitted.items():
                setattr(self, k, v)

    # -- scikit-learn's estimator protocol -------------------------------------------------
    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor's hyperparameters, as given (``deep`` is accepted and ignored)."""
        return {k: getattr(self, k) for k in _HYPERPARAMETERS}

    def set_params(self, **params: Any) -> EMGDrivenModel:
        """Set hyperparameters by name; returns ``self`` (the fitted attributes stay)."""
        for k, v in params.items():
            if k not in _HYPERPARAMETERS:
                raise CarpusError(f"EMGDrivenModel.set_params: unknown hyperparameter {k!r}; "
                                  f"choose from {', '.join(_HYPERPARAMETERS)}")
            setattr(self, k, v)
        return self

    def __repr__(self) -> str:
        changed = []
        for k, default in _HYPERPARAMETERS.items():
            v = getattr(self, k)
            if v is not default and not (isinstance(v, (str, int, float, tuple)) and v == default):
                changed.append(f"{k}={'<SubjectParameters>' if k == 'parameters' else repr(v)}")
        return f"EMGDrivenModel({', '.join(changed)})"

    @property
    def is_fitted(self) -> bool:
        """True once :meth:`fit` (or :meth:`load`) has set the fitted attributes."""
        return getattr(self, "parameters_", None) is not None

    # -- the resolved hyperparameters ------------------------------------------------------
    def _initial(self) -> SubjectParameters:
        if self.parameters is None:
            return default_parameters()
        if not isinstance(self.parameters, SubjectParameters):
            raise CarpusError(f"EMGDrivenModel: parameters must be SubjectParameters; got "
                              f"{type(self.parameters).__name__}")
        return self.parameters

    def _mapping(self) -> GroupMapping:
        return GroupMapping() if self.mapping is None else self.mapping

    def _bounds(self) -> Bounds:
        return Bounds() if self.bounds is None else self.bounds

    def _strength_groups(self) -> Mapping[str, tuple[str, ...]]:
        return dict(STRENGTH_GROUPS) if self.strength_groups is None else self.strength_groups

    def _problem(self, trials: Sequence[Trial]) -> _Problem:
        if self.optimizer not in ("fast", "annealing"):
            raise CarpusError(f"optimizer must be 'fast' or 'annealing'; got {self.optimizer!r}")
        if self.strength_scale not in ("torque", "initial"):
            raise CarpusError("strength_scale must be 'torque' or 'initial'; got "
                              f"{self.strength_scale!r}")
        if self.tendon not in ("elastic", "rigid"):
            raise CarpusError(f"tendon must be 'elastic' or 'rigid'; got {self.tendon!r}")
        for name in ("n_starts", "max_evaluations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise CarpusError(f"EMGDrivenModel: {name} must be an integer >= 1; got {v!r}")
        if not trials:
            raise CarpusError("calibration needs at least one trial")
        return _Problem(self._initial(), list(trials), self._mapping(), self.free,
                        self._bounds(), self.tendon, self._strength_groups())

    def objective(self, trials: Sequence[Trial], parameters: SubjectParameters | None = None
                  ) -> float:
        """The CEINMS objective of ``parameters`` (default: fitted, else initial) on ``trials``."""
        if not trials:
            raise CarpusError("calibration needs at least one trial")
        p = parameters or getattr(self, "parameters_", None) or self._initial()
        pb = _Problem(p, list(trials), self._mapping(), (), self._bounds(), self.tendon,
                      self._strength_groups())
        return pb.objective(np.zeros(0))

    def fit(self, trials: Sequence[Trial]) -> EMGDrivenModel:
        """Calibrate on ``trials`` (with measured torque); sets the fitted attributes and
        returns ``self``."""
        t0 = _time.perf_counter()
        pb = self._problem(trials)
        if not pb.kind:
            raise CarpusError("no free parameters to calibrate")
        gain = 1.0
        if self.strength_scale == "torque" and "strength" in pb.free:
            g = pb.torque_gain(pb.x_from(pb.base))
            if not (math.isfinite(g) and g > 0):
                raise CarpusError(
                    f"the measured torque does not scale with the initial model's (least-squares "
                    f"gain {g:.3g}); is the torque's sign right (subject.json torque_sign)? "
                    "strength_scale='initial' keeps the absolute strength bounds")
            pb.scale_strength(g)
            gain = g
        z0 = pb.x_from(pb.base)
        initial = pb.objective(z0)
        converged: bool | None = None
        if self.optimizer == "annealing":
            a = self.annealing or AnnealingSettings()
            z, f, _, converged = _annealing(pb, z0, a, self.progress)
            if not converged:
                warnings.warn(
                    f"simulated annealing did not converge: it stopped at its budget of "
                    f"{a.max_evaluations} evaluations (objective {f:.4g} from "
                    f"{initial:.4g}) before the best objective held to "
                    f"epsilon {a.epsilon:g} over {a.n_epsilon} temperatures; raise "
                    "max_evaluations, or use BUDGET_ANNEALING or the fast optimiser",
                    AnnealingNotConvergedWarning, stacklevel=2)
        else:
            rng = np.random.default_rng(self.seed)
            starts = [z0] + [rng.uniform(0.1, 0.9, z0.size) for _ in range(max(self.n_starts, 1) - 1)]
            best = (z0, initial)
            for k, zs in enumerate(starts):
                zk, fk, converged = _projected_lm(pb, zs, self.max_evaluations)
                if fk < best[1]:
                    best = (zk, fk)
                if self.progress is not None:
                    self.progress(k + 1, len(starts), {"best": float(best[1])})
            z, f = best
        J = pb.jacobian(z)
        r = pb.residuals(z)
        dof = max(r.size - z.size, 1)
        s2 = float(r @ r) / dof
        cov = s2 * np.linalg.pinv(J.T @ J, rcond=1e-12, hermitian=True)
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        self.parameters_ = pb.params(z)
        self.objective_ = float(f)
        self.initial_objective_ = float(initial)
        self.labels_ = tuple(pb.labels)
        self.x_ = pb.lo + z * (pb.hi - pb.lo)
        self.identifiability_ = {lab: float(v) for lab, v in zip(pb.labels, se, strict=True)}
        self.n_evaluations_ = pb.evaluations
        self.strength_scale_ = gain
        self.converged_ = converged
        self.fit_time_ = _time.perf_counter() - t0
        return self

    def _fitted(self) -> SubjectParameters:
        p = getattr(self, "parameters_", None)
        if p is None:
            raise CarpusError("EMGDrivenModel is not fitted; call fit(trials) first "
                              "(or EMGDrivenModel.load(path) for a saved calibration)")
        return p

    def predict(self, trial: Trial, *, stiffness: bool = True) -> ForwardResult:
        """Open-loop run of the calibrated model on ``trial``."""
        return forward(self._fitted(), trial, mapping=self._mapping(), tendon=self.tendon,
                       stiffness=stiffness)

    def evaluate(self, trial: Trial) -> TrialEvaluationResult:
        """Cycle-average R and RMSE of the prediction on ``trial`` (spec 2.9)."""
        if trial.torque is None:
            raise CarpusError(f"trial {trial.name}: no measured torque to score against")
        res = self.predict(trial, stiffness=False)
        return evaluate_trial(trial.time, trial.torque, res.torque, name=trial.name)

    def score(self, trial: Trial) -> float:
        """Pearson R between the cycle-averaged measured and predicted torque."""
        return self.evaluate(trial).r

    def not_identifiable(self, threshold: float = 0.1) -> tuple[str, ...]:
        """Free parameters whose local standard error exceeds ``threshold`` of their range."""
        self._fitted()
        return tuple(k for k, v in self.identifiability_.items() if v > threshold)

    def save(self, path: str | Path) -> Path:
        """Write the calibrated parameters (JSON) with the calibration record."""
        p = self._fitted()
        extra = {"calibration": {
            "optimizer": self.optimizer, "tendon": self.tendon, "free": list(self.free),
            "objective": self.objective_, "initial_objective": self.initial_objective_,
            "n_evaluations": self.n_evaluations_, "fit_time_s": self.fit_time_,
            "converged": self.converged_, "strength_scale": self.strength_scale,
            "strength_gain": self.strength_scale_,
            "mapping": self._mapping().to_dict(),
            "identifiability_se_fraction": self.identifiability_,
            "not_identifiable": list(self.not_identifiable())}}
        return save_parameters(p, path, extra)

    @classmethod
    def load(cls, path: str | Path, **kwargs: Any) -> EMGDrivenModel:
        """A fitted model from a file written by :meth:`save` (``kwargs``: hyperparameters).

        The parameters read become both the initial and the fitted parameters; the other
        fitted attributes hold "not known here" values (NaN objective, 0 evaluations,
        ``converged_`` None, no identifiability).
        """
        p = load_parameters(path)
        m = cls(parameters=p, **kwargs)
        m.parameters_ = p
        m.objective_ = m.initial_objective_ = m.fit_time_ = math.nan
        m.n_evaluations_ = 0
        m.labels_ = ()
        m.x_ = None
        m.identifiability_ = {}
        m.strength_scale_ = 1.0
        m.converged_ = None
        return m
