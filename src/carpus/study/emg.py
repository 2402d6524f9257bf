"""The ``emg`` study workflow: the EMG-driven wrist torque model run open loop per sample.

Each sample perturbs the base :class:`~carpus.emg.forward.SubjectParameters` (paths,
settings and outputs: :mod:`carpus.study.workflows`) and runs the open-loop model of
:func:`carpus.emg.forward.forward` (CEINMS activation → Hill MTU, elastic or rigid
tendon → torque; no calibration) on the chosen trials of one participant; the outputs
score the predicted against the measured torque as
:meth:`carpus.emg.calibration.EMGDrivenModel.evaluate` does
(:func:`carpus.emg.evaluation.evaluate_trial`).

Evaluation of a chunk (one vectorised batch)
--------------------------------------------
The six MTUs are independent until their moments are summed, so a chunk is computed
per *distinct MTU parameter set*, not per sample:

1. every sample's :class:`SubjectParameters` is built (the package's own checks;
   an invalid combination gives status 1);
2. the distinct sets ``(C1, C2, A, d, l_opt, l_ts, φ0, v_max, γ, d_m)`` of each MTU
   are collected: an MTU that the study does not vary is computed once per chunk;
3. each distinct set's activation (:class:`~carpus.activation.CEINMSActivation`, per
   trial, as ``forward`` does) and its force at unit strength on every frame of every
   trial, blocks of sets in one compiled :func:`~carpus.emg.forward.muscle_forces`
   call (EET or rigid tendon);
4. ``τ = Σ_i r_i (s_i F_max,i / F_max,i^base) F_i^unit`` per sample: ``F_max`` and
   the strength ``s`` only scale the MTU force (the equilibrium fibre length does not
   depend on ``s F_max``, as the calibration's exact strength Jacobian uses), so
   ``f_max.*`` and ``strength.*`` cost no muscle solve;
5. the scores of :func:`~carpus.emg.evaluation.evaluate_trial`, vectorised over the
   samples (the cycles of the measured torque are found once).

Memoisation
-----------
The participant (processed trials, MTU kinematics, measured-torque cycles) and the
base parameters are loaded once per process by :func:`functools.lru_cache` (the
participant, then the trial selection with the parameters) keyed by the settings and
by the (name, modification time, size) of every file of the subject folder and of the
parameters file, so an edited file is read again; the cached records hold read-only
arrays and frozen parameters only.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from carpus._readonly import frozen
from carpus.errors import CarpusError

__all__ = [
    "METRICS",
    "PER_MTU",
    "SETTINGS",
    "SHARED",
    "WORKFLOW",
    "EMGWorkflow",
    "base",
    "evaluate",
    "listed_trials",
    "output_names",
    "parameter_paths",
    "perturbed",
    "settings",
    "trial_names",
]

FloatArray = NDArray[np.float64]

#: Settings and their defaults (see :mod:`carpus.study.workflows`).
SETTINGS: Mapping[str, Any] = {"subject": "synthetic", "trials": "all", "tendon": "elastic",
                               "params": "auto"}
#: Per-MTU path group → field of SubjectParameters (or of its MuscleTendonParameters).
PER_MTU: Mapping[str, str] = {
    "f_max": "max_isometric_force", "l_opt": "optimal_fiber_length",
    "l_ts": "tendon_slack_length", "pennation": "pennation_angle",
    "v_max": "max_contraction_velocity", "strength": "strength", "gamma": "gamma",
    "damping": "damping", "c1": "c1", "c2": "c2", "shape": "shape"}
#: Shared paths → SubjectParameters field.
SHARED: Mapping[str, str] = {"activation.delay": "delay"}
#: Scores per trial (``<metric>.<trial>``) and over the trials (``<metric>``).
METRICS = ("r", "rmse_Nm", "r_cycles", "rmse_cycles_Nm", "peak_torque_Nm")
_KEY = ("c1", "c2", "shape", "delay", "optimal_fiber_length", "tendon_slack_length",
        "pennation_angle", "max_contraction_velocity", "gamma", "damping")
_BLOCK = 1 << 18  # frames x MTU sets per compiled muscle call (bounds its temporaries)


# ----------------------------------------------------------------------------- settings
def settings(definition: Any, source: str = "study") -> dict[str, Any]:
    """The checked settings with defaults filled in; ``trials`` becomes a tuple or None."""
    extra = sorted(set(definition.settings) - set(SETTINGS))
    if extra:
        raise CarpusError(f"{source}: [settings]: unknown key(s) {', '.join(extra)} for workflow "
                          f"'emg'; available: {', '.join(sorted(SETTINGS))}")
    s = {**SETTINGS, **dict(definition.settings)}
    for key in ("subject", "params"):
        if not isinstance(s[key], str) or not s[key].strip():
            raise CarpusError(f"{source}: [settings] {key} must be a non-empty string; "
                              f"got {s[key]!r}")
    if s["tendon"] not in ("elastic", "rigid"):
        raise CarpusError(f"{source}: [settings] tendon must be 'elastic' or 'rigid'; got "
                          f"{s['tendon']!r}")
    trials = s["trials"]
    if trials == "all":
        s["trials"] = None
    else:
        if (not isinstance(trials, list) or not trials
                or not all(isinstance(t, str | int) and not isinstance(t, bool) for t in trials)):
            raise CarpusError(f"{source}: [settings] trials must be \"all\" or a non-empty list of "
                              f"trial names, e.g. [\"trial3\", \"trial4\"]; got {trials!r}")
        names = tuple(str(t) for t in trials)
        if len(set(names)) != len(names):
            raise CarpusError(f"{source}: [settings] trials lists a trial twice: {list(names)}")
        s["trials"] = names
    return s


# ----------------------------------------------------------------------------- base data
@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class _TrialData:
    """One evaluated trial, prepared once: rows ``start:stop`` of the stacked frames."""

    name: str
    start: int
    stop: int
    time: FloatArray
    sample_rate: float
    excitation: FloatArray            # (n_t, n_mus) through the mapping
    measured: FloatArray              # (n_t,) N m
    cycles: tuple[tuple[int, int], ...]
    measured_mean: FloatArray | None  # (101,) cycle mean of the measured torque


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Base:
    """The participant and base parameters of an emg study (read-only, memoised)."""

    subject: str
    parameters: Any                   # SubjectParameters
    mapping: Any                      # GroupMapping
    trials: tuple[_TrialData, ...]
    length: FloatArray                # (n_frames, n_mus) m, every trial stacked
    velocity: FloatArray              # (n_frames, n_mus) m/s
    moment_arm: FloatArray            # (n_frames, n_mus) m

    @property
    def names(self) -> tuple[str, ...]:
        """MTU names (of the base parameters)."""
        return tuple(self.parameters.names)


def _stamp(path: str) -> tuple[Any, ...]:
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return (path, None, None)
    return (path, st.st_mtime_ns, st.st_size)


def _folder_stamp(folder: str) -> tuple[Any, ...]:
    """(name, mtime, size) of the folder's files, so an edited participant is reloaded."""
    if folder == "synthetic":
        return ()
    try:
        with os.scandir(folder) as it:
            return tuple(sorted(_stamp(e.path) for e in it if e.is_file()))
    except OSError:
        return ()


