"""Every public result record has ``status``, ``message`` and ``ok`` (issue 14, :mod:`carpus.status`).

The records are found, not listed: every class exported (``__all__``) by ``carpus`` or one
of its modules that

* is named like a result (``*Result``; issue 14 renamed the ``*Trajectory``,
  ``Simulation``, ``Solution`` and ``*Evaluation`` records), or
* is a dataclass returned (its return annotation) by an exported function, or by a
  public method of an exported class,

must have the three attributes, unless :data:`NOT_RESULTS` says, with a reason, why it is
not a result record (an input, a setting, a data container, a measure). So a new public
function returning a new record without a status fails here until the record has one (or
its entry in :data:`NOT_RESULTS` explains why it needs none).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re
import types

import numpy as np
import pytest

import carpus
from carpus.status import STATUS_OK, StatusCode, StatusMixin, StatusRecord, describe, finite_status

#: Name patterns of result records.
#: (The old suffixes stay, so that a record named the old way is still checked.)
RESULT_NAME = re.compile(r"(Result|Trajectory|Simulation|Solution|Evaluation)$")

#: Classes returned by public functions that are not result records: name -> why.
NOT_RESULTS: dict[str, str] = {
    # inputs and models
    "Model": "a compiled model (an input)",
    "ModelSpec": "a model specification (an input)",
    "WrapCylinderSpec": "a model-specification part (an input)",
    "Motion": "a prescribed motion (an input)",
    "State": "a state of a model (an input or one instant of a result)",
    "SubjectParameters": "EMG-driven model parameters (an input, or what fit() estimates)",
    "Trial": "one EMG trial's excitations and kinematics (an input)",
    "Subject": "an EMG subject folder, read (an input)",
    "SyntheticSubject": "a generated EMG subject with its ground truth (an input for tests)",
    "SyntheticHDEMG": "a generated HD-EMG recording with its ground truth (an input)",
    "HDEMGRecording": "an HD-EMG recording, read (an input)",
    "GridLayout": "an electrode-grid layout (an input)",
    "MTUKinematics": "MTU lengths and moment arms (an input of the EMG-driven model)",
    "MotorUnitDischarges": "discharge times (an input of the EMG-driven model)",
    "AnalogRecord": "analog channels of a C3D file, read (an input)",
    "OTBExport": "an OTBioLab+ export, read (an input)",
    "OpenHDEMGFile": "an openhdemg file, read (an input)",
    "OsimMuscle": "a muscle read from an .osim file (an input)",
    "Table": "a table, read (an input)",
    "StudyDefinition": "a study definition, read (an input)",
    "Yao2012Parameters": "model parameters (an input)",
    "CurveSet": "force curves (part of a model)",
    "MillardForceVelocityInverse": "a force curve (part of a model)",
    "EdrichPassiveMoment": "a passive-moment law (part of a model)",
    "TableControls": "controls (an input of simulate)",
    "Skeleton": "the multibody arrays of a model (part of a model)",
    "BoundIntegrators": "compiled integrator functions (machinery)",
    "Bounds": "calibration bounds (a setting)",
    "BipolarSettings": "settings",
    # closed-form evaluations: arrays of a model at given inputs, with no failure mode
    # of their own (bad input raises); their functions cannot fail frame by frame
    "Kinematics": "a closed-form evaluation of the model (no failure mode)",
    "PathGeometry": "a closed-form evaluation of the paths (no failure mode)",
    "WrapState": "a closed-form evaluation of a wrap (no failure mode)",
    "MuscleStiffness": "a closed-form evaluation of a muscle-tendon state (no failure mode)",
    "CoordinateSweep": "a closed-form evaluation over one coordinate (no failure mode)",
    "Scene": "a 3-D scene of a model for the viewer (a display)",
    "BoneMeshes": "bone meshes read for the viewer (an input)",
    # steps and measures of an analysis
    "Preprocessed": "an intermediate step of decompose (filtered grid)",
    "Whitening": "an intermediate step of decompose (whitened signal)",
    "MotorUnit": "one unit of a DecompositionResult (the result has the status)",
    "Agreement": "a measure comparing two discharge trains (no computation that can fail)",
    "Matching": "a measure matching units (no computation that can fail)",
    "ForceComparison": "a measure comparing two force sets (no computation that can fail)",
    "TremorMetrics": "measures of a tremor run (the run, TremorResult, has the status)",
    "StudyReport": "statistics of a study's store (the per-sample status is its columns)",
    "ResourceEstimate": "an estimate before a run (not a result)",
    "RunSummary": "a log of what run_study did: a failing chunk raises; each sample's "
                  "outcome is the store's status column",
    "AssembledProblem": "a problem (the input of the QP solver)",
    "PiecewiseCoefficients": "coefficients of a nonlinearity (part of a model)",
    "OracleUnit": "a true unit judged detectable (ground truth for a score)",
    "ParameterRow": "a row of the Yao 2012 parameter table: its status is where a value "
                    "comes from (paper, default), not an outcome",
    "Section": "a section of a report (a display)",
}

#: Attributes every result record has.
REQUIRED = ("status", "message", "ok")


def _modules() -> list[types.ModuleType]:
    names = ["carpus"] + [m.name for m in pkgutil.walk_packages(carpus.__path__, "carpus.")
                          if not any(p.startswith("_") for p in m.name.split("."))]
    return [importlib.import_module(n) for n in names if n != "carpus.__main__"]


def _exported() -> tuple[dict[str, set[type]], list[object]]:
    """(name -> exported carpus classes, exported functions and public methods)."""
    classes: dict[str, set[type]] = {}
    callables: list[object] = []
    for mod in _modules():
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name, None)
            if inspect.isclass(obj) and obj.__module__.startswith("carpus"):
                classes.setdefault(obj.__name__, set()).add(obj)
                callables += [v for k, v in vars(obj).items()
                              if not k.startswith("_") and inspect.isfunction(v)]
            elif inspect.isfunction(obj) and obj.__module__.startswith("carpus"):
                callables.append(obj)
    return classes, callables


def result_classes(classes: dict[str, set[type]], callables: list[object]) -> dict[str, set[type]]:
    """The result records among ``classes``: by name, and by return annotations."""
    found: dict[str, set[type]] = {}
    for name, cls in classes.items():
        if RESULT_NAME.search(name) and not any(issubclass(c, BaseException) for c in cls):
            found.setdefault(name, set()).update(cls)
    for f in callables:
        ann = inspect.get_annotations(f).get("return")  # a string: from __future__ import annotations
        text = ann if isinstance(ann, str) else getattr(ann, "__name__", str(ann))
        for ident in re.findall(r"\b[A-Z]\w*", text or ""):
            for c in classes.get(ident, ()):
                if dataclasses.is_dataclass(c):
                    found.setdefault(ident, set()).add(c)
    return found


def missing_status(found: dict[str, set[type]], not_results: dict[str, str]) -> list[str]:
    """``module.Class: lacks a, b`` for every result record without the attributes."""
    out = []
    for name, cls in sorted(found.items()):
        if name in not_results:
            continue
        for c in cls:
            lacks = [a for a in REQUIRED if not hasattr(c, a)]
            if lacks:
                out.append(f"{c.__module__}.{name}: lacks {', '.join(lacks)}")
    return out


@pytest.fixture(scope="module")
def exported():
    return _exported()


def test_every_public_result_record_has_a_status(exported):
    found = result_classes(*exported)
    # the walk sees the records it must (a broken walk would pass vacuously)
    for name in ("StaticOptimizationResult", "SimulationResult", "ForwardResult", "FESResult",
                 "ActivationResult", "CEINMSResult", "TrialEvaluationResult",
                 "DecompositionResult", "WrapResult", "MuscleTendonResult", "TremorResult",
                 "QPBatchResult", "IntegrationResult"):
        assert name in found, f"{name} not found by the walk"
    bad = missing_status(found, NOT_RESULTS)
    assert not bad, ("result records without status/message/ok (add them, see carpus.status, "
                     "or say in NOT_RESULTS why the class is not a result):\n  " + "\n  ".join(bad))


def test_not_results_lists_only_classes_that_exist(exported):
    classes, callables = exported
    found = result_classes(classes, callables)
    stale = sorted(n for n in NOT_RESULTS if n not in found)
    assert not stale, f"NOT_RESULTS entries no public function returns any more (remove): {stale}"


def test_the_walk_fails_on_a_new_result_without_status():
    """A result record added without a status is caught, by its name or by a function
    returning it."""

    @dataclasses.dataclass(frozen=True)
    class NewResult:
        x: float

    @dataclasses.dataclass(frozen=True)
    class Outcome:
        x: float

    def run() -> Outcome: ...  # a public function returning a new record
    run.__annotations__["return"] = "Outcome"
    classes = {"NewResult": {NewResult}, "Outcome": {Outcome}}
    bad = missing_status(result_classes(classes, [run]), {})
    assert len(bad) == 2 and all("lacks status, message, ok" in b for b in bad)


# ----------------------------------------------------------------------------- the helpers
def test_describe_and_finite_status_follow_the_convention():
    assert describe(0) == "ok" and describe(np.int64(2)) == "not converged"
    assert describe(np.array([0, 3, 9]), detail=lambda k: f"grid {k}") == (
        "ok", "nothing found: grid 1", "status 9: grid 2")
    a = np.array([[1.0, np.nan, 2.0], [1.0, 1.0, np.inf]])
    assert finite_status(a).tolist() == [0, StatusCode.NOT_FINITE, StatusCode.NOT_FINITE]
    assert finite_status(a, a[:, :1]).shape == (3,)  # broadcast over the members
    assert finite_status(np.ones((4, 2, 3)), member_axes=-1).shape == (2, 3)
    assert finite_status(np.ones(5), member_axes=-1).shape == ()


def test_status_mixin_ok_and_the_protocol():
    @dataclasses.dataclass(frozen=True, slots=True)
    class R(StatusMixin):
        status: np.ndarray
        message: tuple[str, ...] = ()

    assert R(np.zeros(3, np.int64)).ok and not R(np.array([0, 1])).ok
    assert isinstance(R(np.zeros(1, np.int64)), StatusRecord) and STATUS_OK == 0
    assert not hasattr(R(np.zeros(1)), "__dict__")  # the mixin adds no instance dict


# ------------------------------------------------- the records report real failures
def test_muscle_tendon_state_status_is_per_element():
    """A rigid tendon with ``l_MT <= l_ts`` leaves no room for the fibre (geometry): those
    elements, and only those, are NOT_CONVERGED."""
    from carpus.muscles import MuscleTendonParameters, RigidTendonSolver, curve_set

    p = MuscleTendonParameters(max_isometric_force=np.array([300.0, 150.0]),
                               optimal_fiber_length=np.array([0.06, 0.08]),
                               tendon_slack_length=np.array([0.24, 0.22]),
                               pennation_angle=np.array([0.05, 0.15]),
                               curves=(curve_set("thelen2003"),) * 2)
    l_mt = np.array([[0.30, 0.30], [0.23, 0.30]])  # muscle 0 of frame 1: shorter than its tendon
    st = RigidTendonSolver().solve(p, l_mt, 0.0, 0.5)
    assert st.status.tolist() == [[0, 0], [StatusCode.NOT_CONVERGED, 0]] and not st.ok
    assert st.message[0] == "ok" and st.message[2].startswith("no tendon equilibrium")
    assert RigidTendonSolver().solve(p, l_mt[:1], 0.0, 0.5).ok


def test_wrap_result_status_flags_non_finite_paths():
    from carpus.geometry.wrapping import wrap_cylinder

    p = np.array([[0.2, -1.0, 0.0], [np.nan, -1.0, 0.0]])
    r = wrap_cylinder(p, np.array([0.2, 1.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, 1.0]),
                      np.array([1.0, 0.0, 0.0]), 0.5)
    assert r.status.tolist() == [0, StatusCode.NOT_FINITE] and not r.ok
    assert r.message == ("ok", "non-finite values in the output")
    assert r.active[0] and r.length[0] > 2.0  # the finite one wraps: longer than the chord


def test_activation_records_have_a_status_per_channel():
    from carpus.activation import CEINMSActivation, FirstOrderActivation, integrate_activation

    t = np.linspace(0.0, 0.5, 51)
    u = np.stack([0.5 * (1 + np.sin(8 * t)), np.full_like(t, 0.2)], axis=1)
    tr = integrate_activation(FirstOrderActivation(), u, t)
    assert tr.status.shape == (2,) and tr.ok and tr.message == ("ok", "ok")
    bad = dataclasses.replace(tr, activation=np.where(t[:, None] > 0.4, [np.nan, 0.1], tr.activation))
    assert bad.status.tolist() == [StatusCode.NOT_FINITE, 0] and bad.message[0].endswith(": channel 0")
    res = CEINMSActivation().compute(u, 100.0)
    assert res.status.shape == (2,) and res.ok


def test_fes_trajectory_status_is_per_muscle():
    from carpus.activation import FESActivation, StimulationProtocol

    proto = StimulationProtocol.yao2012()
    tr = FESActivation().simulate(proto, np.linspace(0.0, 0.2, 201))
    assert tr.status.shape == (len(proto.muscle_names),) and tr.ok
    bad = dataclasses.replace(tr, fitness=np.where(np.arange(len(proto.muscle_names)) == 1,
                                                   np.inf, tr.fitness))
    assert bad.status.tolist() == [0, StatusCode.NOT_FINITE] + [0] * (len(proto.muscle_names) - 2)
    assert repr(proto.muscle_names[1]) in bad.message[1]


def test_static_optimization_message_is_messages():
    import carpus
    from carpus.optimization import QPStatus

    model = carpus.load_model("monsabert2018")
    motion = carpus.sine_motion(model, duration=0.05, rate=100.0)
    res = carpus.static_optimization(carpus.StaticOptimizationProblem(model=model, motion=motion))
    assert res.message == res.messages and len(res.message) == len(res.t)
    assert res.ok == bool(np.all(res.status == QPStatus.SOLVED))


# ----------------------------------------------------------------------------- names
@pytest.mark.parametrize("old, new", [("EquilibriumTendonModel", "EquilibriumTendonSolver"),
                                      ("RigidTendonModel", "RigidTendonSolver"),
                                      ("AbstractMuscleModel", "AbstractMuscleSolver")])
def test_solver_settings_are_named_solver_and_old_names_warn(old, new):
    """issue 14: solvers (their settings and ``solve``) are ``*Solver``; the old ``*Model``
    names still resolve to the same class, with a DeprecationWarning."""
    import carpus.muscles as M
    import carpus.muscles.hill as H

    for mod in (M, H):
        with pytest.warns(DeprecationWarning, match=f"{old} is deprecated; use {new}"):
            assert getattr(mod, old) is getattr(M, new)
    assert old not in M.__all__ and new in M.__all__
    with pytest.raises(AttributeError):
        M.NoSuchModel  # noqa: B018


#: issue 14: records renamed to ``*Result`` (and one ``*Settings``): (module, old, new).
RENAMED = [
    ("carpus", "Simulation", "SimulationResult"),
    ("carpus.dynamics.forward", "Simulation", "SimulationResult"),
    ("carpus.dynamics.integrators", "Solution", "IntegrationResult"),
    ("carpus.dynamics.tremor", "TremorTrajectory", "TremorResult"),
    ("carpus.dynamics.inverse", "InverseDynamics", "InverseDynamicsResult"),
    ("carpus.activation", "FESTrajectory", "FESResult"),
    ("carpus.activation.fes", "FESTrajectory", "FESResult"),
    ("carpus.activation", "ActivationTrajectory", "ActivationResult"),
    ("carpus.activation.dynamics", "ActivationTrajectory", "ActivationResult"),
    ("carpus.emg", "TrialEvaluation", "TrialEvaluationResult"),
    ("carpus.emg.evaluation", "TrialEvaluation", "TrialEvaluationResult"),
    ("carpus.muscles", "MuscleTendonState", "MuscleTendonResult"),
    ("carpus.muscles.hill", "MuscleTendonState", "MuscleTendonResult"),
    ("carpus.models.monsabert2018", "Monsabert2018Options", "Monsabert2018Settings"),
]


@pytest.mark.parametrize("module, old, new", RENAMED)
def test_renamed_records_keep_their_old_name_with_a_warning(module, old, new):
    """The old name still resolves, from where it was, to the very same class, and warns;
    it is no longer exported; an unknown name still raises AttributeError."""
    mod = importlib.import_module(module)
    with pytest.warns(DeprecationWarning, match=f"{module}.{old} is deprecated; use {new}"):
        assert getattr(mod, old) is getattr(mod, new)
    assert old not in getattr(mod, "__all__", ()) and old not in dir(mod)
    with pytest.raises(AttributeError):
        getattr(mod, old + "Nope")


def test_inverse_dynamics_status_marks_a_non_finite_pose():
    """NaN inputs are refused at the edge; a speed whose square overflows gives a
    NOT_FINITE status at that pose, the others are ok."""
    import carpus
    from carpus.dynamics.inverse import inverse_dynamics
    from carpus.status import StatusCode

    model = carpus.load_model("monsabert2018")
    q = np.zeros((3, model.n_dof))
    qd = np.zeros_like(q)
    qd[1, :] = 1e200
    with np.errstate(over="ignore", invalid="ignore"):
        r = inverse_dynamics(model, q, qd, np.zeros_like(q))
    assert r.status.tolist() == [0, int(StatusCode.NOT_FINITE), 0]
    assert not r.ok and r.message[0] == "ok" and r.message[1] != "ok"
    assert inverse_dynamics(model, q, np.zeros_like(q), np.zeros_like(q)).ok
