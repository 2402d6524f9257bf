"""Shared fixtures: floating-point errors fail tests; the shared OpenSim data folder."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

REPO = Path(__file__).resolve().parents[1]
OPENSIM_DIR = REPO.parent / "shared" / "data" / "opensim"


@pytest.fixture(autouse=True)
def _numpy_errors_raise() -> Iterator[None]:
    old = np.seterr(all="raise", under="ignore")
    try:
        yield
    finally:
        np.seterr(**old)


@pytest.fixture(scope="session")
def monsabert():
    import carpus

    return carpus.load_model("monsabert2018")


@pytest.fixture(scope="session")
def opensim_dir() -> Path:
    if not OPENSIM_DIR.is_dir():
        pytest.skip(f"OpenSim reference models not found at {OPENSIM_DIR}")
    return OPENSIM_DIR


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    """``carpus demo`` run once per test session: (output folder, printed lines)."""
    from carpus.cli.demo import run_demo

    out = tmp_path_factory.mktemp("demo") / "demo"
    lines = list(run_demo(out))
    return out, lines