def base(definition: Any) -> Base:
    """The memoised :class:`Base` of the definition's settings (see the module docstring)."""
    s = settings(definition)
    params = s["params"]
    return _load(s["subject"], s["trials"], params,
                 _folder_stamp(s["subject"]),
                 _stamp(params) if params not in ("auto", "default") else ())


@functools.lru_cache(maxsize=2)
def _subject(subject: str, subject_stamp: tuple[Any, ...]) -> tuple[Any, Any]:
    """(Subject, ground truth or None): the synthetic participant or a folder's."""
    from carpus.emg.mapping import GroupMapping
    from carpus.emg.subject import Subject, load_subject
    from carpus.emg.synthetic import SyntheticSettings, synthetic_subject

    if subject == "synthetic":  # `carpus emg synth` defaults: 6 trials, 4 cycles, seed 7
        syn = synthetic_subject(SyntheticSettings())
        sub = Subject(name="synthetic", trials=syn.trials, mapping=GroupMapping(),
                      normalisation=np.ones(len(GroupMapping().group_names)), info={})
        return sub, syn.truth
    if not Path(subject).is_dir():
        raise CarpusError(f"[settings] subject: {subject!r} is neither \"synthetic\" nor a "
                          "participant folder (see `carpus emg synth`)")
    return load_subject(subject), None


