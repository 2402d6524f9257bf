"""The Workflow protocol (issue 14): one class per workflow, a registry, and output
names that need no data."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from study_helpers import emg_study, static_study, tremor_study

from carpus.emg import synthetic_subject, write_subject
from carpus.emg.synthetic import SyntheticSettings
from carpus.errors import CarpusError
from carpus.study import emg as emg_module
from carpus.study import workflows
from carpus.study.protocol import Workflow
from carpus.study.workflows import WORKFLOWS, evaluate, output_names, parameter_paths


def test_registry_holds_the_three_workflows_each_a_protocol_instance():
    assert sorted(WORKFLOWS) == ["emg", "static-opt", "tremor"]
    for name, wf in WORKFLOWS.items():
        assert isinstance(wf, Workflow) and wf.name == name
        assert dataclasses.is_dataclass(wf)  # small, frozen, final classes
    assert type(WORKFLOWS["tremor"]).__module__ == "carpus.study.tremor"
    assert type(WORKFLOWS["static-opt"]).__module__ == "carpus.study.static_opt"
    assert type(WORKFLOWS["emg"]).__module__ == "carpus.study.emg"


def test_generic_code_has_no_workflow_branches():
    import inspect

    for module in (workflows, __import__("carpus.study.runner", fromlist=["x"])):
        assert "definition.workflow ==" not in inspect.getsource(module), module.__name__


def test_emg_names_need_no_recording(monkeypatch, tmp_path):
    """Parameter paths and output names of an emg study read the settings, the base
    parameters and subject.json only: loading a recording fails the test."""
    def no_data(*args, **kwargs):
        raise AssertionError("the participant's recordings were loaded")

    d = emg_study(trials=("trial2", "5"))
    folder = tmp_path / "p"
    write_subject(synthetic_subject(SyntheticSettings(n_trials=3, n_cycles=2, seed=3)), folder)
    d_folder = emg_study(trials="all", subject=str(folder))
    monkeypatch.setattr(emg_module, "_subject", no_data)
    monkeypatch.setattr(emg_module, "_load", no_data)
    outs = output_names(d)
    assert outs[:3] == ("r", "r.trial2", "r.trial5") and outs[-1] == "unconverged_frames"
    assert len(outs) == 5 * 3 + 1
    assert parameter_paths(d)[:2] == ("f_max.ECRL", "f_max.ECRB")
    assert [o for o in output_names(d_folder) if o.startswith("r.")] == \
        ["r.trial1", "r.trial2", "r.trial3"]
    bad = dataclasses.replace(d_folder, settings={"subject": str(folder), "trials": ["9"]})
    with pytest.raises(CarpusError, match=r"unknown trial '9'; available: trial1, trial2, trial3"):
        output_names(bad)


def test_tremor_and_static_names_need_no_run(monkeypatch):
    import carpus.models.yao2012_tremor as yt
    from carpus.optimization import qp

    def no_run(*args, **kwargs):
        raise AssertionError("a simulation or a QP ran")

    monkeypatch.setattr(yt, "simulate_yao2012", no_run)
    monkeypatch.setattr(qp.ProxsuiteSolver, "solve", no_run)
    assert output_names(tremor_study())[:2] == ("dominant_frequency_hz.flexion",
                                                "dominant_frequency_hz.deviation")
    assert output_names(static_study())[-3:] == ("alpha_range_deg", "beta_range_deg",
                                                 "infeasible_frames")


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class _Toy:
    """A toy workflow: y = 2 x, status 1 where x < 0."""

    name: str = "toy"

    def settings(self, definition, source="study"):
        return {}

    def parameter_paths(self, definition):
        return ("toy.x",)

    def output_names(self, definition):
        return ("y",)

    def check(self, definition, settings, source):
        pass

    def check_sample(self, definition, assignments):
        pass

    def evaluate_chunk(self, definition, values, threads):
        x = values[:, 0]
        return {"y": np.where(x >= 0, 2 * x, np.nan), "status": (x < 0).astype(np.int64)}

    def sample_bytes(self, definition):
        return 8.0


def test_a_new_workflow_is_one_class_and_its_registration(monkeypatch):
    toy = _Toy()
    assert isinstance(toy, Workflow)
    monkeypatch.setitem(workflows.WORKFLOWS, "toy", toy)
    d = SimpleNamespace(workflow="toy", parameters=[object()], outputs=None, settings={})
    out = evaluate(d, [[1.0], [-1.0], [3.0]])
    np.testing.assert_array_equal(out["status"], [0, 1, 0])
    np.testing.assert_array_equal(out["y"], [2.0, np.nan, 6.0])
    assert output_names(d) == ("y",) and parameter_paths(d) == ("toy.x",)
