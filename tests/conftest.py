"""Shared fixtures: floating-point errors fail tests; the shared OpenSim data folder; the
demo, run once per session in a process of its own beside the later tests; the
forward-dynamics core compiled in a process of its own while the tests that do not use it
run."""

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

#: Compiles the forward-dynamics core with every integrator (numba, ``cache=True``) in a
#: process of its own, started at collection, while this process runs the tests that do
#: not use the core; those that do run after it (:data:`FORWARD_TESTS`) and find the
#: kernels on disk. On a fresh checkout the first ``carpus.simulate`` call compiles for
#: 2-4 minutes (measured: 112 s DP5, 24 s DOP853, 29 s Radau, 10 s semi-implicit Euler on
#: an idle core); the suite paid that on its one core before.
_WARM_SCRIPT = """
import warnings
import numpy as np
np.seterr(all="raise", under="ignore")
warnings.simplefilter("error")
import carpus
from carpus.dynamics import integrators as I
from carpus.dynamics.controls import ConstantControls
from carpus.models.yao2012_tremor import simulate_yao2012
model = carpus.load_model("monsabert2018")
controls = ConstantControls(values={"ECRB": 0.2}, default=0.01)
for name in I.INTEGRATOR_NAMES:
    carpus.simulate(model, controls, (0.0, 0.01), settings=I.settings_for(name),
                    curves="thelen2003")
simulate_yao2012(t_span=(0.0, 0.01))
"""

#: Test files (or folders) whose tests run the forward-dynamics core: they run after the
#: others, once the warm-up process has compiled it.
FORWARD_TESTS = (
    "tests/dynamics/", "tests/cli/test_cli_simulate.py", "tests/cli/test_cli_tremor.py",
    "tests/models/test_yao2012_core.py", "tests/models/test_yao2012_tremor.py",
    "tests/study/", "tests/docs/", "tests/plot/test_plot_defects.py",
    "tests/emg/test_emg_controls.py", "tests/muscles/test_curve_registry.py",
    "tests/fuzz/test_fuzz_study_toml.py", "tests/test_readme_figures.py",
)

_WARM = pytest.StashKey[tuple[subprocess.Popen, Path, object]]()
_FIRST_FORWARD = pytest.StashKey[str]()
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
    if config.option.collectonly:
        return
    _run_forward_tests_last(config, items)
    reads = [item for item in items if "demo_run" in getattr(item, "fixturenames", ())
             or item.get_closest_marker("demo") is not None]
    if not reads:
        return
    later = {id(item) for item in reads}
    items[:] = [item for item in items if id(item) not in later] + reads
    before = len(items) - len(reads)
    config.stash[_DEMO_AT] = [0, int(DEMO_START_AFTER * before)]
    if config.stash[_DEMO_AT][1] == 0:
        _start_demo(config)


def _is_forward(item: pytest.Item) -> bool:
    path = Path(str(item.path)).resolve()
    return path.is_relative_to(REPO) and path.relative_to(REPO).as_posix().startswith(FORWARD_TESTS)


def _run_forward_tests_last(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Move the tests of :data:`FORWARD_TESTS` after the others (each group in its own
    order) and start the warm-up process (:data:`_WARM_SCRIPT`) when both groups exist."""
    forward = [item for item in items if _is_forward(item)]
    if not forward or len(forward) == len(items):
        return
    moved = {id(item) for item in forward}
    items[:] = [item for item in items if id(item) not in moved] + forward
    folder = Path(tempfile.mkdtemp(prefix="carpus-test-warm-"))
    log = (folder / "warm.log").open("w", encoding="utf-8")
    proc = subprocess.Popen([sys.executable, "-c", _WARM_SCRIPT], stdout=log,
                            stderr=subprocess.STDOUT, cwd=folder,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    config.stash[_WARM] = (proc, folder, log)
    config.stash[_FIRST_FORWARD] = forward[0].nodeid


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    """Before the first forward-dynamics test, wait for the warm-up process: its kernels
    are then on disk. If it failed, the tests compile them themselves (and fail on their
    own if the core is broken)."""
    if item.config.stash.get(_FIRST_FORWARD, None) == item.nodeid:
        item.config.stash[_WARM][0].wait()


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
    for key in (_DEMO, _WARM):
        started = config.stash.get(key, None)
        if started is None:
            continue
        proc, folder, log = started
        if proc.poll() is None:  # the session ended before a test waited for it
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
