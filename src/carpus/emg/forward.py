"""Open-loop EMG-driven estimation: excitation → activation → Hill MTU → torque (spec 2.2–2.7).

Per MTU ``i`` and frame ``k`` (one DoF, wrist flexion-extension)::

    e_i = e_group(i)                                       (Table I mapping)
    a_i = CEINMS activation(e_i; C1_i, C2_i, A_i, d)        (spec 2.2)
    F_i = Hill MTU(l_MT,i, v_MT,i, a_i; s_i, l_opt,i, l_ts,i, γ, d_m)   (spec 2.3, 2.4)
    τ   = Σ_i r_i F_i                                       (spec 2.5)
    P   = Σ_i [100 (EET not bracketed) + 100 (l~ - 1)^2 if |l~ - 1| > 0.5]   (CEINMS penalties)
    K_joint = Σ_i [ r_i^2 K^MTU_i - (dr_i/dθ) F_i ]         (spec 2.7)

References: Lloyd & Besier 2003; Pizzolato et al. 2015 (CEINMS); Sartori et al. 2015.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from carpus._readonly import frozen
from carpus.activation import CEINMSActivation, ExponentialNonlinearity
from carpus.errors import CarpusError, FileFormatError
from carpus.io import write_json
from carpus.status import StatusCode, StatusMixin, describe
from carpus.muscles import (
    EquilibriumTendonSolver,
    MuscleTendonParameters,
    curve_set,
    equilibrium_elastic_tendon,
    joint_stiffness,
    muscle_stiffness,
    rigid_tendon,
)
from carpus.emg.mapping import MTU_NAMES, GroupMapping, default_mtu_table
from carpus.emg.mtu_kinematics import MTUKinematics

__all__ = ["SubjectParameters", "default_parameters", "Trial", "ForwardResult", "forward",
           "save_parameters", "load_parameters", "muscle_forces"]

FloatArray = NDArray[np.float64]
Tendon = Literal["elastic", "rigid"]
PENALTY_EET = 100.0
PENALTY_LENGTH = 100.0


@dataclass(frozen=True, slots=True, kw_only=True)
class SubjectParameters:
    """All parameters of the subject model: MTUs plus activation (spec 2.2, 2.3, 2.8).

    Attributes
    ----------
    muscles : :class:`~carpus.muscles.MuscleTendonParameters` of the n MTUs
        (names, F_max, l_opt, l_ts, φ0, strength s, γ, d_m, curves).
    c1, c2 : (n,) recursive-filter coefficients in (-1, 1) (CEINMS sign).
    shape : (n,) exponential shape factor A in (-3, 0).
    delay : s, electromechanical delay d (shared), default 0.015 [DEFAULT].
    curve_family : tag of the curve set (for saving), default "ceinms".
    """

    muscles: MuscleTendonParameters
    c1: FloatArray
    c2: FloatArray
    shape: FloatArray
    delay: float = 0.015
    curve_family: str = "ceinms"

    def __post_init__(self) -> None:
        n = self.muscles.n_muscles
        for name in ("c1", "c2", "shape"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.ndim == 0:
                a = np.full(n, float(a))
            if a.shape != (n,):
                raise CarpusError(f"SubjectParameters.{name}: shape {a.shape}, expected ({n},)")
            object.__setattr__(self, name, frozen(a))
        if np.any(np.abs(self.c1) >= 1) or np.any(np.abs(self.c2) >= 1):
            raise CarpusError("SubjectParameters: |c1|, |c2| must be < 1")
        if np.any(self.shape <= -3) or np.any(self.shape >= 0):
            raise CarpusError("SubjectParameters: shape A must lie in (-3, 0)")
        if not (np.isfinite(self.delay) and self.delay >= 0):
            raise CarpusError(f"SubjectParameters: delay must be >= 0 s; got {self.delay}")

    @property
    def names(self) -> tuple[str, ...]:
        """MTU names."""
        return self.muscles.names

    def replace(self, **changes: Any) -> SubjectParameters:
        """A copy with activation fields and/or muscle fields changed.

        Muscle fields (``strength``, ``tendon_slack_length``, ``optimal_fiber_length``, …)
        are forwarded to the :class:`MuscleTendonParameters`.
        """
        own = {k: changes.pop(k) for k in list(changes) if k in ("c1", "c2", "shape", "delay")}
        muscles = dataclasses.replace(self.muscles, **changes) if changes else self.muscles
        return dataclasses.replace(self, muscles=muscles, **own)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (SI units, radians)."""
        m = self.muscles
        return {
            "format": "carpus.emg.SubjectParameters/1",
            "curve_family": self.curve_family,
            "delay_s": float(self.delay),
            "muscles": [
                {"name": n, "max_isometric_force_N": float(m.max_isometric_force[i]),
                 "optimal_fiber_length_m": float(m.optimal_fiber_length[i]),
                 "tendon_slack_length_m": float(m.tendon_slack_length[i]),
                 "pennation_angle_rad": float(m.pennation_angle[i]),
                 "max_contraction_velocity_lopt_per_s": float(m.max_contraction_velocity[i]),
                 "strength": float(m.strength[i]), "gamma": float(m.gamma[i]),
                 "damping": float(m.damping[i]), "c1": float(self.c1[i]),
                 "c2": float(self.c2[i]), "shape": float(self.shape[i])}
                for i, n in enumerate(m.names)],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SubjectParameters:
        """Inverse of :meth:`to_dict`."""
        try:
            rows = d["muscles"]
            col = {k: np.array([r[k] for r in rows], dtype=np.float64) for k in rows[0]
                   if k != "name"}
            fam = str(d.get("curve_family", "ceinms"))
            mtp = MuscleTendonParameters(
                max_isometric_force=col["max_isometric_force_N"],
                optimal_fiber_length=col["optimal_fiber_length_m"],
                tendon_slack_length=col["tendon_slack_length_m"],
                pennation_angle=col["pennation_angle_rad"],
                max_contraction_velocity=col["max_contraction_velocity_lopt_per_s"],
                strength=col["strength"], gamma=col["gamma"], damping=col["damping"],
                curves=(curve_set(fam),) * len(rows), names=tuple(r["name"] for r in rows))
            return cls(muscles=mtp, c1=col["c1"], c2=col["c2"], shape=col["shape"],
                       delay=float(d["delay_s"]), curve_family=fam)
        except (KeyError, IndexError, TypeError) as exc:
            raise FileFormatError(f"not a carpus SubjectParameters document (missing {exc})") from None


def default_parameters(*, c1: float = -0.5, c2: float = -0.5, shape: float = -1.5,
                       delay: float = 0.015, gamma: float = 0.15, damping: float = 0.1,
                       curve_family: str = "ceinms") -> SubjectParameters:
    """The six wrist MTUs of ``ceinms_wrist_mtu_defaults.csv`` with CEINMS defaults.

    γ = 0.15 and d_m = 0.1 are CEINMS's ``mtuDefault``; C1 = C2 = -0.5 and A = -1.5
    are the middles of the calibration bounds [DEFAULT]; strength 1.
    """
    rows = {r["mtu"]: r for r in default_mtu_table()}
    names = MTU_NAMES
    mtp = MuscleTendonParameters(
        max_isometric_force=[float(rows[n]["Fmax_N"]) for n in names],
        optimal_fiber_length=[float(rows[n]["l_opt_m"]) for n in names],
        tendon_slack_length=[float(rows[n]["l_ts_m"]) for n in names],
        pennation_angle=[float(rows[n]["pennation_rad"]) for n in names],
        gamma=gamma, damping=damping, curves=(curve_set(curve_family),) * len(names),
        names=names)
    return SubjectParameters(muscles=mtp, c1=c1, c2=c2, shape=shape, delay=delay,
                             curve_family=curve_family)


def save_parameters(params: SubjectParameters, path: str | Path,
                    extra: Mapping[str, Any] | None = None) -> Path:
    """Write parameters (plus optional ``extra`` entries) as JSON, atomically."""
    d = params.to_dict()
    if extra:
        d.update(extra)
    return write_json(d, path)


def load_parameters(path: str | Path) -> SubjectParameters:
    """Read parameters written by :func:`save_parameters`."""
    from carpus.io.validate import read_parameters_document

    p = Path(path)
    d = read_parameters_document(p)  # UTF-8, strict JSON, the declared schema: one line
    try:
        return SubjectParameters.from_dict(d)
    except FileFormatError as exc:
        raise FileFormatError(f"{p}: {exc}") from None


@dataclass(frozen=True, slots=True, kw_only=True)
class Trial:
    """One trial on the model grid (uniform, usually 100 Hz).

    Attributes
    ----------
    name : trial name.
    time : (n_t,) s, uniform.
    groups : names of the excitation groups.
    excitation : (n_t, n_groups) normalised excitation in [0, 1].
    kinematics : :class:`MTUKinematics` on the same time grid.
    torque : (n_t,) N m measured joint torque (+ flexion), or None.
    flat_groups : groups with no activity in this trial (reported, see
        :class:`~carpus.emg.processing.FlatExcitationWarning`).
    """

    name: str
    time: FloatArray
    groups: tuple[str, ...]
    excitation: FloatArray
    kinematics: MTUKinematics
    torque: FloatArray | None = None
    flat_groups: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = frozen(self.time)
        object.__setattr__(self, "time", t)
        e = frozen(self.excitation)
        if e.shape != (t.size, len(self.groups)):
            raise CarpusError(f"trial {self.name}: excitation shape {e.shape}, expected "
                              f"{(t.size, len(self.groups))} (signals of unequal length?)")
        if not np.all(np.isfinite(e)) or np.any(e < 0) or np.any(e > 1 + 1e-12):
            raise CarpusError(f"trial {self.name}: excitation must be finite and in [0, 1]")
        object.__setattr__(self, "excitation", frozen(np.clip(e, 0.0, 1.0)))
        if self.kinematics.time.shape != t.shape or not np.allclose(self.kinematics.time, t,
                                                                     atol=1e-9):
            raise CarpusError(f"trial {self.name}: kinematics have {self.kinematics.time.size} "
                              f"frames, excitation {t.size} (signals of unequal length)")
        if self.torque is not None:
            tq = frozen(self.torque)
            if tq.shape != t.shape:
                raise CarpusError(f"trial {self.name}: torque has {tq.size} frames, excitation "
                                  f"{t.size} (signals of unequal length)")
            if not np.all(np.isfinite(tq)):
                raise CarpusError(f"trial {self.name}: torque must be finite")
            object.__setattr__(self, "torque", tq)
        if t.size < 3:
            raise CarpusError(f"trial {self.name}: needs at least 3 frames")
        object.__setattr__(self, "groups", tuple(self.groups))
        object.__setattr__(self, "flat_groups", tuple(self.flat_groups))

    @property
    def sample_rate(self) -> float:
        """Hz."""
        return float((self.time.size - 1) / (self.time[-1] - self.time[0]))

    def muscle_excitation(self, mapping: GroupMapping, muscles: Sequence[str]) -> FloatArray:
        """(n_t, n_mus) excitation of each muscle through ``mapping``."""
        for g in mapping.group_names:
            if g not in self.groups:
                raise CarpusError(f"trial {self.name}: no excitation group {g!r}; have "
                                  f"{', '.join(self.groups)}")
        cols = [self.groups.index(g) for g in mapping.group_names]
        return self.excitation[:, cols] @ mapping.matrix(muscles)


@dataclass(frozen=True, slots=True, kw_only=True)
class ForwardResult(StatusMixin):
    """Everything one open-loop run computes; arrays ``(n_t, n_mus)`` unless noted.

    Attributes
    ----------
    time : (n_t,) s.   muscles : names.
    excitation, neural_activation, activation : 1.
    fiber_length : m.   fiber_velocity : m/s.   normalized_fiber_length : 1.
    force : N, MTU (tendon) force.   moment : N m, r_i F_i.
    torque : (n_t,) N m, Σ r_i F_i (+ flexion).
    penalty : (n_t,) CEINMS penalty per frame (summed over MTUs).
    converged : bool, EET equilibrium found (True everywhere for a rigid tendon).
    fiber_stiffness, tendon_stiffness, mtu_stiffness : N/m (K^m, K^t, K^MTU), or None.
    joint_stiffness : (n_t,) N m/rad incl. the −(dr/dθ) F term, or None.
    status : (n_t,) int per frame (:mod:`carpus.status`): 0;
        :attr:`~carpus.status.StatusCode.NOT_CONVERGED` where an MTU's tendon
        equilibrium was not found (it holds the rigid-tendon values, and the CEINMS
        penalty counts it); :attr:`~carpus.status.StatusCode.NOT_FINITE` where the
        torque is not finite. message : (n_t,) one line per frame; ok : all 0.
    """

    time: FloatArray
    muscles: tuple[str, ...]
    excitation: FloatArray
    neural_activation: FloatArray
    activation: FloatArray
    fiber_length: FloatArray
    fiber_velocity: FloatArray
    normalized_fiber_length: FloatArray
    force: FloatArray
    moment: FloatArray
    torque: FloatArray
    penalty: FloatArray
    converged: NDArray[np.bool_]
    fiber_stiffness: FloatArray | None = None
    tendon_stiffness: FloatArray | None = None
    mtu_stiffness: FloatArray | None = None
    joint_stiffness: FloatArray | None = None

    @property
    def status(self) -> NDArray[np.int64]:
        """(n_t,) per frame: 0, NOT_CONVERGED or NOT_FINITE (class docstring)."""
        conv = np.asarray(self.converged, dtype=bool).reshape(len(self.time), -1).all(axis=1)
        code = np.where(conv, 0, int(StatusCode.NOT_CONVERGED))
        return np.where(np.isfinite(self.torque), code, int(StatusCode.NOT_FINITE)).astype(np.int64)

    @property
    def message(self) -> tuple[str, ...]:
        """(n_t,) "ok", or the frame's time and the MTUs without a tendon equilibrium."""
        conv = np.asarray(self.converged, dtype=bool).reshape(len(self.time), -1)

        def detail(k: int) -> str:
            bad = [m for m, c in zip(self.muscles, conv[k], strict=True) if not c]
            return (f"t = {float(self.time[k]):.4g} s"
                    + (f", no tendon equilibrium for {', '.join(bad)} (rigid-tendon values "
                       "used)" if bad else ""))
        return describe(self.status, detail=detail)  # type: ignore[return-value]


def activations(params: SubjectParameters, excitation: FloatArray, sample_rate: float,
                idx: Sequence[int] | None = None) -> tuple[FloatArray, FloatArray]:
    """Neural activation u and muscle activation a ``(n_t, len(idx))`` of MTUs ``idx``."""
    idx = range(params.muscles.n_muscles) if idx is None else idx
    u = np.empty((excitation.shape[0], len(idx)))
    a = np.empty_like(u)
    for col, i in enumerate(idx):
        act = CEINMSActivation(c1=float(params.c1[i]), c2=float(params.c2[i]),
                               delay=float(params.delay),
                               nonlinearity=ExponentialNonlinearity(shape=float(params.shape[i])))
        r = act.compute(excitation[:, col], sample_rate)
        u[:, col] = r.neural_activation
        a[:, col] = np.clip(r.activation, 0.0, 1.0)
    return u, a


def penalties(state_lnorm: FloatArray, converged: NDArray[np.bool_]) -> FloatArray:
    """CEINMS ``MTU::getPenalty`` per frame and MTU (same shape as the inputs)."""
    dev = state_lnorm - 1.0
    p = np.where(np.abs(dev) > 0.5, PENALTY_LENGTH * dev * dev, 0.0)
    return p + np.where(converged, 0.0, PENALTY_EET)


def muscle_forces(mtp: MuscleTendonParameters, kin_length: FloatArray, kin_velocity: FloatArray,
                  activation: FloatArray, tendon: Tendon = "elastic",
                  solver: EquilibriumTendonSolver | None = None):
    """The :class:`~carpus.muscles.MuscleTendonResult` of the MTUs (rigid or EET)."""
    if tendon == "elastic":
        return equilibrium_elastic_tendon(mtp, kin_length, kin_velocity, activation, solver=solver)
    if tendon == "rigid":
        return rigid_tendon(mtp, kin_length, kin_velocity, activation)
    raise CarpusError(f"tendon must be 'elastic' or 'rigid'; got {tendon!r}")


def forward(params: SubjectParameters, trial: Trial, *, mapping: GroupMapping | None = None,
            tendon: Tendon = "elastic", stiffness: bool = True,
            solver: EquilibriumTendonSolver | None = None) -> ForwardResult:
    """Open-loop estimation on one trial (spec 2.2–2.7).

    Parameters
    ----------
    params : subject parameters (n MTUs).
    trial : excitation and MTU kinematics on one time grid.
    mapping : groups → MTUs, default Table I.
    tendon : "elastic" (EET, default [DEFAULT, spec 2.10]) or "rigid" (ST).
    stiffness : also compute fibre, tendon, MTU and joint stiffness.
    solver : EET settings (default ``EquilibriumTendonSolver()``, velocity "rigid").

    Departures from the published model
    -----------------------------------
    The fibre velocity inside the EET force balance is the rigid-tendon one
    (CEINMS differentiates a spline through the fibre-length history); the
    electromechanical delay is applied on the input grid, linearly interpolated
    (see :class:`~carpus.activation.CEINMSActivation`).
    """
    mapping = mapping or GroupMapping()
    names = params.names
    kin = trial.kinematics.select(names)
    e = trial.muscle_excitation(mapping, names)
    u, a = activations(params, e, trial.sample_rate)
    st = muscle_forces(params.muscles, kin.length, kin.velocity, a, tendon, solver)
    f = np.asarray(st.tendon_force)
    moment = kin.moment_arm * f
    pen = penalties(st.normalized_fiber_length, st.converged)
    ks: dict[str, Any] = {}
    if stiffness:
        k = muscle_stiffness(params.muscles, st, a, rigid_tendon=tendon == "rigid")
        ks = {"fiber_stiffness": np.asarray(k.fiber), "tendon_stiffness": np.asarray(k.tendon),
              "mtu_stiffness": np.asarray(k.muscle_tendon)}
        if kin.moment_arm_derivative is not None:
            kj = joint_stiffness(kin.moment_arm[..., None], kin.moment_arm_derivative[..., None, None],
                                 k.muscle_tendon, f)
            ks["joint_stiffness"] = kj[:, 0, 0]
    return ForwardResult(
        time=trial.time, muscles=names, excitation=e, neural_activation=u, activation=a,
        fiber_length=np.asarray(st.fiber_length), fiber_velocity=np.asarray(st.fiber_velocity),
        normalized_fiber_length=np.asarray(st.normalized_fiber_length), force=f, moment=moment,
        torque=moment.sum(axis=1), penalty=pen.sum(axis=1), converged=np.asarray(st.converged),
        **ks)
