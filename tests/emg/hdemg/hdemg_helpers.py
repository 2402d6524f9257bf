"""Shared synthetic recordings of the HD-EMG tests (small, cached per session)."""

from __future__ import annotations

import functools

import numpy as np

from carpus.emg.hdemg import GeneratorSettings, generate

#: The issue's test case: 10 s, one 64-channel grid, 20 dB SNR.
TEN_SECONDS = GeneratorSettings(duration=10.0, groups=("CST_FLE",), n_units=40, snr_db=20.0,
                                seed=3)


@functools.cache
def ten_seconds():
    old = np.seterr(all="raise", under="ignore")
    try:
        return generate(TEN_SECONDS)
    finally:
        np.seterr(**old)


@functools.cache
def short(duration: float = 4.0, seed: int = 1):
    old = np.seterr(all="raise", under="ignore")
    try:
        return generate(GeneratorSettings(duration=duration, groups=("CST_FLE",), n_units=20,
                                          seed=seed))
    finally:
        np.seterr(**old)
