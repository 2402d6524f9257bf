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
    # deterministic with a seed: two runs on a 200-evaluation budget (a third of the
    # test's time each at 1500) reach the same objective, and the same parameters
    import dataclasses

    short = dataclasses.replace(sa.annealing, max_evaluations=200)
    runs = []
    for _ in range(2):
        run = EMGDrivenModel(parameters=init, free=free, optimizer="annealing", annealing=short)
        with pytest.warns(AnnealingNotConvergedWarning, match="budget of 200 evaluations"):
            run.fit(trials)
        runs.append(run)
    assert runs[0].objective_ == runs[1].objective_ < runs[0].initial_objective_
    np.testing.assert_array_equal(runs[0].parameters_.muscles.strength,
                                  runs[1].parameters_.muscles.strength)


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


# ------------------------------------------------------- scikit-learn estimator (issue 14)
def test_the_constructor_only_stores_hyperparameters():
    """As scikit-learn's estimators: ``__init__`` stores its arguments as given (no
    validation, no fitted attribute); ``get_params``/``set_params`` round-trip them."""
    from carpus.emg import FITTED_ATTRIBUTES

    model = EMGDrivenModel(n_starts=3, optimizer="newton")  # invalid: refused by fit, not here
    params = model.get_params()
    assert params["n_starts"] == 3 and params["optimizer"] == "newton"
    assert params["parameters"] is None and params["mapping"] is None
    assert EMGDrivenModel(**params).get_params() == params  # what sklearn.base.clone does
    assert not model.is_fitted
    assert not any(hasattr(model, a) for a in FITTED_ATTRIBUTES)
    assert all(a.endswith("_") for a in FITTED_ATTRIBUTES)
    assert model.set_params(optimizer="fast") is model and model.optimizer == "fast"
    assert repr(model) == "EMGDrivenModel(n_starts=3)"
    with pytest.raises(CarpusError, match="unknown hyperparameter 'speed'"):
        model.set_params(speed=2)
    with pytest.raises(TypeError, match="unexpected keyword"):
        EMGDrivenModel(speed=2)


def test_use_before_fit_is_a_clear_error():
    sub = small_subject()
    model = EMGDrivenModel(parameters=sub.truth)
    for call in (lambda: model.predict(sub.trials[0]), lambda: model.evaluate(sub.trials[0]),
                 lambda: model.score(sub.trials[0]), lambda: model.save("never.json"),
                 model.not_identifiable):
        with pytest.raises(CarpusError, match=r"not fitted; call fit\(trials\) first"):
            call()


def test_fit_sets_the_fitted_attributes_and_reports_progress():
    """fit validates, sets every attribute of FITTED_ATTRIBUTES and returns self; progress
    is the library's ``(done, total, info)`` with the best objective so far."""
    from carpus.emg.calibration import FITTED_ATTRIBUTES

    sub = small_subject()
    seen = []
    model = EMGDrivenModel(parameters=perturbed(sub.truth), free=("strength",), n_starts=2,
                           max_evaluations=5,
                           progress=lambda done, total, info: seen.append((done, total, dict(info))))
    assert model.fit(sub.trials[2:3]) is model and model.is_fitted
    assert all(hasattr(model, a) for a in FITTED_ATTRIBUTES)
    assert [(d, t) for d, t, _ in seen] == [(1, 2), (2, 2)]
    best = [i["best"] for _, _, i in seen]
    assert best[-1] == model.objective_ and best[0] >= best[1]  # the best so far
    assert model.objective_ <= model.initial_objective_
    with pytest.raises(CarpusError, match="n_starts must be an integer >= 1"):
        EMGDrivenModel(parameters=sub.truth, n_starts=0).fit(sub.trials[2:3])


def test_annealing_progress_counts_evaluations():
    sub = small_subject()
    seen = []
    model = EMGDrivenModel(parameters=perturbed(sub.truth), free=("strength",),
                           optimizer="annealing",
                           annealing=AnnealingSettings(n_s=2, n_t=1, n_epsilon=2, epsilon=1e9,
                                                       initial_temperature=0.1,
                                                       relative_temperature=True,
                                                       max_evaluations=50),
                           progress=lambda done, total, info: seen.append((done, total, dict(info))))
    model.fit(sub.trials[2:3])
    assert model.converged_ is True and seen and all(t == 50 for _, t, _ in seen)
    done = [d for d, _, _ in seen]
    assert done == sorted(done) and 0 < done[-1] <= 50
    assert seen[-1][2]["best"] == pytest.approx(model.objective_)


def test_fitted_attributes_as_constructor_arguments_are_deprecated():
    sub = small_subject()
    with pytest.warns(DeprecationWarning, match="fitted attributes as constructor arguments"):
        model = EMGDrivenModel(parameters=sub.truth, parameters_=sub.truth)
    assert model.is_fitted and model.predict(sub.trials[0], stiffness=False).ok
