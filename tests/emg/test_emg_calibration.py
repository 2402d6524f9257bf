"""Calibration on the synthetic participant whose torque the same forward() made: a test of
the optimiser (held-out R, parameter recovery), not of the model; see
test_emg_cross_model.py for data another model family made."""

from __future__ import annotations

import numpy as np
import pytest
from emg_helpers import perturbed, small_subject

from carpus.emg import AnnealingSettings, EMGDrivenModel
from carpus.emg.calibration import AnnealingNotConvergedWarning
from carpus.errors import CarpusError


@pytest.fixture(scope="module")
def fitted():
    sub = small_subject()
    model = EMGDrivenModel(parameters=perturbed(sub.truth), n_starts=1)
    return sub, model.fit(sub.trials[2:4])


def test_optimiser_recovers_held_out_same_model_torque(fitted):
    sub, model = fitted
    assert model.objective_ < 0.05 * model.initial_objective_
    for tr in sub.trials[:2]:  # held out
        ev = model.evaluate(tr)
        assert ev.n_cycles >= 2
        assert ev.r >= 0.95
        assert ev.rmse < 0.1 * np.ptp(tr.torque)
    assert model.score(sub.trials[0]) >= 0.95


def test_identifiable_parameters_move_toward_the_truth(fitted):
    sub, model = fitted
    init = perturbed(sub.truth)
    truth_s = sub.truth.muscles.strength
    fit_s = model.parameters_.muscles.strength
    # strength per group is identifiable: error shrinks from 25-30 % to < 5 %
    assert np.all(np.abs(fit_s - truth_s) < 0.25 * np.abs(init.muscles.strength - truth_s))
    assert "strength[flexors]" not in model.not_identifiable()
    assert "strength[extensors]" not in model.not_identifiable()
    # the per-muscle filter coefficients are not identifiable from two shared CSTs
    assert any(k.startswith("c2[") for k in model.not_identifiable())


def test_annealing_and_fast_reach_comparable_objectives():
    sub = small_subject()
    init = perturbed(sub.truth)
    trials = sub.trials[2:4]
    free = ("strength", "shape")
    fast = EMGDrivenModel(parameters=init, free=free, n_starts=1).fit(trials)
    sa = EMGDrivenModel(parameters=init, free=free, optimizer="annealing",
                        annealing=AnnealingSettings(initial_temperature=0.1, temperature_reduction=0.3,
                                                    n_s=8, n_t=3, epsilon=1e-4, n_epsilon=3,
                                                    max_evaluations=1500, seed=1))
    with pytest.warns(AnnealingNotConvergedWarning, match="budget of 1500 evaluations"):
        sa.fit(trials)  # 1500 evaluations: not yet converged, and it says so
    assert sa.objective_ < 0.1 * sa.initial_objective_
    assert sa.objective_ <= 3.0 * fast.objective_ + 1e-3
    # deterministic with a seed
    again = EMGDrivenModel(parameters=init, free=free, optimizer="annealing",
                           annealing=sa.annealing)
    with pytest.warns(AnnealingNotConvergedWarning):
        again.fit(trials)
    assert again.objective_ == sa.objective_


def test_bad_calibration_inputs(fitted):
    sub, _ = fitted
    with pytest.raises(CarpusError, match="unknown free parameter"):
        EMGDrivenModel(parameters=sub.truth, free=("mass",)).fit(sub.trials[:1])
    with pytest.raises(CarpusError, match="not fitted"):
        EMGDrivenModel(parameters=sub.truth).predict(sub.trials[0])
    with pytest.raises(CarpusError, match="optimizer"):
        EMGDrivenModel(parameters=sub.truth, optimizer="newton").fit(sub.trials[:1])


def test_save_and_load(fitted, tmp_path):
    _, model = fitted
    path = model.save(tmp_path / "p.json")
    back = EMGDrivenModel.load(path)
    np.testing.assert_array_equal(back.parameters_.c1, model.parameters_.c1)
