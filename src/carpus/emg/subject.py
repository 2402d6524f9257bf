"""A participant's lab files → processed :class:`~carpus.emg.forward.Trial` objects.

Folder layout (what :func:`carpus.emg.synthetic.write_subject` writes, and what a lab
exports)::

    subject.json                         participant, rates, groups, trials, kinematics source
    <trial>_discharges.csv               motor-unit discharge times (group,unit,time_s)
      or <trial>_excitation.sto          an already normalised excitation per group (CEINMS-style)
    <trial>_torque.sto                   measured joint torque, column "torque" (N m, + flexion)
    <trial>_angle.mot                    joint angle, column "<coordinate>" (degrees if inDegrees=yes)
      or <trial>.c3d                     raw bipolar EMG (and optionally torque and angle) as
                                         analog channels, with a "c3d" section in subject.json
    <trial>_MuscleAnalysis_Length.sto    optional OpenSim MuscleAnalysis outputs; without them
    <trial>_MuscleAnalysis_MomentArm_<coordinate>.sto   the carpus model named in subject.json is used

``subject.json`` names the model (``"model"``: a built-in name or an ``.osim`` path;
default ``monsabert2018``) and, for a model whose muscles are named otherwise,
``"model_muscles"``: MTU → model muscle, e.g. ``{"ECU": "ECU_pre-surgery"}`` for
``wrist.osim``. The same map picks the MuscleAnalysis columns: the ``ECU`` MTU reads
the ``ECU_pre-surgery`` column of the MuscleAnalysis files.

**Bipolar EMG in C3D files.** A ``"c3d"`` section (:class:`C3DSection`) names, per
excitation group, the analog channel that records it (``"channels"``: group → label),
the filter chain (:class:`~carpus.emg.processing.BipolarSettings`: band-pass, full-wave
rectification, low-pass, zero-phase or causal), the normalisation (``"max"`` over the
participant's C3D trials, or ``"mvc"`` over the ``"mvc_trials"`` files, per channel, as
CEINMS) and, optionally, the torque and angle channels (``"torque_channel"`` times
``"torque_scale"`` N m per channel unit, then ``torque_sign``; ``"angle_channel"`` in
``"angle_unit"``). A trial reads its C3D file when its entry names one (``"c3d"``), or
from ``<trial>.c3d`` when it has neither discharges nor an excitation file. Channels
above the model rate are low-passed at 0.4 × the model rate (zero-phase Butterworth,
4th order [DEFAULT]) before they are resampled onto the model grid; an excitation above
1 (a trial stronger than the MVC) is clipped to 1.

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
from pydantic import Field, field_validator, model_validator

from carpus.emg.forward import Trial, default_parameters
from carpus.emg.mapping import MTU_NAMES, GroupMapping
from carpus.emg.mtu_kinematics import (
    MONSABERT_SUBSTITUTES,
    MTUKinematics,
    kinematics_from_model,
    read_muscle_analysis,
)
from carpus.emg.neural import read_discharges
from carpus.emg.processing import (
    BipolarSettings,
    FlatExcitationWarning,
    ProcessingSettings,
    bipolar_envelope,
    envelope,
    lowpass,
    normalisation_factors,
    resample,
    sample_rate_of,
)
from carpus.errors import CarpusError, FileFormatError
from carpus.io import read_table
from carpus.io.validate import StrictSchema, check_memory, check_time, load_json, validated

__all__ = ["C3DSection", "Subject", "SubjectFile", "TrialEntry", "load_subject",
           "reference_lengths"]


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
    c3d: str | None = Field(default=None, min_length=1, max_length=4096)


class C3DSection(StrictSchema):
    """``subject.json``'s ``"c3d"`` section: bipolar EMG (and torque, angle) in C3D files.

    Attributes
    ----------
    channels : excitation group → analog channel label (each group of ``groups``).
    band_hz : [low, high] Hz band-pass, default [20, 450]; null: no band-pass.
    band_order, lowpass_order : Butterworth orders (default 4, 4).
    lowpass_hz : Hz, low-pass of the rectified EMG, default 6.
    zero_phase : forward-backward filtering (default true) or causal.
    normalisation : "max" (default: the maximum envelope over the C3D trials) or "mvc".
    mvc_trials : C3D files (relative to the folder) of the MVC trials; needed for "mvc".
    torque_channel : analog label of the joint torque, or null (``<trial>_torque.sto``).
    torque_scale : N m per unit of that channel (default 1), before ``torque_sign``.
    angle_channel : analog label of the joint angle, or null (``<trial>_angle.mot``).
    angle_unit : "deg" or "rad", required with ``angle_channel``.
    """

    channels: dict[str, str] = Field(min_length=1)
    band_hz: list[float] | None = Field(default_factory=lambda: [20.0, 450.0])
    band_order: int = Field(default=4, ge=1, le=10)
    lowpass_hz: float = Field(default=6.0, gt=0.0, le=1e4)
    lowpass_order: int = Field(default=4, ge=1, le=10)
    zero_phase: bool = True
    normalisation: str = Field(default="max", pattern=r"^(max|mvc)$")
    mvc_trials: list[str] = Field(default_factory=list, max_length=1000)
    torque_channel: str | None = Field(default=None, min_length=1)
    torque_scale: float = Field(default=1.0, ge=-1e6, le=1e6)
    angle_channel: str | None = Field(default=None, min_length=1)
    angle_unit: str | None = Field(default=None, pattern=r"^(deg|rad)$")

    @field_validator("band_hz")
    @classmethod
    def _band(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and (len(v) != 2 or not 0 < v[0] < v[1]):
            raise ValueError("must be [low, high] Hz with 0 < low < high, or null")
        return v

    @field_validator("torque_scale")
    @classmethod
    def _scale(cls, v: float) -> float:
        if v == 0:
            raise ValueError("must not be 0")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> C3DSection:
        if self.normalisation == "mvc" and not self.mvc_trials:
            raise ValueError("normalisation 'mvc' needs mvc_trials (the MVC C3D files)")
        if self.angle_channel is not None and self.angle_unit is None:
            raise ValueError("angle_channel needs angle_unit ('deg' or 'rad')")
        return self

    def settings(self) -> BipolarSettings:
        """The filter chain as :class:`~carpus.emg.processing.BipolarSettings`."""
        return BipolarSettings(band=None if self.band_hz is None else tuple(self.band_hz),
                               band_order=self.band_order, cutoff=self.lowpass_hz,
                               order=self.lowpass_order, zero_phase=self.zero_phase,
                               normalisation=self.normalisation)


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
    c3d: C3DSection | None = None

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

    def check_c3d(self, path: Path) -> None:
        """The ``c3d`` section against ``groups`` and ``trials`` (one line naming the field)."""
        from carpus.io.validate import short

        if self.c3d is not None:
            ch = self.c3d.channels
            missing = [g for g in self.groups if g not in ch]
            extra = [g for g in ch if g not in self.groups]
            if missing or extra:
                why = (f"no channel for group(s) {', '.join(missing)}" if missing else
                       f"unknown group(s) {', '.join(extra)}; groups: {', '.join(self.groups)}")
                raise FileFormatError(f"{path}: field c3d.channels: {why}; got {short(ch)}")
            return
        for k, t in enumerate(self.trials):
            if isinstance(t, TrialEntry) and t.c3d:
                raise FileFormatError(f"{path}: field trials[{k}].c3d: trial {t.name!r} names a "
                                      "C3D file but there is no \"c3d\" section (channels per "
                                      f"group); got {t.c3d!r}")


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
    from carpus.models import load_model

    name = info.get("model", "monsabert2018")
    if not isinstance(name, str) or not name:
        raise FileFormatError(f"{folder / 'subject.json'}: model must be a built-in name or an .osim "
                              f"path; got {name!r}")
    if name.lower().endswith(".osim") or "/" in name or os.sep in name:
        path = Path(name) if Path(name).is_absolute() else folder / name
        if not path.is_file():
            raise FileFormatError(f"{folder / 'subject.json'}: model: no such file {path}")
        name = str(path)
    return load_model(name)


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


def _ma_columns(info: dict[str, Any], path: Path) -> dict[str, str]:
    """MTU → MuscleAnalysis column: the MTU's own name, or ``model_muscles``' entry."""
    given = info.get("model_muscles", {})
    unknown = sorted(set(given) - set(MONSABERT_SUBSTITUTES))
    if unknown:
        raise FileFormatError(f"{path}: model_muscles: unknown MTU(s) {', '.join(unknown)}; "
                              f"MTUs: {', '.join(MONSABERT_SUBSTITUTES)}")
    return {m: given.get(m, m) for m in MONSABERT_SUBSTITUTES}


def _muscle_analysis(ma_len: Path, ma_arm: Path, columns: dict[str, str], t: np.ndarray,
                     ang: np.ndarray, rate: float, name: str) -> MTUKinematics:
    """The MTUs' kinematics from a trial's MuscleAnalysis files, on the model grid ``t``.

    Columns are picked by ``columns`` (MTU → file column) and renamed to the MTUs; dr/dθ
    comes from a cubic fit of r against the recorded angle.
    """
    lt = read_table(ma_len)
    missing = [f"{m} ({c!r})" for m, c in columns.items() if c not in lt.labels[1:]]
    if missing:
        raise FileFormatError(
            f"{ma_len}: no column for MTU(s) {', '.join(missing)}; map them with subject.json's "
            f"model_muscles, e.g. {{\"{next(iter(columns))}\": \"<column>\"}}; columns: "
            f"{', '.join(lt.labels[1:])}")
    kin0 = read_muscle_analysis(ma_len, ma_arm, muscles=list(columns.values()))
    mtus = tuple(columns)
    sample_rate_of(kin0.time, f"{name} MuscleAnalysis")
    L, V, R = kin0.length, kin0.velocity, kin0.moment_arm
    if abs(1.0 / np.mean(np.diff(kin0.time)) - rate) > 1e-3 * rate or \
            kin0.time.size != t.size or not np.allclose(kin0.time, t, atol=1e-6):
        L = resample(kin0.time, kin0.length, t, what=f"{name} MuscleAnalysis", warn_rate=rate)
        R = resample(kin0.time, kin0.moment_arm, t, what=f"{name} MuscleAnalysis")
        V = np.gradient(L, t, axis=0)
    D = None
    if np.ptp(ang) > 1e-3:
        D = np.stack([np.polyval(np.polyder(np.polyfit(ang, R[:, i], 3)), ang)
                      for i in range(len(mtus))], axis=1)
    return MTUKinematics(time=t, muscles=mtus, length=L, velocity=V, moment_arm=R,
                         moment_arm_derivative=D, angle=ang)


def _to_grid(time: np.ndarray, x: np.ndarray, t: np.ndarray, rate: float, what: str
             ) -> np.ndarray:
    """A C3D channel on the model grid: anti-alias low-pass at 0.4 × ``rate`` (zero-phase,
    4th order [DEFAULT]) when the channel is faster, then linear interpolation."""
    fs = 1.0 / (time[1] - time[0])
    if fs > 1.25 * rate and x.shape[0] > 15:
        x = lowpass(x, fs, cutoff=0.4 * rate, order=4)
    return resample(time, x, t, what=what)


def _c3d_path(folder: Path, name: str, entry: dict[str, Any], subject_json: Path) -> Path:
    given = entry.get("c3d")
    p = Path(given) if given else Path(f"{name}.c3d")
    p = p if p.is_absolute() else folder / p
    if not p.is_file():
        raise CarpusError(f"{subject_json}: trial {name}: no such C3D file {p}")
    return p


def _mvc_peaks(folder: Path, sec: C3DSection, groups: tuple[str, ...],
               settings: BipolarSettings, subject_json: Path) -> np.ndarray:
    """Per-group maximum envelope over the MVC C3D files, ``(n_groups,)``."""
    from carpus.emg.c3d import read_c3d_analogs

    peak = np.zeros(len(groups))
    seen = np.zeros(len(groups), dtype=bool)
    for f in sec.mvc_trials:
        p = Path(f) if Path(f).is_absolute() else folder / f
        if not p.is_file():
            raise CarpusError(f"{subject_json}: c3d.mvc_trials: no such C3D file {p}")
        rec = read_c3d_analogs(p)
        for j, g in enumerate(groups):
            label = sec.channels[g]
            if label in rec.labels:
                env = bipolar_envelope(rec.channel(label, "EMG channel"), rec.rate, settings)
                peak[j] = max(peak[j], float(env.max()))
                seen[j] = True
    missing = [f"{g} ({sec.channels[g]!r})" for g, ok in zip(groups, seen, strict=True) if not ok]
    if missing:
        raise FileFormatError(f"{subject_json}: c3d.mvc_trials: no MVC file has the channel of "
                              f"group(s) {', '.join(missing)}")
    flat = [g for g, pk in zip(groups, peak, strict=True) if not pk > 0]
    if flat:
        raise FileFormatError(f"{subject_json}: c3d.mvc_trials: the MVC envelope of group(s) "
                              f"{', '.join(flat)} is zero")
    return peak


def load_subject(folder: str | Path, trials: Sequence[str] | None = None, *,
                 settings: ProcessingSettings | None = None) -> Subject:
    """Read and process a participant folder (see the module docstring).

    Normalisation uses the maximum over *all* trials of the participant (paper),
    even when only ``trials`` are returned; bipolar C3D trials are normalised among
    themselves (or by their MVC trials), CST trials among themselves.
    """
    folder = Path(folder)
    info = _info(folder)
    subject_json = folder / "subject.json"
    doc = SubjectFile.model_validate(info)
    doc.check_c3d(subject_json)
    sec = doc.c3d
    bip = sec.settings() if sec is not None else None
    s = settings or ProcessingSettings(rate=float(info.get("model_rate_hz", 100.0)))
    mapping = GroupMapping(groups=info["groups"])
    groups = mapping.group_names
    coord = str(info.get("coordinate", "flexion"))
    sign = float(info.get("torque_sign", 1.0))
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
        dis_path = folder / f"{name}_discharges.csv"
        exc_path = folder / f"{name}_excitation.sto"
        rec = None
        if sec is not None and (e.get("c3d") or not (dis_path.exists() or exc_path.exists())):
            from carpus.emg.c3d import read_c3d_analogs

            rec = read_c3d_analogs(_c3d_path(folder, name, e, subject_json))
        if rec is not None and sec.torque_channel is not None:
            t_tq = rec.time
            tq_values = rec.channel(sec.torque_channel, "torque channel") * sec.torque_scale
            span = f"{rec.path} torque"
        else:
            tq_path = folder / f"{name}_torque.sto"
            tq = read_table(tq_path)
            if "torque" not in tq.labels or "time" not in tq.labels:
                raise FileFormatError(f"{tq_path}: needs the columns 'time' and 'torque'")
            t_tq = tq.time
            check_time(t_tq, str(tq_path))
            tq_values = tq.column("torque")
            span = f"{name} torque"
        if t_tq.size < 2:
            raise FileFormatError(f"{span}: needs at least 2 samples; got {t_tq.size}")
        sample_rate_of(t_tq, span)
        n = int(np.floor((t_tq[-1] - t_tq[0]) * s.rate + 1e-6)) + 1
        t = t_tq[0] + np.arange(n) / s.rate
        grid[name] = t
        if rec is not None and sec.torque_channel is not None:
            torque = _to_grid(t_tq, tq_values * sign, t, s.rate, span)
        else:
            torque = resample(t_tq, tq_values * sign, t, what=span, warn_rate=s.rate)
        if rec is not None:
            emg = np.stack([rec.channel(sec.channels[g], "EMG channel") for g in groups], axis=1)
            check_memory(64.0 * emg.size, f"{subject_json}: trial {name}: {emg.shape[0]} EMG "
                         "samples")
            y = bipolar_envelope(emg, rec.rate, bip)
            env[name] = resample(rec.time, y, t, what=f"{rec.path} EMG")
            raw[name] = {"normalise": "bipolar"}
        elif dis_path.exists():
            d = read_discharges(dis_path)
            n_emg = int(e.get("emg_samples", round((t[-1] - t[0] + 1.0 / s.rate) * fs_emg)))
            # the CST, its envelope and the filter's work arrays (~ 8 copies of float64)
            check_memory(64.0 * n_emg * n_groups, f"{subject_json}: trial {name}: "
                         f"{n_emg} EMG samples")
            t0 = float(e.get("emg_t0", t[0]))
            t_emg = t0 + np.arange(n_emg) / fs_emg
            cst = np.stack([d.cst(g, fs_emg, n_emg, t0=t0) if g in d.groups else np.zeros(n_emg)
                            for g in groups], axis=1)  # a group without discharges is flat
            y = envelope(cst, fs_emg, s)
            env[name] = resample(t_emg, y, t, what=f"{name} EMG")
            raw[name] = {"normalise": "cst"}
        elif exc_path.exists():
            ex = read_table(exc_path)
            miss = [g for g in groups if g not in ex.labels]
            if miss:
                raise FileFormatError(f"{exc_path}: no column(s) {', '.join(miss)}")
            vals = np.stack([ex.column(g) for g in groups], axis=1)
            env[name] = resample(ex.time, vals, t, what=f"{name} excitation", warn_rate=s.rate)
            raw[name] = {"normalise": None}
        else:
            raise CarpusError(f"{folder}: trial {name} has neither {dis_path.name} nor "
                              f"{exc_path.name}" + ("" if sec is None else f" nor {name}.c3d"))
        if rec is not None and sec.angle_channel is not None:
            col = rec.channel(sec.angle_channel, "angle channel")
            a = np.deg2rad(col) if sec.angle_unit == "deg" else col
            far = np.flatnonzero(np.abs(a) > np.pi)
            if far.size:
                raise FileFormatError(f"{rec.path}: angle channel {sec.angle_channel!r} sample "
                                      f"{far[0]}: {col[far[0]]:.6g} {sec.angle_unit} is beyond "
                                      "±180 deg (check c3d.angle_unit)")
            raw[name]["angle"] = _to_grid(rec.time, a, t, s.rate, f"{rec.path} angle")
        else:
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
    peaks: dict[str, np.ndarray] = {}
    for kind in ("cst", "bipolar"):
        of_kind = {k: v for k, v in env.items() if raw[k]["normalise"] == kind}
        if kind == "bipolar" and sec is not None and sec.normalisation == "mvc":
            peaks[kind] = _mvc_peaks(folder, sec, groups, bip, subject_json)
        elif of_kind:
            peaks[kind] = normalisation_factors(of_kind, groups)
    peak = peaks.get("cst", peaks.get("bipolar", np.ones(len(groups))))
    model = None
    substitutes: dict[str, str] = {}
    out = []
    for name in names:
        if trials is not None and name not in trials and name.removeprefix("trial") not in trials:
            continue
        t = grid[name]
        kind = raw[name]["normalise"]
        e = env[name] / peaks[kind] if kind is not None else env[name]
        flat = tuple(g for g, m in zip(groups, e.max(axis=0), strict=True) if not m > 0)
        if flat:
            what = "EMG envelope" if kind == "bipolar" else "cumulative spike train" \
                if kind == "cst" else "excitation"
            warnings.warn(f"trial {name}: no activity in group(s) {', '.join(flat)} (flat "
                          f"{what}); exclude this trial", FlatExcitationWarning, stacklevel=2)
        if raw[name]["ma"] is not None:
            kin = _muscle_analysis(*raw[name]["ma"], _ma_columns(info, subject_json), t,
                                   raw[name]["angle"], s.rate, name)
        else:
            if model is None:
                model = _subject_model(info, folder)
                substitutes = _model_muscles(info, subject_json, model)
            kin = kinematics_from_model(model, t, raw[name]["angle"], coordinate=coord,
                                        fixed=info.get("posture_rad"), substitutes=substitutes,
                                        reference_length=reference_lengths())
        out.append(Trial(name=name, time=t, groups=groups, excitation=np.clip(e, 0.0, 1.0),
                         kinematics=kin, torque=raw[name]["torque"], flat_groups=flat))
    return Subject(name=str(info.get("participant", folder.name)), trials=tuple(out),
                   mapping=mapping, normalisation=peak, info=info)
