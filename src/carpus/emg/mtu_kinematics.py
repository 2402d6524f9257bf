"""MTU lengths, lengthening speeds and moment arms per frame (spec 2.5).

Two sources:

* a carpus model's geometry at the recorded joint angle
  (:func:`kinematics_from_model`), with the other coordinates fixed by the user;
* OpenSim MuscleAnalysis outputs ``*_Length.sto`` and ``*_MomentArm_<coord>.sto``
  (:func:`read_muscle_analysis`).

Moment arms are ``r = -dl_MT/dθ`` (+ = flexion for flexors), as OpenSim and carpus.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from carpus._readonly import frozen
from carpus.errors import CarpusError
from carpus.io import Table, read_table, table_from_arrays, write_table
from carpus.model import Model

__all__ = ["MTUKinematics", "MONSABERT_SUBSTITUTES", "kinematics_from_model",
           "read_muscle_analysis", "write_muscle_analysis"]

FloatArray = NDArray[np.float64]
ARM_SLOPE_STEP = 1e-6  # rad, as carpus.muscles.moment_arm_derivative's default step

#: Monsabert 2018 has no FDSR; its palmaris longus (a central palmar wrist flexor
#: crossing the carpal tunnel region) stands in for the FDSR path [DEFAULT].
MONSABERT_SUBSTITUTES = {"ECRL": "ECRL", "ECRB": "ECRB", "ECU": "ECU", "FCR": "FCR",
                         "FCU": "FCU", "FDSR": "PL"}


@dataclass(frozen=True, slots=True, kw_only=True)
class MTUKinematics:
    """Per-frame MTU kinematics of one DoF, arrays ``(n_t, n_mus)``.

    Attributes
    ----------
    time : (n_t,) s.
    muscles : n_mus names.
    length : m, l_MT.   velocity : m/s, dl_MT/dt (+ lengthening).
    moment_arm : m, r = -dl_MT/dθ.
    moment_arm_derivative : m/rad, dr/dθ (for the joint stiffness), or None.
    angle : (n_t,) rad, the joint angle, or None.
    """

    time: FloatArray
    muscles: tuple[str, ...]
    length: FloatArray
    velocity: FloatArray
    moment_arm: FloatArray
    moment_arm_derivative: FloatArray | None = None
    angle: FloatArray | None = None

    def __post_init__(self) -> None:
        t = frozen(self.time)
        n = len(self.muscles)
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "muscles", tuple(self.muscles))
        for name in ("length", "velocity", "moment_arm", "moment_arm_derivative"):
            a = getattr(self, name)
            if a is None:
                continue
            a = frozen(a)
            if a.shape != (t.size, n):
                raise CarpusError(f"MTUKinematics.{name}: shape {a.shape}, expected {(t.size, n)}")
            if not np.all(np.isfinite(a)):
                raise CarpusError(f"MTUKinematics.{name} must be finite")
            object.__setattr__(self, name, a)
        if np.any(self.length <= 0):
            raise CarpusError("MTUKinematics.length must be > 0 m")
        if self.angle is not None:
            a = frozen(self.angle)
            if a.shape != t.shape:
                raise CarpusError(f"MTUKinematics.angle: shape {a.shape}, expected {t.shape}")
            object.__setattr__(self, "angle", a)

    def select(self, muscles: Sequence[str]) -> MTUKinematics:
        """The same kinematics with the columns of ``muscles`` in that order."""
        idx = []
        for m in muscles:
            if m not in self.muscles:
                raise CarpusError(f"kinematics: unknown muscle {m!r}; have {', '.join(self.muscles)}")
            idx.append(self.muscles.index(m))
        d = self.moment_arm_derivative
        return MTUKinematics(time=self.time, muscles=tuple(muscles), length=self.length[:, idx],
                             velocity=self.velocity[:, idx], moment_arm=self.moment_arm[:, idx],
                             moment_arm_derivative=None if d is None else d[:, idx],
                             angle=self.angle)


def kinematics_from_model(
    model: Model, time: ArrayLike, angle: ArrayLike, *, coordinate: str = "flexion",
    fixed: Mapping[str, float] | None = None,
    substitutes: Mapping[str, str] = MONSABERT_SUBSTITUTES,
    reference_length: Mapping[str, float] | None = None, reference_angle: float = 0.0,
) -> MTUKinematics:
    """MTU kinematics from a carpus model at the joint angles of a trial.

    Parameters
    ----------
    model : compiled carpus model (e.g. ``carpus.load_model("monsabert2018")``).
    time : (n_t,) s.   angle : (n_t,) rad, the recorded ``coordinate``.
    coordinate : the driven coordinate.
    fixed : other coordinates (rad), default their model defaults (elbow/forearm
        posture for models that have them).
    substitutes : MTU name → model muscle whose path it uses.
    reference_length : MTU name → l_MT (m) at ``reference_angle``; lengths are
        shifted so that this holds, keeping the model's excursions and moment arms.
        None keeps the model's own lengths.

    Departures from the published model
    -----------------------------------
    The paper takes l_MT and r from a scaled MoBL-ARMS OpenSim model. The
    Monsabert paths give moment arms and excursions but absolute lengths that
    belong to Monsabert's own muscle parameters; with MoBL-ARMS l_opt and l_ts the
    lengths are therefore offset (``reference_length``; the default pipeline uses
    ``l_ts + l_opt cos φ0`` at neutral, fibres at optimal length when relaxed).
    """
    from carpus.geometry.paths import length, moment_arms

    t = np.asarray(time, dtype=np.float64)
    th = np.asarray(angle, dtype=np.float64)
    if t.shape != th.shape or t.ndim != 1:
        raise CarpusError(f"time and angle must be equal-length 1-D arrays; got {t.shape}, {th.shape}")
    j = int(model.coordinate(coordinate))
    q0 = np.array(model.coordinate_default, dtype=np.float64)
    for name, value in (fixed or {}).items():
        q0[int(model.coordinate(name))] = value
    q = np.broadcast_to(q0, (t.size, q0.size)).copy()
    q[:, j] = th
    names = tuple(substitutes)
    idx = []
    for m in names:
        src = substitutes[m]
        if src not in model.muscle_names:
            raise CarpusError(f"kinematics: model {model.name!r} has no muscle {src!r} "
                              f"(for {m}); muscles: {', '.join(model.muscle_names)}")
        idx.append(model.muscle_names.index(src))
    L = length(model, q)[:, idx]
    R = moment_arms(model, q)[:, idx, j]
    D = _arm_slope(model, q, j, idx)
    if reference_length is not None:
        qr = q0.copy()
        qr[j] = reference_angle
        Lr = length(model, qr)[idx]
        L = L + np.array([reference_length[m] for m in names]) - Lr
    qdot = np.gradient(th, t)
    return MTUKinematics(time=t, muscles=names, length=L, velocity=-R * qdot[:, None],
                         moment_arm=R, moment_arm_derivative=D, angle=th)


def _arm_slope(model: Model, q: FloatArray, j: int, idx: Sequence[int],
               step: float = ARM_SLOPE_STEP) -> FloatArray:
    """dr_j/dθ_j (n_t, len(idx)) m/rad: central differences about coordinate ``j`` alone.

    The entries ``[..., idx, j, j]`` of :func:`carpus.muscles.moment_arm_derivative`, the
    same numbers, from 2 moment-arm evaluations per frame instead of 2 ``n_dof``.
    """
    from carpus.geometry.paths import moment_arms

    qq = np.stack([q, q])  # (2, n_t, n_dof): q + step e_j, q - step e_j
    qq[0, :, j] = q[:, j] + step
    qq[1, :, j] = q[:, j] - step
    r = moment_arms(model, qq)[:, :, idx, j]
    return (r[0] - r[1]) / (2.0 * step)


def _columns(table: Table, muscles: Sequence[str] | None, path: Path) -> tuple[tuple[str, ...], FloatArray]:
    labels = table.labels[1:]
    names = tuple(muscles) if muscles is not None else labels
    missing = [m for m in names if m not in labels]
    if missing:
        raise CarpusError(f"{path}: no column(s) {', '.join(missing)}")
    return names, np.stack([table.column(m) for m in names], axis=1)


def read_muscle_analysis(length_path: str | Path, moment_arm_path: str | Path, *,
                         muscles: Sequence[str] | None = None,
                         angle: ArrayLike | None = None) -> MTUKinematics:
    """Kinematics from OpenSim MuscleAnalysis ``*_Length.sto`` and ``*_MomentArm_<c>.sto``.

    The speed is the time derivative (``numpy.gradient``) of the length. ``dr/dθ``
    comes from a cubic fit of r against the angle when ``angle`` (n_t,) rad is given.
    """
    lp, mp = Path(length_path), Path(moment_arm_path)
    lt, mt = read_table(lp), read_table(mp)
    names, L = _columns(lt, muscles, lp)
    _, R = _columns(mt, names, mp)
    t = lt.time
    if mt.n_rows != lt.n_rows or not np.allclose(mt.time, t, atol=1e-9):
        raise CarpusError(f"{lp} and {mp} have different time columns")
    D = None
    th = None
    if angle is not None:
        th = np.asarray(angle, dtype=np.float64)
        if th.shape != t.shape:
            raise CarpusError(f"angle has {th.size} samples, {lp} has {t.size}")
        if np.ptp(th) > 1e-3:
            D = np.stack([np.polyval(np.polyder(np.polyfit(th, R[:, i], 3)), th)
                          for i in range(R.shape[1])], axis=1)
    return MTUKinematics(time=t, muscles=names, length=L, velocity=np.gradient(L, t, axis=0),
                         moment_arm=R, moment_arm_derivative=D, angle=th)


def write_muscle_analysis(kin: MTUKinematics, stem: str | Path, coordinate: str = "flexion"
                          ) -> tuple[Path, Path]:
    """Write ``<stem>_Length.sto`` and ``<stem>_MomentArm_<coordinate>.sto`` (atomic)."""
    stem = Path(stem)
    a = write_table(table_from_arrays(kin.time, {m: kin.length[:, i] for i, m in enumerate(kin.muscles)},
                                      name="Length", in_degrees=False),
                    stem.with_name(stem.name + "_Length.sto"))
    b = write_table(table_from_arrays(kin.time, {m: kin.moment_arm[:, i] for i, m in enumerate(kin.muscles)},
                                      name=f"MomentArm_{coordinate}", in_degrees=False),
                    stem.with_name(stem.name + f"_MomentArm_{coordinate}.sto"))
    return a, b
