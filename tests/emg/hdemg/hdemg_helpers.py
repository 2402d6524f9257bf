"""Shared synthetic recordings of the HD-EMG tests (small, cached per session)."""

from __future__ import annotations

import functools
from pathlib import Path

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


#: The real recording of issue 19 (OTBioLab+ 1.5.8 export shipped with openhdemg 0.1.2;
#: see ../shared/data/README.md). Tests skip when it is absent.
REAL_FILE = (Path(__file__).resolve().parents[3].parent / "shared" / "data" / "hdemg"
             / "openhdemg_otb_testfile.mat")


def real_file() -> Path:
    """The real recording's path, or skip the calling test."""
    import pytest

    if not REAL_FILE.is_file():
        pytest.skip(f"real HD-EMG recording not found at {REAL_FILE}")
    return REAL_FILE
