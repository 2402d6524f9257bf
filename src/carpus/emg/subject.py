"""A participant's lab files → processed :class:`~carpus.emg.forward.Trial` objects.

Folder layout (what :func:`carpus.emg.synthetic.write_subject` writes, and what a lab
exports)::

    subject.json                         participant, rates, groups, trials, kinematics source
    <trial>_discharges.csv               motor-unit discharge times (group,unit,time_s)
      or <trial>_excitation.sto          an already normalised excitation per group (CEINMS-style)
    <trial>_torque.sto                   measured joint torque, column "torque" (N m, + flexion)
    <trial>_angle.mot                    joint angle, column "<coordinate>" (degrees if inDegrees=yes)
    <trial>_MuscleAnalysis_Length.sto    optional OpenSim MuscleAnalysis outputs; without them
    <trial>_MuscleAnalysis_MomentArm_<coordinate>.sto   the carpus model named in subject.json is used

``subject.json`` names the model (``"model"``: a built-in name or an ``.osim`` path;
default ``monsabert2018``) and, for a model whose muscles are named otherwise,
``"model_muscles"``: MTU → model muscle, e.g. ``{"ECU": "ECU_pre-surgery"}`` for
``wrist.osim``.

Signals are put on the model grid (``model_rate_hz``, default 100 Hz) spanning the
torque record. Signals at another rate are resampled with a
:class:`~carpus.emg.processing.SamplingRateWarning`; signals that do not cover the
torque span are refused (unequal length); non-uniform sampling is refused.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field, field_validator

from carpus.emg.forward import Trial, default_parameters
from carpus.emg.mapping import MTU_NAMES, GroupMapping
from carpus.emg.mtu_kinematics import (
    MONSABERT_SUBSTITUTES,
    kinematics_from_model,
    read_muscle_analysis,
)
from carpus.emg.neural import read_discharges
from carpus.emg.processing import (
    FlatExcitationWarning,
    ProcessingSettings,
    envelope,
    normalisation_factors,
    resample,
    sample_rate_of,
)
from carpus.errors import CarpusError, FileFormatError
from carpus.io import read_table
from carpus.io.validate import StrictSchema, check_memory, check_time, load_json, validated

__all__ = ["Subject", "SubjectFile", "TrialEntry", "load_subject", "reference_lengths"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Subject:
    """A participant's processed trials.

    Attributes
    ----------
    name : participant.   trials : tuple of :class:`Trial` (file order).
    mapping : groups → MTUs.   normalisation : (n_groups,) per-group maxima (CST counts
        per sample after filtering).   info : the parsed ``subject.json``.
    """

    name: str
    trials: tuple[Trial, ...]
    mapping: GroupMapping
    normalisation: np.ndarray
    info: dict

    def trial(self, name: str) -> Trial:
        """The trial called ``name`` (also accepts its number, e.g. "4" for "trial4")."""
        for t in self.trials:
            if t.name == name or t.name == f"trial{name}":
                return t
        raise CarpusError(f"unknown trial {name!r}; available: "
                          f"{', '.join(t.name for t in self.trials)}")


def reference_lengths() -> dict[str, float]:
    """``l_ts + l_opt cos φ0`` of the default MTUs (neutral-posture l_MT for the geometry shift)."""
    p = default_parameters().muscles
    return {n: float(p.tendon_slack_length[i] + p.optimal_fiber_length[i]
                     * np.cos(p.pennation_angle[i])) for i, n in enumerate(p.names)}


_NAME = r"^[A-Za-z0-9_.\-]+$"  # a trial name is a file-name stem


class TrialEntry(StrictSchema):
    """One entry of ``subject.json``'s ``trials`` (an object; a bare name or number is
    also accepted)."""

    name: str = Field(min_length=1, max_length=200, pattern=_NAME)
    emg_samples: int | None = Field(default=None, ge=3, le=10**10)
    emg_t0: float | None = Field(default=None, ge=-1e6, le=1e6)


class SubjectFile(StrictSchema):
    """The declared schema of ``subject.json`` (see the module docstring).

    Rates in Hz (``emg_rate_hz`` in [100, 1e6], ``model_rate_hz`` in [1, 1e4]
    [DEFAULT: plausible lab rates]), ``posture_rad`` in rad within ±2π, ``torque_sign``
    ±1, ``groups`` group → MTUs (known, each in one group), ``trials`` with unique names.
    """

    format: str | None = None
    participant: str | None = Field(default=None, min_length=1, max_length=200)
    emg_rate_hz: float = Field(default=2048.0, ge=100.0, le=1e6)
    model_rate_hz: float = Field(default=100.0, ge=1.0, le=1e4)
    coordinate: str = Field(default="flexion", min_length=1, max_length=200)
    model: str = Field(default="monsabert2018", min_length=1)
    model_muscles: dict[str, str] = Field(default_factory=dict)
    posture_rad: dict[str, float] | None = None
    torque_sign: float = 1.0
    groups: dict[str, list[str]] = Field(min_length=1)
    trials: list[TrialEntry | str | int] = Field(min_length=1, max_length=10_000)

    @field_validator("posture_rad")
    @classmethod
    def _posture(cls, v: dict[str, float] | None) -> dict[str, float] | None:
        for k, x in (v or {}).items():
            if abs(x) > 2 * np.pi:
                raise ValueError(f"{k!r}: {x} rad is beyond ±2π (degrees given as radians?)")
        return v

    @field_validator("torque_sign")
    @classmethod
    def _sign(cls, v: float) -> float:
        if v not in (1.0, -1.0):
            raise ValueError("must be 1 or -1")
        return v

    @field_validator("groups")
    @classmethod
    def _groups(cls, v: dict[str, list[str]]) -> dict[str, list[str]]:
        seen: dict[str, str] = {}
        for g, ms in v.items():
            if not g or not ms:
                raise ValueError(f"group {g!r} must be a name driving at least one MTU")
            for m in ms:
                if m not in MTU_NAMES:
                    raise ValueError(f"group {g!r}: unknown MTU {m!r}; MTUs: "
                                     f"{', '.join(MTU_NAMES)}")
                if m in seen:
                    raise ValueError(f"MTU {m!r} is in groups {seen[m]!r} and {g!r}")
                seen[m] = g
        return v

    @field_validator("trials")
    @classmethod
    def _trials(cls, v: list[TrialEntry | str | int]) -> list[TrialEntry | str | int]:
        names = [t.name if isinstance(t, TrialEntry) else str(t) for t in v]
        for n in names:
            if not re.match(_NAME, n):
                raise ValueError(f"trial name {n!r} must be a file-name stem (letters, digits, "
                                 "_ . -)")
            if names.count(n) > 1:
                raise ValueError(f"trial {n!r} appears twice")
        return v


def _info(folder: Path) -> dict[str, Any]:
    """``subject.json``, decoded (UTF-8, strict JSON) and checked against
    :class:`SubjectFile`."""
    path = folder / "subject.json"
    if not folder.is_dir():
        raise CarpusError(f"{folder}: not a folder")
    if not path.is_file():
        raise CarpusError(f"{folder}: no subject.json (write one with `carpus emg synth`)")
    info = load_json(path, "subject.json")
    validated(SubjectFile, info, path)
    return info


def _subject_model(info: dict[str, Any], folder: Path) -> Any:
    """The model ``subject.json`` names: a built-in name, or an ``.osim`` path (relative
    paths are relative to the participant folder)."""
    import carpus

    name = info.get("model", "monsabert2018")
    if not isinstance(name, str) or not name:
        raise FileFormatError(f"{folder / 'subject.json'}: model must be a built-in name or an .osim "
                              f"path; got {name!r}")
    if name.lower().endswith(".osim") or "/" in name or os.sep in name:
        path = Path(name) if Path(name).is_absolute() else folder / name
        if not path.is_file():
            raise FileFormatError(f"{folder / 'subject.json'}: model: no such file {path}")
        name = str(path)
    return carpus.load_model(name)


def _model_muscles(info: dict[str, Any], path: Path, model: Any) -> dict[str, str]:
    """MTU name → the model muscle whose path it uses.

    ``monsabert2018`` uses :data:`MONSABERT_SUBSTITUTES` (its PL for FDSR); another model
    (e.g. an ``.osim`` file) its muscles of the same names. ``subject.json``'s
    ``model_muscles`` overrides single entries, e.g. ``{"ECU": "ECU_pre-surgery"}``.
    """
    subs = dict(MONSABERT_SUBSTITUTES) if model.name == "monsabert2018" else \
        {m: m for m in MONSABERT_SUBSTITUTES}
    given = info.get("model_muscles", {})
    if not isinstance(given, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                              for k, v in given.items()):
        raise FileFormatError(f"{path}: model_muscles must map MTU names to model muscle names; "
                              f"got {given!r}")
    unknown = sorted(set(given) - set(subs))
    if unknown:
        raise FileFormatError(f"{path}: model_muscles: unknown MTU(s) {', '.join(unknown)}; "
                              f"MTUs: {', '.join(subs)}")
    subs.update(given)
    missing = sorted(m for m, src in subs.items() if src not in model.muscle_names)
    if missing:
        raise FileFormatError(
            f"{path}: model {model.name!r} has no muscle for MTU(s) "
            + ", ".join(f"{m} ({subs[m]!r})" for m in missing)
            + "; map them with model_muscles, e.g. {\"" + missing[0] + "\": \"<model muscle>\"}; "
            f"model muscles: {', '.join(model.muscle_names)}")
    return subs


def _angle(table: Any, coord: str, path: Path) -> np.ndarray:
    """The joint angle (n,) rad of an ``<trial>_angle.mot``: the unit must be stated
    (``inDegrees``), values finite and within ±180° (a larger angle is degrees read as
    radians, or a broken file)."""
    if table.in_degrees is None:
        raise FileFormatError(f"{path}: the angle unit is not stated; add 'inDegrees=yes' (or "
                              "no) to the header")
    col = np.asarray(table.column(coord), dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(col))
    if bad.size:
        raise FileFormatError(f"{path}: column {coord!r} row {bad[0] + 1}: {float(col[bad[0]])!r} is "
                              "not finite")
    a = np.deg2rad(col) if table.in_degrees else col
    far = np.flatnonzero(np.abs(a) > np.pi)
    if far.size:
        unit = "deg" if table.in_degrees else "rad"
        raise FileFormatError(f"{path}: column {coord!r} row {far[0] + 1}: {col[far[0]]:.6g} "
                              f"{unit} is beyond ±180 deg" +
                              ("" if table.in_degrees else "; degrees read as radians?"))
    return a


def load_subject(folder: str | Path, trials: Sequence[str] | None = None, *,
                 settings: ProcessingSettings | None = None) -> Subject:
    """Read and process a participant folder (see the module docstring).

    Normalisation uses the maximum over *all* trials of the participant (paper),
    even when only ``trials`` are returned.
    """
    folder = Path(folder)
    info = _info(folder)
    s = settings or ProcessingSettings(rate=float(info.get("model_rate_hz", 100.0)))
    mapping = GroupMapping(groups=info["groups"])
    groups = mapping.group_names
    coord = str(info.get("coordinate", "flexion"))
    entries = [t if isinstance(t, dict) else {"name": str(t)} for t in info["trials"]]
    n_groups = len(groups)
    names = [e["name"] for e in entries]
    if trials is not None:
        for t in trials:
            if t not in names and f"trial{t}" not in names:
                raise CarpusError(f"unknown trial {t!r}; available: {', '.join(names)}")
    env: dict[str, np.ndarray] = {}
    grid: dict[str, np.ndarray] = {}
    raw: dict[str, dict[str, Any]] = {}
    fs_emg = float(info.get("emg_rate_hz", 2048.0))
    for e in entries:
        name = e["name"]
        tq_path = folder / f"{name}_torque.sto"
        tq = read_table(tq_path)
        if "torque" not in tq.labels or "time" not in tq.labels:
            raise FileFormatError(f"{tq_path}: needs the columns 'time' and 'torque'")
        t_tq = tq.time
        check_time(t_tq, str(tq_path))
        if t_tq.size < 2:
            raise FileFormatError(f"{tq_path}: needs at least 2 rows; got {t_tq.size}")
        sample_rate_of(t_tq, f"{name} torque")
        n = int(np.floor((t_tq[-1] - t_tq[0]) * s.rate + 1e-6)) + 1
        t = t_tq[0] + np.arange(n) / s.rate
        grid[name] = t
        torque = resample(t_tq, tq.column("torque") * float(info.get("torque_sign", 1.0)), t,
                          what=f"{name} torque", warn_rate=s.rate)
        dis_path = folder / f"{name}_discharges.csv"
        exc_path = folder / f"{name}_excitation.sto"
        if dis_path.exists():
            d = read_discharges(dis_path)
            n_emg = int(e.get("emg_samples", round((t[-1] - t[0] + 1.0 / s.rate) * fs_emg)))
            # the CST, its envelope and the filter's work arrays (~ 8 copies of float64)
            check_memory(64.0 * n_emg * n_groups, f"{folder / 'subject.json'}: trial {name}: "
                         f"{n_emg} EMG samples")
            t0 = float(e.get("emg_t0", t[0]))
            t_emg = t0 + np.arange(n_emg) / fs_emg
            cst = np.stack([d.cst(g, fs_emg, n_emg, t0=t0) if g in d.groups else np.zeros(n_emg)
                            for g in groups], axis=1)  # a group without discharges is flat
            y = envelope(cst, fs_emg, s)
            env[name] = resample(t_emg, y, t, what=f"{name} EMG")
            raw[name] = {"normalise": True}
        elif exc_path.exists():
            ex = read_table(exc_path)
            miss = [g for g in groups if g not in ex.labels]
            if miss:
                raise FileFormatError(f"{exc_path}: no column(s) {', '.join(miss)}")
            vals = np.stack([ex.column(g) for g in groups], axis=1)
            env[name] = resample(ex.time, vals, t, what=f"{name} excitation", warn_rate=s.rate)
            raw[name] = {"normalise": False}
        else:
            raise CarpusError(f"{folder}: trial {name} has neither {dis_path.name} nor "
                              f"{exc_path.name}")
        ang_path = folder / f"{name}_angle.mot"
        ang = read_table(ang_path)
        if coord not in ang.labels or "time" not in ang.labels:
            raise FileFormatError(f"{ang_path}: needs the columns 'time' and {coord!r}")
        check_time(ang.time, str(ang_path))
        a = _angle(ang, coord, ang_path)
        raw[name]["angle"] = resample(ang.time, a, t, what=f"{name} angle", warn_rate=s.rate)
        raw[name]["torque"] = torque
        ma_len = folder / f"{name}_MuscleAnalysis_Length.sto"
        ma_arm = folder / f"{name}_MuscleAnalysis_MomentArm_{coord}.sto"
        raw[name]["ma"] = (ma_len, ma_arm) if ma_len.exists() and ma_arm.exists() else None
    to_norm = {k: v for k, v in env.items() if raw[k]["normalise"]}
    peak = normalisation_factors(to_norm, groups) if to_norm else np.ones(len(groups))
    model = None
    substitutes: dict[str, str] = {}
    out = []
    for name in names:
        if trials is not None and name not in trials and name.removeprefix("trial") not in trials:
            continue
        t = grid[name]
        e = env[name] / peak if raw[name]["normalise"] else env[name]
        flat = tuple(g for g, m in zip(groups, e.max(axis=0), strict=True) if not m > 0)
        if flat:
            warnings.warn(f"trial {name}: no activity in group(s) {', '.join(flat)} (flat "
                          "cumulative spike train); exclude this trial", FlatExcitationWarning,
                          stacklevel=2)
        if raw[name]["ma"] is not None:
            ma_len, ma_arm = raw[name]["ma"]
            kin0 = read_muscle_analysis(ma_len, ma_arm)
            sample_rate_of(kin0.time, f"{name} MuscleAnalysis")
            if abs(1.0 / np.mean(np.diff(kin0.time)) - s.rate) > 1e-3 * s.rate or \
                    kin0.time.size != t.size or not np.allclose(kin0.time, t, atol=1e-6):
                L = resample(kin0.time, kin0.length, t, what=f"{name} MuscleAnalysis",
                             warn_rate=s.rate)
                R = resample(kin0.time, kin0.moment_arm, t, what=f"{name} MuscleAnalysis")
                from carpus.emg.mtu_kinematics import MTUKinematics

                kin0 = MTUKinematics(time=t, muscles=kin0.muscles, length=L,
                                     velocity=np.gradient(L, t, axis=0), moment_arm=R)
            ang = raw[name]["angle"]
            D = None
            if np.ptp(ang) > 1e-3:
                D = np.stack([np.polyval(np.polyder(np.polyfit(ang, kin0.moment_arm[:, i], 3)), ang)
                              for i in range(len(kin0.muscles))], axis=1)
            from carpus.emg.mtu_kinematics import MTUKinematics

            kin = MTUKinematics(time=t, muscles=kin0.muscles, length=kin0.length,
                                velocity=kin0.velocity, moment_arm=kin0.moment_arm,
                                moment_arm_derivative=D, angle=ang)
        else:
            if model is None:
                model = _subject_model(info, folder)
                substitutes = _model_muscles(info, folder / "subject.json", model)
            kin = kinematics_from_model(model, t, raw[name]["angle"], coordinate=coord,
                                        fixed=info.get("posture_rad"), substitutes=substitutes,
                                        reference_length=reference_lengths())
        out.append(Trial(name=name, time=t, groups=groups, excitation=np.clip(e, 0.0, 1.0),
                         kinematics=kin, torque=raw[name]["torque"], flat_groups=flat))
    return Subject(name=str(info.get("participant", folder.name)), trials=tuple(out),
                   mapping=mapping, normalisation=peak, info=info)
