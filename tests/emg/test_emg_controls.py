"""EMG-driven excitations into forward dynamics: a trial's group excitations drive a model."""

from __future__ import annotations

import numpy as np
import pytest

import carpus
from carpus.emg import GroupMapping, excitation_controls
from carpus.emg.synthetic import SyntheticSettings, synthetic_subject
from carpus.errors import CarpusError


@pytest.fixture(scope="module")
def trial():
    return synthetic_subject(SyntheticSettings(n_trials=1, n_cycles=1)).trials[0]


def test_the_trial_excitations_drive_the_model(trial):
    model = carpus.load_model("monsabert2018")
    # monsabert2018 has no FDSR: the flexor group drives PL in its place
    ctl = excitation_controls(trial, model_muscles={"FDSR": "PL"})
    span = (0.0, 1.0)
    sim = carpus.simulate(model, ctl, span, curves="thelen2003", tendon="rigid",
                          report_interval=0.01)
    assert sim.ok, sim.message
    for muscle, group in (("ECRB", "CST_EXT"), ("FCU", "CST_FLE"), ("PL", "CST_FLE")):
        expected = np.interp(sim.t, trial.time, trial.excitation[:, trial.groups.index(group)])
        got = sim.excitation[0, :, model.muscle(muscle)]
        np.testing.assert_allclose(got, np.maximum(expected, model.min_activation[
            model.muscle(muscle)]), rtol=0, atol=1e-12)
    undriven = sim.excitation[0, :, model.muscle("APL")]
    assert np.all(undriven == max(0.0, float(model.min_activation[model.muscle("APL")])))
    assert np.ptp(sim.activation[0, :, model.muscle("FCU")]) > 0.05  # the EMG drives it


def test_a_group_the_trial_lacks_is_named(trial):
    with pytest.raises(CarpusError, match="no excitation group.*CST_X"):
        excitation_controls(trial, GroupMapping(groups={"CST_X": ("FCR",)}))
