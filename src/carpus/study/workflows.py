"""The workflows a study can run, one vectorised batch (chunk) of samples at a time.

Each workflow knows its valid parameter paths, its outputs (scalar summaries per
sample) and evaluates a ``(n, d)`` block of parameter values in one batched call.
Every evaluation returns ``status`` (0: ok; see each workflow) with the outputs;
outputs of a failed sample are NaN, so one bad sample never loses a chunk.

Parameter paths (values in SI units and radians, as in the compiled model)
--------------------------------------------------------------------------
``tremor`` (Yao 2012 on the forward-dynamics core, :func:`carpus.models.yao2012_tremor.simulate_yao2012`):

* ``tremor.<field>``: any field of :class:`carpus.models.yao2012.Yao2012Parameters`
  (``tremor.B_FE``, ``tremor.Fmax_FCU``, ``tremor.tau_act``, ``tremor.k2_FE``, ...).

``static-opt`` (Monsabert 2018, :func:`carpus.optimization.static_optimization`):

* ``pcsa.<muscle>``: PCSA (m^2); F_max = sigma_max PCSA follows (as
  :func:`carpus.models.variants.with_pcsa`), and so does the stress objective.
* ``moment_arm_scale.<muscle>``: factor on the muscle's moment arms in the moment
  balance (unit-free, 1 = model). The JRF lines of action are left unscaled.
* ``cylinder_origin.x|y|z``: origin of the Table-7 wrap-cylinder frame (m, ulna
  frame; builder option ``cylinder_origin``, default the lateral epicondyle
  (0, 0.2744, -0.034)); the model is rebuilt.
* ``passive.<k|m_max|theta_max|zeta>_<flexion|extension|ulnar|radial>``: the
  exponential branch of the Monsabert passive moment (carpus signs: ulnar = the
  positive branch of ``deviation``).
* ``model.sigma_max``: maximal muscle stress (N/m^2), F_max = sigma_max PCSA.
* ``dataset.pcsa``: a ``choice`` of ``"paper"`` or CSV files (``muscle,pcsa_cm2``).
* ``dataset.moment_arms``: a ``choice`` of ``"geometry"``, ``"regression"`` (the
  unverified Lemay & Crago placeholder) or CSV files
  (:func:`carpus.io.validate.read_moment_arm_csv`); regressions keep the
  geometric JRF lines of action, as ``carpus compare-datasets`` does.

``emg`` (open-loop EMG-driven torque, :func:`carpus.emg.forward.forward`, no
calibration; ``<MTU>`` = the MTUs of the base parameters, by default ECRL, ECRB, ECU,
FCR, FCU, FDSR), absolute values of the fields of
:class:`~carpus.emg.forward.SubjectParameters`:

* ``f_max.<MTU>``: maximal isometric force F_max (N).
* ``l_opt.<MTU>``: optimal fibre length (m).
* ``l_ts.<MTU>``: tendon slack length (m).
* ``pennation.<MTU>``: pennation angle at optimal length φ0 (rad).
* ``v_max.<MTU>``: maximal contraction velocity (l_opt/s).
* ``strength.<MTU>``: CEINMS strength coefficient s (1, multiplies F_max;
  calibration shares it per group, a study varies each MTU's).
* ``gamma.<MTU>``: activation-dependent optimal-length shift γ (1, in [0, 1)).
* ``damping.<MTU>``: fibre damping d_m (1, >= 0).
* ``c1.<MTU>``, ``c2.<MTU>``: recursive-filter coefficients C1, C2 (|C| < 1).
* ``shape.<MTU>``: activation nonlinearity shape factor A (in (-3, 0)).
* ``activation.delay``: electromechanical delay d shared by the MTUs (s, >= 0).

Settings
--------
``tremor``: ``duration`` (s, 5), ``output_step`` (s, 0.002), ``rtol``/``atol``
(1e-6), ``moment_arms`` ("constant"), ``start`` (s, 0.5, analysis start),
``band`` ([2, 15] Hz). Stimulation: :meth:`StimulationProtocol.yao2012`.

``static-opt``: ``posture`` ("palm-down"), ``amplitude_deg`` (70), ``rate`` (Hz,
20: 21 frames of the 1-s sine task; [DEFAULT] coarser than the CLI's 100 Hz to
keep 10^4-10^6 samples affordable), ``jrf`` (true), ``tolerance`` (1e-8, QP),
``batch`` ("samples": every frame of every sample of a chunk in one
:class:`~carpus.optimization.qp.QPBatch` solve; "loop": one solve per sample).

``emg``:

* ``subject`` ("synthetic"): ``"synthetic"`` is the participant of ``carpus emg
  synth`` with its defaults (6 trials of 4 cycles, seed 7,
  :func:`carpus.emg.synthetic.synthetic_subject`); any other string is a participant
  folder read by :func:`carpus.emg.subject.load_subject` (relative to the working
  directory).
* ``trials`` ("all"): a list of trial names (``"trial4"`` or ``"4"``); "all" is every
  trial with activity in every excitation group (as ``carpus emg predict``).
* ``tendon`` ("elastic"): "elastic" (EET) or "rigid".
* ``params`` ("auto"): the base parameters: a JSON file written by ``carpus emg
  calibrate`` (:meth:`~carpus.emg.calibration.EMGDrivenModel.save`, read with
  :func:`~carpus.emg.forward.load_parameters`), "default"
  (:func:`~carpus.emg.forward.default_parameters`), or "auto": the synthetic
  subject's ground truth (:func:`~carpus.emg.synthetic.ground_truth`) for
  ``subject = "synthetic"``, else "default".

The emg workflow takes no ``[model]``: the MTU kinematics come from the subject.

Outputs
-------
``tremor``: ``<metric>.<coordinate>`` for ``dominant_frequency_hz``, ``rms_deg``,
``peak_to_peak_deg``, ``rms_acc_g``, ``range_deg``; status 0 ok, 1 diverged.

``static-opt``: ``peak_force_N.<muscle>``, ``alpha_range_deg``, ``beta_range_deg``,
``infeasible_frames``; status 0 ok, 1 some frames infeasible, 2 none solved.

``emg``, per trial ``<metric>.<trial>`` and over the evaluated trials ``<metric>``:
``r`` and ``rmse_Nm`` (Pearson R and RMSE of the predicted against the measured
torque time series; over trials: their mean), ``r_cycles`` and ``rmse_cycles_Nm``
(the same between the cycle means, the paper's measures and
:meth:`EMGDrivenModel.score <carpus.emg.calibration.EMGDrivenModel.score>`; NaN for a
trial without cycles; over trials: the mean over trials with cycles),
``peak_torque_Nm`` (largest |predicted torque|; over trials: the largest), and
``unconverged_frames`` (MTU-frames over all trials that the muscle model flags:
no EET equilibrium, so the rigid-tendon fallback, or a slack rigid MTU). R is NaN
for a constant prediction. Status 0 ok, 1 failed (invalid parameter combination or
non-finite torque; outputs NaN). Implementation: :mod:`carpus.study.emg`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError, unknown

__all__ = ["parameter_paths", "output_names", "check_definition", "evaluate", "evaluate_chunk"]

FloatArray = NDArray[np.float64]

_TREMOR_SETTINGS = {"duration": 5.0, "output_step": 0.002, "rtol": 1e-6, "atol": 1e-6,
                    "moment_arms": "constant", "start": 0.5, "band": [2.0, 15.0]}
_STATIC_SETTINGS = {"posture": "palm-down", "amplitude_deg": 70.0, "rate": 20.0, "jrf": True,
                    "tolerance": 1e-8, "batch": "samples"}
_TREMOR_METRICS = ("dominant_frequency_hz", "rms_deg", "peak_to_peak_deg", "rms_acc_g", "range_deg")
_PASSIVE = {"flexion": ("flexion", "positive"), "extension": ("flexion", "negative"),
            "ulnar": ("deviation", "positive"), "radial": ("deviation", "negative")}
_BRANCH_FIELDS = ("k", "m_max", "theta_max", "zeta")


def _settings(definition: Any, source: str = "study") -> dict[str, Any]:
    if definition.workflow == "emg":
        from carpus.study import emg

        return emg.settings(definition, source)
    defaults = _TREMOR_SETTINGS if definition.workflow == "tremor" else _STATIC_SETTINGS
    extra = sorted(set(definition.settings) - set(defaults))
    if extra:
        raise CarpusError(f"{source}: [settings]: unknown key(s) {', '.join(extra)} for workflow "
                          f"{definition.workflow!r}; available: {', '.join(sorted(defaults))}")
    return {**defaults, **dict(definition.settings)}


def _stamp(name: str) -> tuple[str, int | None, int | None]:
    """``name`` with its file's modification time and size, so edited files miss the caches."""
    import os

    try:
        st = os.stat(name)
    except (OSError, ValueError, TypeError):
        return (name, None, None)
    return (name, st.st_mtime_ns, st.st_size)