@functools.lru_cache(maxsize=8)
def _load(subject: str, trials: tuple[str, ...] | None, params: str,
          subject_stamp: tuple[Any, ...], params_stamp: tuple[Any, ...]) -> Base:
    from carpus.emg.evaluation import cycle_average, extract_cycles

    sub, truth = _subject(subject, subject_stamp)
    p = truth if params == "auto" and truth is not None else \
        _parameters(params, subject == "synthetic", params_stamp)
    if trials is None:
        chosen = [t for t in sub.trials if not t.flat_groups]
        if not chosen:
            raise CarpusError(f"[settings] subject {subject!r}: every trial has a group without "
                              "activity; name the trials to evaluate with [settings] trials")
    else:
        chosen = [sub.trial(t) for t in trials]
        if len({t.name for t in chosen}) != len(chosen):
            raise CarpusError(f"[settings] trials names a trial twice: {list(trials)}")
    names = tuple(p.names)
    rows, kins, start = [], [], 0
    for tr in chosen:
        if tr.torque is None:
            raise CarpusError(f"trial {tr.name}: no measured torque to score against")
        kin = tr.kinematics.select(names)
        exc = tr.muscle_excitation(sub.mapping, names)
        cycles = tuple(extract_cycles(tr.torque))
        mm = frozen(cycle_average(tr.time, tr.torque, cycles)[1]) if cycles else None
        n = tr.time.size
        rows.append(_TrialData(name=tr.name, start=start, stop=start + n, time=frozen(tr.time),
                               sample_rate=tr.sample_rate, excitation=frozen(exc),
                               measured=frozen(tr.torque), cycles=cycles, measured_mean=mm))
        kins.append(kin)
        start += n
    return Base(subject=sub.name, parameters=p, mapping=sub.mapping, trials=tuple(rows),
                length=frozen(np.concatenate([k.length for k in kins])),
                velocity=frozen(np.concatenate([k.velocity for k in kins])),
                moment_arm=frozen(np.concatenate([k.moment_arm for k in kins])))


# ----------------------------------------------------------------------------- paths, outputs
def _base_parameters(s: Mapping[str, Any]) -> Any:
    """The base :class:`SubjectParameters` of the settings ``s`` (no participant data)."""
    params = s["params"]
    return _parameters(params, s["subject"] == "synthetic",
                       _stamp(params) if params not in ("auto", "default") else ())


@functools.lru_cache(maxsize=8)
def _parameters(params: str, synthetic: bool, params_stamp: tuple[Any, ...]) -> Any:
    from carpus.emg.forward import default_parameters, load_parameters

    if params == "auto":
        if synthetic:
            from carpus.emg.synthetic import ground_truth

            return ground_truth()
        return default_parameters()
    if params == "default":
        return default_parameters()
    return load_parameters(params)


def listed_trials(subject: str) -> tuple[str, ...]:
    """The trial names of a participant, from its metadata only: ``subject.json``'s
    ``trials`` (checked against its schema), or the synthetic participant's
    ``trial1`` .. ``trial<n_trials>``; no recording is read."""
    if subject == "synthetic":
        from carpus.emg.synthetic import SyntheticSettings

        return tuple(f"trial{k + 1}" for k in range(SyntheticSettings().n_trials))
    return _listed(subject, _stamp(str(Path(subject) / "subject.json")))


@functools.lru_cache(maxsize=4)
def _listed(subject: str, json_stamp: tuple[Any, ...]) -> tuple[str, ...]:
    from carpus.emg.subject import SubjectFile
    from carpus.io.validate import load_json, validated

    folder = Path(subject)
    if not folder.is_dir():
        raise CarpusError(f"[settings] subject: {subject!r} is neither \"synthetic\" nor a "
                          "participant folder (see `carpus emg synth`)")
    path = folder / "subject.json"
    if not path.is_file():
        raise CarpusError(f"{folder}: no subject.json (write one with `carpus emg synth`)")
    info = load_json(path, "subject.json")
    validated(SubjectFile, info, path)
    return tuple(t["name"] if isinstance(t, dict) else str(t) for t in info["trials"])


