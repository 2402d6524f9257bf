"""The workflows a study can run, one vectorised batch (chunk) of samples at a time.

Each workflow is one class implementing the :class:`~carpus.study.protocol.Workflow`
protocol, in its own module: :mod:`carpus.study.tremor`, :mod:`carpus.study.static_opt`
and :mod:`carpus.study.emg`, registered by name in :data:`WORKFLOWS`. It knows its
valid parameter paths, its outputs (scalar summaries per sample, named without the
data) and evaluates a ``(n, d)`` block of parameter values in one batched call. This
module holds the registry and the generic parts: the definition checks, the batch
entry point and the task body that pool and Dask workers run.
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
non-finite torque; outputs NaN). Implementation: :mod:`carpus.study.emg`. The trials
that name the per-trial columns come from the settings and the participant's metadata
(``subject.json``), not its recordings: with ``trials = "all"`` a listed trial that is
left out of the evaluation (a group without activity) keeps its columns, NaN.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError, unknown
from carpus.study import emg, static_opt, tremor
from carpus.study.protocol import Workflow

__all__ = ["WORKFLOWS", "Workflow", "check_definition", "evaluate", "evaluate_chunk",
           "output_names", "parameter_paths", "threads_per_task", "workflow_of"]

FloatArray = NDArray[np.float64]

#: The study workflows by name (the ``workflow = "..."`` of a definition).
WORKFLOWS: Mapping[str, Workflow] = {w.name: w for w in (tremor.WORKFLOW, static_opt.WORKFLOW,
                                                         emg.WORKFLOW)}


def workflow_of(definition: Any) -> Workflow:
    """The registered :class:`Workflow` of ``definition.workflow``."""
    try:
        return WORKFLOWS[definition.workflow]
    except KeyError:
        raise unknown("workflow", definition.workflow, tuple(WORKFLOWS)) from None


def _settings(definition: Any, source: str = "study") -> dict[str, Any]:
    return workflow_of(definition).settings(definition, source)


def parameter_paths(definition: Any) -> tuple[str, ...]:
    """Every valid parameter path of the definition's workflow and base model."""
    return workflow_of(definition).parameter_paths(definition)


def output_names(definition: Any) -> tuple[str, ...]:
    """Outputs of the workflow (all of them, before ``[outputs] names`` selects some);
    no workflow needs its data (simulations, recordings) to name them."""
    return workflow_of(definition).output_names(definition)


def check_definition(definition: Any, source: str = "study") -> None:
    """Check paths, settings, outputs and that every parameter's support is valid.

    Each parameter is applied alone at both ends of its support (quantiles 1e-12 and
    1 - 1e-12 for unbounded tails) to the base model, so a distribution that can draw
    an invalid value (a negative PCSA, a time constant <= 0, an emg C1 reaching 1) is
    refused up front. The emg workflow also loads its subject and base parameters here.
    """
    wf = workflow_of(definition)
    settings = wf.settings(definition, source)
    wf.check(definition, settings, source)
    valid = wf.parameter_paths(definition)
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
        outs = wf.output_names(definition)
        for name in definition.outputs:
            if name not in outs:
                raise unknown(f"output (workflow {definition.workflow!r})", name, outs)
    for p in definition.parameters:
        ends = np.array(p.distribution.support())
        if p.distribution.kind == "choice":
            ends = np.arange(len(p.distribution.values), dtype=np.float64) \
                if p.distribution.categorical else np.asarray(p.distribution.values)
        for v in ends:
            try:
                wf.check_sample(definition, ((p.path, float(v)),))
            except CarpusError as exc:
                raise CarpusError(f"{source}: parameter {p.path!r}: its distribution can draw "
                                  f"{_show(p, v)}, which is invalid: {exc}") from None


def _show(p: Any, v: float) -> str:
    if p.distribution.categorical:
        return repr(p.distribution.values[int(v)])
    return f"{v:g}"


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
    wf = workflow_of(definition)
    with np.errstate(all="ignore"):  # NaN of failed samples and frames are expected here
        out = wf.evaluate_chunk(definition, values, threads)
    keep = definition.outputs or wf.output_names(definition)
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