def _base_model(name: str, options: tuple[tuple[str, Any], ...]) -> Any:
    return _base_model_cached(name, options, _stamp(name))


@functools.lru_cache(maxsize=8)
def _base_model_cached(name: str, options: tuple[tuple[str, Any], ...], stamp: tuple[Any, ...]) -> Any:
    from carpus.models import load_model

    try:
        return load_model(name, **{k: tuple(v) if isinstance(v, list) else v for k, v in options})
    except TypeError as exc:
        raise CarpusError(f"model {name!r}: bad option: {exc}") from None


def _options(definition: Any) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                        for k, v in definition.model_options.items()))


def parameter_paths(definition: Any) -> tuple[str, ...]:
    """Every valid parameter path of the definition's workflow and base model."""
    if definition.workflow == "emg":
        from carpus.study import emg

        return emg.parameter_paths(definition)
    if definition.workflow == "tremor":
        from carpus.models.yao2012 import parameter_names

        return tuple(f"tremor.{n}" for n in parameter_names())
    model = _base_model(definition.model, _options(definition))
    paths = [f"pcsa.{m}" for m in model.muscle_names]
    paths += [f"moment_arm_scale.{m}" for m in model.muscle_names]
    paths += [f"cylinder_origin.{a}" for a in "xyz"]
    paths += [f"passive.{f}_{d}" for f in _BRANCH_FIELDS for d in _PASSIVE]
    paths += ["model.sigma_max", "dataset.pcsa", "dataset.moment_arms"]
    return tuple(paths)