def trial_names(definition: Any) -> tuple[str, ...]:
    """The trials that name output columns, without the data: ``[settings] trials``
    (``"4"`` read as ``trial4`` as the participant readers do), or with ``"all"`` every
    trial the participant lists. A listed trial that ``"all"`` leaves out of the
    evaluation (a group without activity) keeps its columns, NaN."""
    s = settings(definition)
    names = listed_trials(s["subject"])
    if s["trials"] is None:
        return names
    out = []
    for t in s["trials"]:
        name = t if t in names else f"trial{t}" if f"trial{t}" in names else None
        if name is None:
            raise CarpusError(f"unknown trial {t!r}; available: {', '.join(names)}")
        out.append(name)
    if len(set(out)) != len(out):
        raise CarpusError(f"[settings] trials names a trial twice: {list(s['trials'])}")
    return tuple(out)


def parameter_paths(definition: Any) -> tuple[str, ...]:
    """``<group>.<MTU>`` for every group of :data:`PER_MTU` and base MTU, then the shared
    ones (the MTUs of the base parameters; no participant data is read)."""
    names = tuple(_base_parameters(settings(definition)).names)
    return tuple(f"{g}.{m}" for g in PER_MTU for m in names) + tuple(SHARED)


def output_names(definition: Any) -> tuple[str, ...]:
    """Each metric over the trials, then per trial (:func:`trial_names`); then
    ``unconverged_frames``. Computed from the settings and the participant's metadata
    only: no recording is loaded."""
    trials = trial_names(definition)
    out: list[str] = []
    for k in METRICS:
        out += [k] + [f"{k}.{t}" for t in trials]
    return tuple(out + ["unconverged_frames"])


def perturbed(parameters: Any, assignments: Iterable[tuple[str, float]]) -> Any:
    """``parameters`` with the path values applied (SubjectParameters checks them).

    Raises
    ------
    CarpusError
        A non-finite value, or one the parameters refuse (``l_opt <= 0``,
        ``|C1| >= 1``, ``A`` outside (-3, 0), ``γ`` outside [0, 1), ...).
    """
    names = tuple(parameters.names)
    changes: dict[str, Any] = {}
    for path, v in assignments:
        v = float(v)
        if not math.isfinite(v):
            raise CarpusError(f"{path} must be finite; got {v!r}")
        if path in SHARED:
            changes[SHARED[path]] = v
            continue
        group, mtu = path.split(".", 1)
        field = PER_MTU[group]
        if field not in changes:
            own = getattr(parameters, field) if field in ("c1", "c2", "shape") else \
                getattr(parameters.muscles, field)
            changes[field] = np.array(own, dtype=np.float64)
        changes[field][names.index(mtu)] = v
    return parameters.replace(**changes) if changes else parameters


# ----------------------------------------------------------------------------- evaluation
def _set_arrays(p: Any) -> FloatArray:
    """(n_mus, len(_KEY)) the activation and muscle parameters that fix the unit force."""
    m = p.muscles
    cols = [p.c1, p.c2, p.shape, np.full(m.n_muscles, float(p.delay))]
    cols += [getattr(m, f) for f in _KEY[4:]]
    return np.column_stack(cols)


