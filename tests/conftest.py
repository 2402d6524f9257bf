"""Shared fixtures: floating-point errors fail tests; the shared OpenSim data folder; the
demo, run once per session in a process of its own started at collection time."""

from __future__ import annotations

import json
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


_DEMO = pytest.StashKey[tuple[subprocess.Popen, Path, object]]()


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
    """Start ``carpus demo`` in a process of its own when a collected test reads it
    (``demo_run``), and run those tests last: the demo runs beside the rest of the suite
    (on another core) instead of inside the first demo test's setup (~130 s of the suite
    on one core). The tests that read it have no module-scoped fixtures to set up twice."""
    reads = [item for item in items if "demo_run" in getattr(item, "fixturenames", ())]
    if reads and not config.option.collectonly:
        later = {id(item) for item in reads}
        items[:] = [item for item in items if id(item) not in later] + reads
        _start_demo(config)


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
    at collection (:func:`pytest_collection_modifyitems`), waited for here."""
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