def output_names(definition: Any) -> tuple[str, ...]:
    """Outputs of the workflow (all of them, before ``[outputs] names`` selects some)."""
    if definition.workflow == "emg":
        from carpus.study import emg

        return emg.output_names(definition)
    if definition.workflow == "tremor":
        from carpus.models.yao2012 import COORDINATES

        return tuple(f"{k}.{c}" for k in _TREMOR_METRICS for c in COORDINATES)
    model = _base_model(definition.model, _options(definition))
    return tuple([f"peak_force_N.{m}" for m in model.muscle_names]
                 + ["alpha_range_deg", "beta_range_deg", "infeasible_frames"])


def check_definition(definition: Any, source: str = "study") -> None:
    """Check paths, settings, outputs and that every parameter's support is valid.

    Each parameter is applied alone at both ends of its support (quantiles 1e-12 and
    1 - 1e-12 for unbounded tails) to the base model, so a distribution that can draw
    an invalid value (a negative PCSA, a time constant <= 0, an emg C1 reaching 1) is
    refused up front. The emg workflow also loads its subject and base parameters here.
    """
    settings = _settings(definition, source)
    if definition.workflow == "tremor" and definition.model != "yao2012":
        raise CarpusError(f"{source}: workflow 'tremor' runs the model 'yao2012'; got {definition.model!r}")
    if definition.workflow == "tremor" and definition.model_options:
        raise CarpusError(f"{source}: [model] options are not used by the tremor workflow; "
                          "use tremor.* parameters and [settings]")
    if definition.workflow == "emg" and (definition.model or definition.model_options):
        raise CarpusError(f"{source}: [model] is not used by the emg workflow: the MTU kinematics "
                          "come from the participant ([settings] subject; its subject.json names "
                          "the model)")
    valid = parameter_paths(definition)
    seen = set()
    for p in definition.parameters:
        if p.path not in valid:
            raise unknown(f"parameter path (workflow {definition.workflow!r})", p.path, valid)
        if p.path in seen:
            raise CarpusError(f"{source}: parameter {p.path!r} given twice")
        seen.add(p.path)
        if p.path.startswith("dataset.") != p.distribution.categorical:
            raise CarpusError(f"{source}: parameter {p.path!r}: " + (
                "a dataset takes a choice of names, e.g. { dist = \"choice\", values = "
                "[\"paper\", \"pcsa.csv\"] }" if p.path.startswith("dataset.") else
                "a choice of names is only for dataset.* paths"))
    if definition.outputs is not None:
        outs = output_names(definition)
        for name in definition.outputs:
            if name not in outs:
                raise unknown(f"output (workflow {definition.workflow!r})", name, outs)
    if definition.workflow == "tremor":
        for key in ("duration", "output_step", "rtol", "atol"):
            v = settings[key]
            if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
                raise CarpusError(f"{source}: [settings] {key} must be > 0; got {v!r}")
    elif definition.workflow == "static-opt":
        if settings["batch"] not in ("samples", "loop"):
            raise CarpusError(f"{source}: [settings] batch must be 'samples' or 'loop'; got "
                              f"{settings['batch']!r}")
        from carpus.dynamics.gravity import gravity_vector

        gravity_vector(_base_model(definition.model, _options(definition)), settings["posture"])
    for k, p in enumerate(definition.parameters):
        ends = np.array(p.distribution.support())
        if p.distribution.kind == "choice":
            ends = np.arange(len(p.distribution.values), dtype=np.float64) \
                if p.distribution.categorical else np.asarray(p.distribution.values)
        for v in ends:
            try:
                _Prepared.build(definition, ((p.path, float(v)),))
            except CarpusError as exc:
                raise CarpusError(f"{source}: parameter {p.path!r}: its distribution can draw "
                                  f"{_show(p, v)}, which is invalid: {exc}") from None


