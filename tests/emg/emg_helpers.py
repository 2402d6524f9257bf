"""Shared small synthetic participant for the EMG tests (cached per session)."""

from __future__ import annotations

import functools

import numpy as np

from carpus.emg import SubjectParameters, SyntheticSettings, synthetic_subject


@functools.lru_cache(maxsize=None)
def small_subject():
    """Four short trials (3 cycles each), 12 MUs per pool."""
    return synthetic_subject(SyntheticSettings(n_trials=4, n_cycles=3, n_units=12, seed=3))


def perturbed(truth: SubjectParameters) -> SubjectParameters:
    """An initial guess 20-30 % off for C1, C2, A and s; l_opt +10 %, l_ts +-3 % (bounds ±15 %)."""
    return truth.replace(
        c1=truth.c1 * np.array([0.75, 1.25, 0.8, 1.3, 0.75, 1.2]),
        c2=truth.c2 * np.array([1.25, 0.75, 1.2, 0.7, 1.3, 0.8]),
        shape=truth.shape * 1.25,
        strength=truth.muscles.strength * np.array([0.75, 0.75, 0.75, 1.3, 1.3, 1.3]),
        optimal_fiber_length=truth.muscles.optimal_fiber_length * 1.1,
        tendon_slack_length=truth.muscles.tendon_slack_length
        * np.array([0.97, 1.03, 0.97, 1.03, 0.97, 1.03]))
