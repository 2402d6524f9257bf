"""The ``emg`` study workflow: definitions, clear errors, and outputs checked against
``carpus.emg`` itself (EMGDrivenModel.evaluate / score and forward, sample by sample)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from study_helpers import emg_study

from carpus.emg import EMGDrivenModel, evaluate_trial, forward, ground_truth, save_parameters
from carpus.emg.synthetic import SyntheticSettings, synthetic_subject, write_subject
from carpus.errors import CarpusError, UnknownNameError
from carpus.study import emg as emg_workflow
from carpus.study.analysis import analyse
from carpus.study.definition import parse_study, read_study
from carpus.study.runner import run_study
from carpus.study.sampling import draw_samples
from carpus.study.store import StudyStore
from carpus.study.workflows import evaluate, output_names, parameter_paths

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "study_emg.toml"
MTUS = ("ECRL", "ECRB", "ECU", "FCR", "FCU", "FDSR")


@pytest.fixture(scope="module")
def synthetic():
    """The participant the workflow builds for subject = "synthetic" (same settings)."""
    return synthetic_subject(SyntheticSettings())


def _doc(params=None, settings=None, **extra):
    return {"study": {"name": "e", "workflow": "emg", "samples": 4},
            "settings": {"trials": ["trial4"], **(settings or {})},
            "parameters": params or {"l_opt.FCR": {"dist": "uniform", "low": 0.05, "high": 0.07}},
            **extra}


def _base_row(definition, p):
    """The values of the definition's parameters in the SubjectParameters ``p``."""
    row = []
    for path in definition.parameter_paths:
        if path == "activation.delay":
            row.append(p.delay)
            continue
        group, mtu = path.split(".")
        field = emg_workflow.PER_MTU[group]
        arr = getattr(p, field) if field in ("c1", "c2", "shape") else getattr(p.muscles, field)
        row.append(float(arr[p.names.index(mtu)]))
    return np.array([row])


def test_definition_paths_and_outputs():
    d = emg_study()
    assert d.workflow == "emg" and d.model == "" and d.n_chunks == 2
    paths = parameter_paths(d)
    for g in ("f_max", "l_opt", "l_ts", "pennation", "v_max", "strength", "gamma", "damping",
              "c1", "c2", "shape"):
        assert all(f"{g}.{m}" in paths for m in MTUS)
    assert "activation.delay" in paths and len(paths) == 11 * 6 + 1
    outs = output_names(d)
    assert outs[:2] == ("r", "r.trial4") and "rmse_cycles_Nm.trial4" in outs
    assert outs[-1] == "unconverged_frames" and len(outs) == 2 * 5 + 1
    assert type(d).from_dict(d.to_dict()) == d
    all_trials = parse_study(_doc(settings={"trials": "all"}))
    assert [f"r.trial{k}" for k in range(1, 7)] == [o for o in output_names(all_trials)
                                                     if o.startswith("r.")]


def test_unknown_path_lists_the_valid_ones():
    with pytest.raises(UnknownNameError,
                       match=r"'l_opt.XYZ'.*activation.delay.*l_opt.FCR.*shape.FDSR"):
        parse_study(_doc({"l_opt.XYZ": {"dist": "uniform", "low": 0.05, "high": 0.07}}))
    with pytest.raises(UnknownNameError,
                       match=r"unknown parameter path \(workflow 'emg'\) 'pcsa.ECU'"):
        parse_study(_doc({"pcsa.ECU": {"dist": "uniform", "low": 1e-4, "high": 2e-4}}))
    with pytest.raises(UnknownNameError, match=r"unknown output.*'r.trial1'.*r.trial4"):
        parse_study(_doc(outputs={"names": ["r.trial1"]}))


@pytest.mark.parametrize("settings, match", [
    ({"speed": 1}, r"unknown key\(s\) speed for workflow 'emg'; available: params, subject, "
                   r"tendon, trials"),
    ({"tendon": "soft"}, "tendon must be 'elastic' or 'rigid'"),
    ({"trials": []}, "trials must be \"all\" or a non-empty list"),
    ({"trials": ["trial4", "4"]}, "names a trial twice"),
    ({"trials": ["trial9"]}, r"unknown trial 'trial9'; available: trial1, .*trial6"),
    ({"subject": "/no/such/folder"}, "neither \"synthetic\" nor a participant folder"),
    ({"params": "/no/such/params.json"}, "params.json: no such parameters file"),
    ({"subject": 3}, "subject must be a non-empty string"),
])
def test_bad_settings(settings, match):
    with pytest.raises(CarpusError, match=match):
        parse_study(_doc(settings=settings))