def _show(p: Any, v: float) -> str:
    if p.distribution.categorical:
        return repr(p.distribution.values[int(v)])
    return f"{v:g}"


# ----------------------------------------------------------------------------- tremor
def _tremor_params(definition: Any, values: FloatArray) -> tuple[Any, list[dict[str, float]]]:
    from carpus.models.yao2012 import Yao2012Parameters

    names = [p.path.split(".", 1)[1] for p in definition.parameters]
    return Yao2012Parameters(), [dict(zip(names, map(float, row), strict=True)) for row in values]


def _evaluate_tremor(definition: Any, values: FloatArray, threads: int) -> dict[str, FloatArray]:
    from carpus.activation import StimulationProtocol
    from carpus.dynamics.tremor import tremor_metrics
    from carpus.models.yao2012 import COORDINATES
    from carpus.models.yao2012_tremor import simulate_yao2012

    s = _settings(definition)
    base, overrides = _tremor_params(definition, values)
    n = len(overrides)
    out = {f"{k}.{c}": np.full(n, np.nan) for k in _TREMOR_METRICS for c in COORDINATES}
    protocol = StimulationProtocol.yao2012(duration=float(s["duration"]))
    # one core call for the chunk; a diverged member gets a status, the others run on
    traj = simulate_yao2012(base, protocol, (0.0, float(s["duration"])), batch=overrides,
                            output_step=float(s["output_step"]), rtol=float(s["rtol"]),
                            atol=float(s["atol"]), moment_arms=s["moment_arms"],
                            threads=threads, on_failure="report")
    status = (np.asarray(traj.status) != 0).astype(np.int64)
    good = np.flatnonzero(status == 0)
    if good.size:
        angles = np.asarray(traj.angles)[good]
        met = tremor_metrics(dataclasses.replace(
            traj, angles=angles, accelerations=np.asarray(traj.accelerations)[good]),
            start=float(s["start"]), band=tuple(s["band"]))
        rng = np.rad2deg(angles.max(axis=-2) - angles.min(axis=-2))
        cols = {"dominant_frequency_hz": met.dominant_frequency, "rms_deg": np.rad2deg(met.rms),
                "peak_to_peak_deg": np.rad2deg(met.peak_to_peak), "rms_acc_g": met.rms_acceleration_g,
                "range_deg": rng}
        for k, arr in cols.items():
            for j, c in enumerate(COORDINATES):
                out[f"{k}.{c}"][good] = arr[:, j]
    out["status"] = status
    return out


