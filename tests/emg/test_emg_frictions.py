"""The EMG-driven frictions of issue 19 (item 4), each against a known truth.

* MuscleAnalysis files that keep a model's muscle names (``ECU_pre-surgery``) are read
  through ``model_muscles``;
* a participant with half the torque is fitted (strength relative to the data's torque);
* bounds from a TOML file, validated with one-line errors;
* the annealing budget converges, or says that it did not.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from emg_helpers import perturbed, small_subject

from carpus.emg import EMGDrivenModel, Trial, default_parameters, load_subject, write_subject
from carpus.emg.calibration import (
    BUDGET_ANNEALING,
    AnnealingNotConvergedWarning,
    AnnealingSettings,
    Bounds,
    read_bounds,
)
from carpus.errors import CarpusError, FileFormatError
from carpus.io import read_table, table_from_arrays, write_table

RENAMED = {"ECU": "ECU_pre-surgery", "FDSR": "PL"}


def _rename_columns(path: Path, renames: dict[str, str]) -> None:
    t = read_table(path)
    cols = {renames.get(k, k): t.column(k) for k in t.labels[1:]}
    write_table(table_from_arrays(t.time, cols, name=path.stem, in_degrees=False), path)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("frictions") / "s"
    write_subject(small_subject(), d)
    return d


def test_model_muscles_pick_renamed_muscle_analysis_columns(folder: Path, tmp_path: Path
                                                            ) -> None:
    """MuscleAnalysis files with wrist.osim's names (ECU_pre-surgery; PL in the FDSR slot)
    give, through model_muscles, the same MTU kinematics as the files with carpus's
    names (exactly: the same numbers, other column labels)."""
    reference = load_subject(folder)
    d = tmp_path / "renamed"
    d.mkdir()
    for f in folder.iterdir():
        (d / f.name).write_bytes(f.read_bytes())
    for f in d.glob("*_MuscleAnalysis_*.sto"):
        _rename_columns(f, RENAMED)
    info = json.loads((d / "subject.json").read_text())
    (d / "subject.json").write_text(json.dumps(info))
    with pytest.raises(FileFormatError, match=r"no column for MTU\(s\) ECU \('ECU'\), FDSR "
                                              r"\('FDSR'\); map them with subject.json's "
                                              "model_muscles"):
        load_subject(d)
    info["model_muscles"] = RENAMED
    (d / "subject.json").write_text(json.dumps(info))
    renamed = load_subject(d)
    for a, b in zip(reference.trials, renamed.trials, strict=True):
        assert b.kinematics.muscles == a.kinematics.muscles
        np.testing.assert_array_equal(b.kinematics.length, a.kinematics.length)
        np.testing.assert_array_equal(b.kinematics.moment_arm, a.kinematics.moment_arm)
    info["model_muscles"] = {"ECU": "ECU_post"}
    (d / "subject.json").write_text(json.dumps(info))
    with pytest.raises(FileFormatError, match=r"ECU \('ECU_post'\)"):
        load_subject(d)


def _half(trials: tuple[Trial, ...]) -> list[Trial]:
    return [Trial(name=tr.name, time=tr.time, groups=tr.groups, excitation=tr.excitation,
                  kinematics=tr.kinematics, torque=0.5 * tr.torque) for tr in trials]


def test_a_participant_with_half_the_torque_is_fitted() -> None:
    """The synthetic participant's torque halved: the truth is the same model with half the
    strengths (0.60 extensors, 0.45 flexors), below CEINMS's absolute bound of 0.5.
    Calibrated from carpus's default parameters (strength 1, as the CLI does).

    strength_scale="torque" (default): the start and bounds follow the least-squares gain
    of the data on the initial model (measured 0.43; initial objective 0.13 instead of
    4.0), and the group strengths return to within 1 % of the truth (measured 0.595 and
    0.452; bound 5 %); held-out R 0.99998 (bound 0.9998). strength_scale="initial"
    (strength free only): the flexors stop at the 0.5 bound and the objective stays
    190x higher (measured 0.034 vs 1.8e-4; bound 5x)."""
    sub = small_subject()
    trials = _half(sub.trials)
    truth = 0.5 * np.asarray(sub.truth.muscles.strength)
    model = EMGDrivenModel(parameters=default_parameters(), n_starts=1, max_evaluations=30
                           ).fit(trials[2:4])
    assert 0.3 < model.strength_scale_ < 0.6
    fitted = np.asarray(model.parameters_.muscles.strength)
    np.testing.assert_allclose(fitted, truth, rtol=0.05)
    for tr in trials[:2]:
        assert model.score(tr) >= 0.9998
    stuck = EMGDrivenModel(parameters=default_parameters(), free=("strength",),
                           strength_scale="initial").fit(trials[2:4])
    assert stuck.strength_scale_ == 1.0
    flexors = np.asarray(stuck.parameters_.muscles.strength)[3:]  # FCR, FCU, FDSR
    np.testing.assert_allclose(flexors, 0.5, atol=1e-9)  # at the absolute lower bound
    assert stuck.objective_ > 5 * model.objective_


def test_bounds_file_is_validated(tmp_path: Path) -> None:
    p = tmp_path / "b.toml"
    p.write_text('strength = [0.2, 3]\nrelative = ["tendon_slack_length"]\n'
                 'optimal_fiber_length = [0.005, 0.2]   # m: not relative\n')
    b = read_bounds(p)
    assert b.strength == (0.2, 3.0) and b.relative == ("tendon_slack_length",)
    assert b.optimal_fiber_length == (0.005, 0.2) and b.c1 == Bounds().c1
    cases = {
        "strength = [3.0, 0.2]\n": r"field strength: must be \[low, high\] with low < high; "
                                   r"got \[3.0, 0.2\]",
        "c1 = [-1.5, -0.2]\n": r"field c1: must lie in \(-1, 1\), a stable filter; got "
                               r"\[-1.5, -0.2\]",
        "shape = [-2.0]\n": "field shape: List should have at least 2 items",
        "delay = [0.0, 2.0]\n": r"field delay: must lie in \[0, 1\] s",
        'strength = ["a", 1.0]\n': r"field strength\[0\]: Input should be a valid number",
        "strenght = [0.5, 1.0]\n": "field strenght: Extra inputs are not permitted",
        'relative = ["strength"]\n': "field relative: 'strength' cannot be relative",
        'relative = []\n': "field relative: tendon_slack_length is not relative, so its "
                           "bounds are in m",
        "c1 = [-0.5, \n": "not valid TOML",
    }
    for text, message in cases.items():
        p.write_text(text)
        with pytest.raises(FileFormatError, match=f"{p.name}: {message}"):
            read_bounds(p)
    with pytest.raises(CarpusError, match="Bounds.strength must be"):
        Bounds(strength=(2.0, 1.0))
    with pytest.raises(CarpusError, match="AnnealingSettings.temperature_reduction"):
        AnnealingSettings(temperature_reduction=1.5)


def test_annealing_says_when_it_did_not_converge() -> None:
    """A budget too small for the convergence test: AnnealingNotConvergedWarning naming
    the budget, converged_ False, and the record saved with it."""
    sub = small_subject()
    small = AnnealingSettings(initial_temperature=0.1, relative_temperature=True, n_s=2, n_t=1,
                              max_evaluations=40)
    model = EMGDrivenModel(parameters=perturbed(sub.truth), free=("strength", "shape"),
                           optimizer="annealing", annealing=small)
    with pytest.warns(AnnealingNotConvergedWarning, match="stopped at its budget of 40 "
                                                          "evaluations"):
        model.fit(sub.trials[2:3])
    assert model.converged_ is False and model.n_evaluations_ <= 45


def test_budget_annealing_converges(tmp_path: Path) -> None:
    """BUDGET_ANNEALING meets its convergence test well inside its evaluation budget.
    Here on 8 free parameters (strength, shape) and one trial: measured converged after
    493 evaluations, objective 0.254 -> 8.4e-4 (bound: a thirtieth), held-out R 0.9998
    (bound 0.998). (On the default 32 free parameters and the CLI's trials 4-5 it
    converged after 2,718 forward runs, 26 s of CPU: docs/emg.md.)"""
    sub = small_subject()
    model = EMGDrivenModel(parameters=perturbed(sub.truth), free=("strength", "shape"),
                           optimizer="annealing", annealing=BUDGET_ANNEALING)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AnnealingNotConvergedWarning)
        model.fit(sub.trials[3:4])
    assert model.converged_ is True
    assert model.n_evaluations_ < BUDGET_ANNEALING.max_evaluations
    assert model.objective_ < model.initial_objective_ / 30
    assert model.score(sub.trials[0]) >= 0.998
    saved = json.loads(model.save(tmp_path / "p.json").read_text())
    assert saved["calibration"]["converged"] is True