@pytest.mark.parametrize("path, dist, match", [
    ("c1.FCR", {"dist": "uniform", "low": -0.9, "high": 1.2},
     r"can draw 1.2, which is invalid.*\|c1\|"),
    ("shape.ECU", {"dist": "normal", "mean": -1.0, "sd": 0.3}, r"can draw -3.1.*shape A"),
    ("l_opt.FCR", {"dist": "normal", "mean": 0.06, "sd": 0.02},
     r"can draw -0.0.*optimal_fiber_length"),
    ("gamma.FCU", {"dist": "uniform", "low": 0.5, "high": 1.2}, r"gamma must be in \[0, 1\)"),
    ("activation.delay", {"dist": "uniform", "low": -0.01, "high": 0.02}, "delay must be >= 0"),
])
def test_distributions_checked_at_both_ends(path, dist, match):
    with pytest.raises(CarpusError, match=match):
        parse_study(_doc({path: dist}))


def test_model_table_is_refused():
    with pytest.raises(CarpusError, match=r"\[model\] is not used by the emg workflow"):
        parse_study(_doc(model={"name": "monsabert2018"}))


def test_base_parameters_equal_emg_driven_model(tmp_path, synthetic):
    """Independent truth: at the base values (here from a params JSON) the outputs are what
    EMGDrivenModel.load(...).evaluate / .score give trial by trial; with the ground truth R
    sits at the noise floor and a strongly perturbed l_opt lowers it."""
    params = save_parameters(ground_truth(), tmp_path / "params.json")
    trials = ("trial3", "trial4")
    for tendon in ("elastic", "rigid"):
        d = emg_study(trials=trials, params=str(params), tendon=tendon)
        out = evaluate(d, _base_row(d, ground_truth()))
        model = EMGDrivenModel.load(params, tendon=tendon)
        assert out["status"][0] == 0
        evs = []
        for name in trials:
            tr = next(t for t in synthetic.trials if t.name == name)
            ev = model.evaluate(tr)
            evs.append(ev)
            assert out[f"r_cycles.{name}"][0] == pytest.approx(model.score(tr), abs=1e-12)
            assert out[f"rmse_cycles_Nm.{name}"][0] == pytest.approx(ev.rmse, rel=1e-9)
            assert out[f"r.{name}"][0] == pytest.approx(ev.r_raw, abs=1e-12)
            assert out[f"rmse_Nm.{name}"][0] == pytest.approx(ev.rmse_raw, rel=1e-9)
            peak = np.abs(model.predict(tr, stiffness=False).torque).max()
            assert out[f"peak_torque_Nm.{name}"][0] == pytest.approx(peak, rel=1e-12)
        assert out["r_cycles"][0] == pytest.approx(np.mean([e.r for e in evs]), abs=1e-12)
        assert out["rmse_Nm"][0] == pytest.approx(np.mean([e.rmse_raw for e in evs]), rel=1e-9)
        if tendon == "elastic":  # the truth generated the data: only the 0.05 N m noise is left
            assert out["r_cycles"][0] > 0.9999 and out["rmse_Nm"][0] < 0.06
            assert out["unconverged_frames"][0] == 0
    d = emg_study(trials=trials)  # params "auto" = the same ground truth
    row = _base_row(d, ground_truth())
    rows = np.repeat(row, 2, axis=0)
    rows[1, 0] *= 0.6  # l_opt.FCR -40 %
    out = evaluate(d, rows)
    assert out["r_cycles"][0] > 0.9999 > 0.999 > out["r_cycles"][1]
    assert out["rmse_cycles_Nm"][1] > 10 * out["rmse_cycles_Nm"][0]


def test_perturbed_samples_equal_forward_one_by_one(synthetic):
    """The chunk's shared-set batch (F_max as a scale, distinct MTU sets) gives what
    forward + evaluate_trial give per sample with that sample's SubjectParameters."""
    d = emg_study(samples=6, trials=("trial4",))
    x = draw_samples(d)
    out = evaluate(d, x)
    tr = next(t for t in synthetic.trials if t.name == "trial4")
    truth = ground_truth()
    for i, (lopt, c1, fmax, delay) in enumerate(x):
        def only(mtu, value, array):
            return np.where(np.arange(6) == truth.names.index(mtu), value, array)

        p = truth.replace(
            optimal_fiber_length=only("FCR", lopt, truth.muscles.optimal_fiber_length),
            max_isometric_force=only("FCU", fmax, truth.muscles.max_isometric_force),
            c1=only("ECU", c1, truth.c1), delay=delay)
        tau = forward(p, tr, stiffness=False).torque
        ev = evaluate_trial(tr.time, tr.torque, tau)
        assert out["status"][i] == 0
        assert out["r_cycles"][i] == pytest.approx(ev.r, abs=1e-10)
        assert out["rmse_cycles_Nm"][i] == pytest.approx(ev.rmse, rel=1e-8)
        assert out["r"][i] == pytest.approx(ev.r_raw, abs=1e-10)
        assert out["peak_torque_Nm"][i] == pytest.approx(np.abs(tau).max(), rel=1e-9)
    single = [evaluate(d, x[i:i + 1]) for i in range(len(x))]
    for key in out:
        np.testing.assert_allclose(out[key], np.concatenate([s[key] for s in single]),
                                   rtol=1e-12, atol=1e-12, err_msg=key)