# ----------------------------------------------------------------------------- static-opt
@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class _Prepared:
    """One static-opt sample, ready to be patched into the geometry's assembled QP."""

    geometry_key: tuple[Any, ...]
    model: Any            # the model with this sample's PCSA, F_max and passive moments
    geometry: Any         # model of the JRF lines of action (None: model)
    scale: FloatArray     # (n_mus,) moment-arm factors
    passive_changed: bool

    @staticmethod
    def build(definition: Any, assignments: tuple[tuple[str, float], ...]) -> Any:
        if definition.workflow == "emg":
            from carpus.study import emg

            return emg.perturbed(emg.base(definition).parameters, assignments)
        if definition.workflow == "tremor":
            from carpus.models.yao2012 import Yao2012Parameters, with_overrides

            with_overrides(Yao2012Parameters(), {p.split(".", 1)[1]: v for p, v in assignments})
            return None
        return _prepare(definition, assignments)


def _dataset_value(definition: Any, path: str, v: float) -> str:
    for p in definition.parameters:
        if p.path == path:
            return str(p.distribution.values[int(v)])
    raise AssertionError(path)  # pragma: no cover


def _geometry(name: str, options: tuple[tuple[str, Any], ...], origin: tuple[float, ...] | None,
              moment_arms: str) -> tuple[Any, Any]:
    return _geometry_cached(name, options, origin, moment_arms, _stamp(name), _stamp(moment_arms))


@functools.lru_cache(maxsize=16)
def _geometry_cached(name: str, options: tuple[tuple[str, Any], ...], origin: tuple[float, ...] | None,
                     moment_arms: str, stamp: tuple[Any, ...], ma_stamp: tuple[Any, ...]) -> tuple[Any, Any]:
    """(model, geometry for the JRF or None) for a cylinder origin and moment-arm dataset."""
    from carpus.models import model_spec
    from carpus.model import compile
    from carpus.models import variants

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

    opts = _options(definition)
    base = _base_model(definition.model, opts)
    vals = dict(assignments)
    origin = None
    if any(p.startswith("cylinder_origin.") for p in vals):
        default = dict(opts).get("cylinder_origin")
        if default is None:
            from carpus.models.monsabert2018 import Monsabert2018Options

            default = Monsabert2018Options().cylinder_origin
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

    key = (definition.fingerprint(), prep.geometry_key, _stamp(definition.model),
           _stamp(str(prep.geometry_key[1])))
    if key not in _ASSEMBLED:
        model, geometry = _geometry(definition.model, _options(definition), *prep.geometry_key)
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


# ----------------------------------------------------------------------------- entry points
def evaluate(definition: Any, values: Any, threads: int = 1) -> dict[str, FloatArray]:
    """Outputs of the samples ``values`` (n, d), in one vectorised batch.

    Returns
    -------
    dict
        ``status`` (n,) int64 and every selected output (n,) float64 (NaN where the
        sample failed). ``status``: tremor 0 ok, 1 diverged; static-opt 0 ok, 1 some
        frames infeasible (outputs over the solved frames), 2 no frame solved; emg 0
        ok, 1 failed.
    """
    values = np.atleast_2d(np.asarray(values, dtype=np.float64))
    if values.shape[1] != len(definition.parameters):
        raise CarpusError(f"evaluate: values must have {len(definition.parameters)} columns; "
                          f"got shape {values.shape}")
    with np.errstate(all="ignore"):  # NaN of failed samples and frames are expected here
        if definition.workflow == "tremor":
            out = _evaluate_tremor(definition, values, threads)
        elif definition.workflow == "emg":
            from carpus.study import emg

            out = emg.evaluate(definition, values, threads)
        else:
            out = _evaluate_static(definition, values, threads)
    keep = definition.outputs or output_names(definition)
    return {"status": out["status"], **{k: np.asarray(out[k], dtype=np.float64) for k in keep}}


def evaluate_chunk(definition: Any, index: int, sample_ids: Any, values: Any,
                   threads: int = 1) -> dict[str, Any]:
    """Task body run by a pool or Dask worker: one chunk, returned as plain columns.

    The caller (the process that owns the store) writes the result, so workers need
    no access to the output folder.
    """
    if threads >= 1:
        try:
            import numba

            numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
        except (ImportError, ValueError):  # pragma: no cover
            pass
    out = evaluate(definition, values, threads)
    return {"chunk": int(index), "sample_id": np.asarray(sample_ids, dtype=np.int64),
            "values": np.asarray(values, dtype=np.float64), "outputs": out}


def threads_per_task(workers: int) -> int:
    """Solver/integrator threads per task so that ``workers`` tasks fill the machine."""
    import os

    return max(1, (os.cpu_count() or 1) // max(1, workers))

