"""Shared fixtures: floating-point errors fail tests; the shared OpenSim data folder; the
demo, run once per session in a process of its own beside the later tests."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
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


#: ``run_demo`` as the tests run it: warnings are errors (the suite's filterwarnings) and
#: floating-point errors raise (the autouse fixture above); the printed lines go to a file.
_DEMO_SCRIPT = """
import json, sys, warnings
from pathlib import Path
import matplotlib
matplotlib.use("Agg")
import numpy as np
np.seterr(all="raise", under="ignore")
warnings.simplefilter("error")
from carpus.cli.demo import run_demo
out = Path(sys.argv[1])
lines = list(run_demo(out / "demo"))
(out / "lines.json").write_text(json.dumps(lines), encoding="utf-8")
"""

#: The share of the other tests that runs before the demo starts beside them: by then
#: this process has compiled the numba kernels the demo uses and cached them on disk
#: (``cache=True``), and the demo loads them instead of compiling them a second time.
DEMO_START_AFTER = 0.6

_DEMO = pytest.StashKey[tuple[subprocess.Popen, Path, object]]()
_DEMO_AT = pytest.StashKey[list[int]]()  # [tests finished, tests to finish before the start]


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "demo: the test reads the session's demo (``demo_run``) "
                                       "at run time; run last, with the tests that take it")


def _start_demo(config: pytest.Config) -> None:
    folder = Path(tempfile.mkdtemp(prefix="carpus-test-demo-"))
    log = (folder / "demo.log").open("w", encoding="utf-8")
    proc = subprocess.Popen([sys.executable, "-c", _DEMO_SCRIPT, str(folder)],
                            stdout=log, stderr=subprocess.STDOUT, cwd=folder,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    config.stash[_DEMO] = (proc, folder, log)


@pytest.hookimpl(trylast=True)  # after -k / -m deselection
def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config,
                                  items: list[pytest.Item]) -> None:
    """Run the tests that read the demo (``demo_run``, or marked ``demo``) last, and run
    the demo in a process of its own beside the rest of the suite once
    :data:`DEMO_START_AFTER` of the other tests have run.

    Measured (CPU time of the demo process): 412 s when it starts with the suite on a
    fresh checkout (it compiles the numba kernels that this process compiles too, at the
    same time), 77 s with the kernels cached. Started later it costs its own work only,
    and on a free core it adds nothing to the suite's wall time."""
    reads = [item for item in items if "demo_run" in getattr(item, "fixturenames", ())
             or item.get_closest_marker("demo") is not None]
    if not reads or config.option.collectonly:
        return
    later = {id(item) for item in reads}
    items[:] = [item for item in items if id(item) not in later] + reads
    before = len(items) - len(reads)
    config.stash[_DEMO_AT] = [0, int(DEMO_START_AFTER * before)]
    if config.stash[_DEMO_AT][1] == 0:
        _start_demo(config)


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> None:
    """Count the tests run; start the demo once :data:`DEMO_START_AFTER` of them have."""
    at = item.config.stash.get(_DEMO_AT, None)
    if at is None or _DEMO in item.config.stash:
        return
    at[0] += 1
    if at[0] >= at[1]:
        _start_demo(item.config)


def pytest_unconfigure(config: pytest.Config) -> None:
    started = config.stash.get(_DEMO, None)
    if started is None:
        return
    proc, folder, log = started
    if proc.poll() is None:  # the session ended before a demo test waited for it
        proc.kill()
        proc.wait()
    log.close()
    shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(scope="session")
def demo_run(request: pytest.FixtureRequest) -> tuple[Path, list[str]]:
    """``carpus demo`` run once per test session: (output folder, printed lines). Started
    beside the suite (:func:`pytest_collection_modifyitems`), waited for here."""
    import json

    if _DEMO not in request.config.stash:  # requested without being collected for
        _start_demo(request.config)
    proc, folder, log = request.config.stash[_DEMO]
    code = proc.wait()
    log.flush()
    if code != 0:
        text = (folder / "demo.log").read_text(encoding="utf-8", errors="replace")
        pytest.fail(f"carpus demo exited with {code}:\n{text[-4000:]}", pytrace=False)
    lines = json.loads((folder / "lines.json").read_text(encoding="utf-8"))
    return folder / "demo", lines