def test_failed_sample_is_nan_and_flagged():
    d = emg_study()
    x = draw_samples(d)[:3]
    x[1, 1] = np.nan  # c1.ECU
    out = evaluate(d, x)
    assert list(out["status"]) == [0, 1, 0]
    assert all(np.isnan(out[k][1]) for k in out if k != "status")
    assert np.isfinite(out["r_cycles"][[0, 2]]).all()


def test_lhs_study_runs_and_is_analysed(tmp_path):
    """A small LHS study in this process, then its PRCC report; a Saltelli one gives Sobol'."""
    from carpus.cli.study import write_report

    d = emg_study(samples=8, chunk=4, outputs=["r_cycles", "rmse_Nm", "peak_torque_Nm"])
    s = run_study(d, tmp_path / "s", workers=1)
    assert s.chunks_computed == 2 and s.samples_computed == 8
    res = StudyStore.open(tmp_path / "s").arrays()
    assert list(res["sample_id"]) == list(range(8)) and np.all(res["status"] == 0)
    for k in ("r_cycles", "rmse_Nm", "peak_torque_Nm"):
        assert np.all(np.isfinite(res[k]))
    assert np.all((res["r_cycles"] > 0.9) & (res["r_cycles"] <= 1.0))
    report = analyse(StudyStore.open(tmp_path / "s"))
    assert report.sensitivity_method == "prcc" and report.n_flagged == 0
    peak = dict(zip(report.parameters, report.sensitivity["peak_torque_Nm"]["prcc"], strict=True))
    assert peak["f_max.FCU"] > 0.5  # a stronger main flexor, a larger peak torque
    paths = write_report(tmp_path / "s")
    assert json.loads(paths[0].read_text())["workflow"] == "emg"
    sob = emg_study(samples=4, chunk=12, method="saltelli", outputs=["r_cycles"])
    run_study(sob, tmp_path / "sobol", workers=1)
    rep = analyse(StudyStore.open(tmp_path / "sobol"))
    assert rep.sensitivity_method == "sobol" and rep.n_samples == 4 * 6
    assert np.isfinite(rep.sensitivity["r_cycles"]["total"]).all()


def test_participant_folder_and_params_file(tmp_path):
    """subject = a folder (load_subject), params "auto" = default_parameters(); an edited
    parameters file is read again (the memo is keyed by mtime and size)."""
    folder = tmp_path / "p"
    write_subject(synthetic_subject(SyntheticSettings(n_trials=2, n_cycles=2, seed=3)), folder)
    d = emg_study(trials=("trial2",), subject=str(folder))
    from carpus.emg import default_parameters, load_subject

    p = default_parameters()
    out = evaluate(d, _base_row(d, p))
    tr = load_subject(folder).trial("trial2")
    model = EMGDrivenModel(parameters=p)
    model.parameters_ = p
    assert out["r_cycles.trial2"][0] == pytest.approx(model.score(tr), abs=1e-12)
    path = tmp_path / "params.json"
    save_parameters(p, path)
    d2 = emg_study(trials=("trial2",), subject=str(folder), params=str(path))
    assert emg_workflow.base(d2) is emg_workflow.base(d2)  # loaded once
    assert emg_workflow.base(d2).parameters.muscles.strength[0] == 1.0
    save_parameters(p.replace(strength=np.full(6, 1.25)), path)
    assert emg_workflow.base(d2).parameters.muscles.strength[0] == 1.25


def test_example_runs(tmp_path):
    d = read_study(EXAMPLE)
    assert d.workflow == "emg" and d.n_runs == 64
    s = run_study(d, tmp_path / "ex", workers=1)
    res = StudyStore.open(tmp_path / "ex").arrays()
    assert s.samples_computed == 64 and np.all(res["status"] == 0)
    assert np.all(np.isfinite(res["r_cycles"])) and res["r_cycles"].max() > 0.999


def test_chunk_task_with_one_or_two_threads():
    """evaluate_chunk (the pool/Dask task) sets the numba threads; results do not change."""
    import numba

    from carpus.study.workflows import evaluate_chunk

    d = emg_study(samples=6)
    x = draw_samples(d)
    before = numba.get_num_threads()
    try:
        a = evaluate_chunk(d, 0, range(6), x, threads=1)
        b = evaluate_chunk(d, 0, range(6), x, threads=2)
    finally:
        numba.set_num_threads(before)
    assert list(a["sample_id"]) == list(range(6))
    for k in a["outputs"]:
        np.testing.assert_allclose(a["outputs"][k], b["outputs"][k], rtol=1e-12, atol=1e-12,
                                   err_msg=k)