def _unit_forces(b: Base, mtu: NDArray[np.int64], sets: FloatArray, tendon: str
                 ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Forces at unit strength and base F_max of the distinct sets (n_frames, K), their
    unconverged MTU-frame counts (K,) and whether each could be computed (K,)."""
    from carpus.activation import CEINMSActivation, ExponentialNonlinearity
    from carpus.emg.forward import muscle_forces
    from carpus.muscles import MuscleTendonParameters

    k_sets = len(mtu)
    n_f = b.length.shape[0]
    act = np.empty((n_f, k_sets))
    ok = np.ones(k_sets, dtype=bool)
    a_keys, a_inv = np.unique(np.column_stack([mtu, sets[:, :4]]), axis=0, return_inverse=True)
    a_inv = np.asarray(a_inv).ravel()
    for j, (i, c1, c2, shape, delay) in enumerate(a_keys):
        cols = np.flatnonzero(a_inv == j)
        try:
            law = CEINMSActivation(c1=float(c1), c2=float(c2), delay=float(delay),
                                   nonlinearity=ExponentialNonlinearity(shape=float(shape)))
            for tr in b.trials:
                a = law.compute(tr.excitation[:, int(i)], tr.sample_rate).activation
                act[tr.start:tr.stop, cols] = np.clip(a, 0.0, 1.0)[:, None]
        except CarpusError:
            ok[cols] = False
            act[:, cols] = 0.0
    bm = b.parameters.muscles
    force = np.full((n_f, k_sets), np.nan)
    unconverged = np.full(k_sets, np.nan)

    def solve(cols: NDArray[np.int64]) -> None:
        m = mtu[cols]
        s = sets[cols]
        mtp = MuscleTendonParameters(
            max_isometric_force=bm.max_isometric_force[m], optimal_fiber_length=s[:, 4],
            tendon_slack_length=s[:, 5], pennation_angle=s[:, 6],
            max_contraction_velocity=s[:, 7], strength=1.0, gamma=s[:, 8], damping=s[:, 9],
            curves=tuple(bm.curves[i] for i in m), names=tuple(bm.names[i] for i in m))
        st = muscle_forces(mtp, b.length[:, m], b.velocity[:, m], act[:, cols], tendon)
        force[:, cols] = st.tendon_force
        unconverged[cols] = np.count_nonzero(~np.asarray(st.converged), axis=0)

    width = max(1, _BLOCK // max(n_f, 1))
    live = np.flatnonzero(ok)
    for a in range(0, live.size, width):
        cols = live[a:a + width]
        try:
            solve(cols)
        except CarpusError:  # find the bad set(s); the others of the block still count
            for c in cols:
                try:
                    solve(np.array([c]))
                except CarpusError:
                    ok[c] = False
    ok &= np.all(np.isfinite(force), axis=0)
    return force, unconverged, ok


def _pearson(x: FloatArray, y: FloatArray) -> FloatArray:
    """:func:`carpus.emg.evaluation.pearson_r` of ``x`` (n,) with each column of ``y`` (n, m)."""
    xc = x - x.mean()
    yc = y - y.mean(axis=0)
    den = np.sqrt((xc @ xc) * np.einsum("ij,ij->j", yc, yc))
    num = xc @ yc
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def _rmse(x: FloatArray, y: FloatArray) -> FloatArray:
    d = y - x[:, None]
    return np.sqrt(np.mean(d * d, axis=0))


def _scores(tr: _TrialData, tau: FloatArray) -> dict[str, FloatArray]:
    """:func:`~carpus.emg.evaluation.evaluate_trial` of every column of ``tau`` (n_t, m)."""
    from carpus.emg.evaluation import cycle_average

    m = tau.shape[1]
    out = {"r": _pearson(tr.measured, tau), "rmse_Nm": _rmse(tr.measured, tau),
           "peak_torque_Nm": np.abs(tau).max(axis=0)}
    if tr.cycles:
        em = cycle_average(tr.time, tau, tr.cycles)[1]
        out["r_cycles"] = _pearson(tr.measured_mean, em)
        out["rmse_cycles_Nm"] = _rmse(tr.measured_mean, em)
    else:
        out["r_cycles"] = out["rmse_cycles_Nm"] = np.full(m, np.nan)
    return out


def _fill(out: dict[str, FloatArray], b: Base, rows: NDArray[np.int64], tau: FloatArray,
          unconverged: FloatArray) -> None:
    """Write the scores of the torques ``tau`` (n_frames, len(rows)) into ``out[...][rows]``."""
    per = [_scores(tr, tau[tr.start:tr.stop]) for tr in b.trials]
    for tr, sc in zip(b.trials, per, strict=True):
        for k in METRICS:
            out[f"{k}.{tr.name}"][rows] = sc[k]
    with_cycles = [sc for tr, sc in zip(b.trials, per, strict=True) if tr.cycles]
    for k in ("r", "rmse_Nm"):
        out[k][rows] = np.mean([sc[k] for sc in per], axis=0)
    for k in ("r_cycles", "rmse_cycles_Nm"):
        if with_cycles:
            out[k][rows] = np.mean([sc[k] for sc in with_cycles], axis=0)
    out["peak_torque_Nm"][rows] = np.max([sc["peak_torque_Nm"] for sc in per], axis=0)
    out["unconverged_frames"][rows] = unconverged


def evaluate(definition: Any, values: FloatArray, threads: int = 1) -> dict[str, FloatArray]:
    """Outputs of the samples ``values`` (n, d) in one batch; ``status`` 0 ok, 1 failed.

    ``threads`` is not used here: :func:`carpus.study.workflows.evaluate_chunk` sets the
    numba threads of the compiled muscle solve.
    """
    s = settings(definition)
    b = base(definition)
    n = values.shape[0]
    paths = definition.parameter_paths
    n_mus = len(b.names)
    status = np.zeros(n, np.int64)
    arrays = np.zeros((n, n_mus, len(_KEY)))
    scale = np.zeros((n, n_mus))
    f_base = np.asarray(b.parameters.muscles.max_isometric_force)
    for j, row in enumerate(values):
        try:
            p = perturbed(b.parameters, zip(paths, row, strict=True))
        except CarpusError:
            status[j] = 1
            continue
        arrays[j] = _set_arrays(p)
        scale[j] = (np.asarray(p.muscles.strength) * np.asarray(p.muscles.max_isometric_force)
                    / f_base)
    good = np.flatnonzero(status == 0)
    # distinct parameter sets per MTU over the valid samples
    mtu_of, sets, index = [], [], np.zeros((good.size, n_mus), np.int64)
    offset = 0
    for i in range(n_mus):
        uniq, inv = np.unique(arrays[good, i, :], axis=0, return_inverse=True)
        mtu_of.append(np.full(len(uniq), i))
        sets.append(uniq)
        index[:, i] = offset + np.asarray(inv).ravel()
        offset += len(uniq)
    out = {k: np.full(n, np.nan) for k in output_names(definition)}
    if good.size:
        force, unconv, ok = _unit_forces(b, np.concatenate(mtu_of), np.concatenate(sets),
                                         s["tendon"])
        tau = np.zeros((b.length.shape[0], good.size))
        for i in range(n_mus):
            tau += b.moment_arm[:, [i]] * (force[:, index[:, i]] * scale[good, i])
        fine = np.all(ok[index], axis=1) & np.all(np.isfinite(tau), axis=0)
        status[good[~fine]] = 1
        if fine.any():
            _fill(out, b, good[fine], tau[:, fine], unconv[index[fine]].sum(axis=1))
    out["status"] = status
    return out


# ----------------------------------------------------------------------------- the workflow
#: Bytes per sample and stacked frame of a chunk (measured 1.5 kB; x1.3).
FRAME_BYTES = 2.0e3


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class EMGWorkflow:
    """The open-loop EMG-driven torque model as a study workflow
    (:class:`~carpus.study.protocol.Workflow`); status 0 ok, 1 failed."""

    name: str = "emg"

    def settings(self, definition: Any, source: str = "study") -> dict[str, Any]:
        return settings(definition, source)

    def parameter_paths(self, definition: Any) -> tuple[str, ...]:
        return parameter_paths(definition)

    def output_names(self, definition: Any) -> tuple[str, ...]:
        return output_names(definition)

    def check(self, definition: Any, settings: Mapping[str, Any], source: str) -> None:
        if definition.model or definition.model_options:
            raise CarpusError(f"{source}: [model] is not used by the emg workflow: the MTU "
                              "kinematics come from the participant ([settings] subject; its "
                              "subject.json names the model)")

    def check_sample(self, definition: Any, assignments: tuple[tuple[str, float], ...]) -> None:
        perturbed(base(definition).parameters, assignments)

    def evaluate_chunk(self, definition: Any, values: FloatArray,
                       threads: int) -> dict[str, FloatArray]:
        return evaluate(definition, values, threads)

    def sample_bytes(self, definition: Any) -> float:
        return FRAME_BYTES * base(definition).length.shape[0]


#: The registered instance.
WORKFLOW = EMGWorkflow()
