"""Crash safety of ``carpus study run``: SIGKILL at 20 seeded moments, then resume.

The killed runs are real processes running ``carpus.cli.main.main(["study", "run",
...])``. To keep the file fast they are forked from a helper process that imported
carpus once (a "zygote": importing carpus takes 2-4 s, more than a tiny study), so
every run, every kill and every resume costs a fraction of a second. Typer builds
its click command tree on every ``main()`` call (0.1-0.4 s, more than a resume's
work), so the zygote and this module build it once and ``main()`` runs that same
command. The oracle is an uninterrupted in-process run of the same definition: same
sample ids and parameters exactly, same outputs to 1e-12 (SIMD reductions may differ
in the last bit), no duplicate and no missing sample. Tests that start from a
complete study copy the oracle's folder rather than recompute it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import typer.main

from carpus.cli.main import main
from carpus.study.definition import read_study
from carpus.study.runner import run_study
from carpus.study.store import LOCK_NAME, StudyLock, StudyStore

pytest.importorskip("pyarrow")
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="kill tests read /proc and fork")

TOML = """
[study]
name = "kill-tiny"
workflow = "static-opt"
samples = 30
seed = 11
chunk_size = 1

[settings]
rate = 2.0

[parameters]
"pcsa.FCU" = { dist = "uniform", low = 5e-4, high = 9e-4 }
"passive.k_flexion" = { dist = "uniform", low = 0.2, high = 0.4 }
"""

ZYGOTE = r"""
import json, os, sys
import carpus.cli.main, carpus.cli.study, carpus.cli.progress, carpus.study.runner
import carpus.study.sampling, carpus.study.workflows, pyarrow, pyarrow.parquet, scipy.stats
import numpy as np
from carpus.cli.main import main
from carpus.study.definition import read_study
from carpus.study.workflows import evaluate
import typer.main
# the click command tree, built once (typer rebuilds it on every main() call)
cli = sys.modules["carpus.cli.main"]
cli.app = typer.main.get_command(cli.app)
# warm the workflow's caches once (base model, wrap geometry, assembled QP, compiled
# kernels): every forked run inherits them and starts computing chunks at once
d = read_study(sys.argv[1])
evaluate(d, np.array([[p.distribution.support()[0] for p in d.parameters]]))
print(json.dumps({"ready": True}), flush=True)
for line in sys.stdin:
    cmd = json.loads(line)
    if "wait" in cmd:
        _, status = os.waitpid(cmd["wait"], 0)
        print(json.dumps({"code": os.waitstatus_to_exitcode(status)}), flush=True)
        continue
    pid = os.fork()
    if pid == 0:
        code = 99
        try:
            fd = os.open(cmd["log"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            code = main(cmd["args"])
        except BaseException:
            import traceback
            traceback.print_exc()
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    print(json.dumps({"pid": pid}), flush=True)
os._exit(0)  # stdin closed: no interpreter teardown (seconds under load)
"""


class Zygote:
    """A process with carpus imported that forks one child per CLI command."""

    def __init__(self, cwd: Path, toml: Path):
        self.proc = subprocess.Popen([sys.executable, "-c", ZYGOTE, str(toml)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     cwd=cwd)
        self.ready = False  # it imports and warms up while the caller goes on

    def _ask(self, cmd: dict) -> dict:
        if not self.ready:
            assert json.loads(self.proc.stdout.readline()) == {"ready": True}
            self.ready = True
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def spawn(self, args: list[str], log: Path) -> int:
        return self._ask({"args": args, "log": str(log)})["pid"]

    def wait(self, pid: int) -> int:
        return self._ask({"wait": pid})["code"]

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)
        self.proc.stdout.close()


@pytest.fixture(scope="module", autouse=True)
def _click_command_built_once():
    """``main()`` runs one click command built here (typer builds it on every call)."""
    cli = sys.modules["carpus.cli.main"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli, "app", typer.main.get_command(cli.app))
        yield


@pytest.fixture(scope="module")
def toml(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("def") / "kill.toml"
    p.write_text(TOML)
    return p


@pytest.fixture(scope="module")
def reference_folder(toml, zygote, tmp_path_factory) -> Path:
    """The uninterrupted serial run's folder (computed while the zygote starts)."""
    out = tmp_path_factory.mktemp("ref") / "study"
    run_study(read_study(toml), out, workers=1)
    return out


@pytest.fixture(scope="module")
def reference(reference_folder) -> dict:
    """The uninterrupted serial run's results."""
    return StudyStore.open(reference_folder).arrays()


def _copy_complete(reference_folder: Path, out: Path) -> None:
    """A complete study at ``out``: a copy of the uninterrupted run's folder."""
    shutil.copytree(reference_folder, out)
    assert StudyStore.open(out).status()["complete"]


@pytest.fixture(scope="module")
def zygote(tmp_path_factory, toml):
    z = Zygote(tmp_path_factory.mktemp("zygote"), toml)
    yield z
    z.close()


def _same(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    assert list(a["sample_id"]) == list(range(len(b["sample_id"])))  # none lost, none twice
    for k, v in a.items():
        if k in ("sample_id", "status") or k.startswith(("pcsa.", "passive.")):
            np.testing.assert_array_equal(v, b[k], err_msg=k)
        else:
            np.testing.assert_allclose(v, b[k], rtol=1e-12, atol=1e-12, err_msg=k)


def _records(out: Path) -> int:
    try:
        return len(json.loads((out / "manifest.json").read_text())["chunks"])
    except (OSError, ValueError, KeyError):
        return 0


def _token(out: Path) -> str | None:
    try:
        return json.loads((out / LOCK_NAME).read_text())["token"]
    except (OSError, ValueError, KeyError):
        return None


def _chunk_tmp(out: Path) -> bool:
    try:
        with os.scandir(out / "chunks") as it:
            return any(e.name.endswith(".tmp") for e in it)
    except OSError:
        return False


def _log(path: Path) -> str:
    """A child's output ('' when it was killed before opening its log)."""
    try:
        return path.read_text()
    except FileNotFoundError:
        return ""


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2] != "Z"


def _wait_for(pred, pid: int, timeout: float = 60.0, spin: bool = False) -> bool:
    """Poll ``pred`` every 2 ms, or without pause with ``spin`` (the window between the
    folder, the lock and the manifest is a few milliseconds), while ``pid`` lives; True
    when it held."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return True
        if not _alive(pid):
            return False
        if not spin:
            time.sleep(0.002)
    return False


def test_sigkill_at_20_moments_then_resume_equals_uninterrupted_run(toml, reference, zygote,
                                                                    tmp_path):
    """20 SIGKILLs at seeded moments (as the folder appears, before the manifest exists;
    during start-up; as the lock appears; mid chunk write; after 1-3 recorded chunks),
    each followed by the next run resuming; no kill ever leaves a corrupt recorded
    chunk, and the final results equal the uninterrupted run's row for row."""
    rng = np.random.default_rng(2026)
    out = tmp_path / "study"
    args = ["study", "run", str(toml), "-o", str(out), "--workers", "1"]
    kinds = ["delay", "lock", "tmp", "chunks"]
    plan = [("folder", 0.0), ("lock", 0.0)] + [
        (k, float(rng.uniform(0.0, 0.6)) if k == "delay" else float(rng.integers(1, 4)))
        for k in rng.choice(kinds, size=18, p=[0.2, 0.2, 0.25, 0.35])]
    states: list[str] = []
    retries = 0
    for n, (kind, arg) in enumerate(plan):
        before_tok, before_rec = _token(out), _records(out)
        pid = zygote.spawn(args, tmp_path / f"run{n}.log")
        if kind == "folder":
            # the window between the folder and its manifest is a few ms: under load the
            # kill can land after it; then start afresh (at most 10 extra kills)
            while True:
                _wait_for(out.exists, pid, spin=True)
                os.kill(pid, signal.SIGKILL)
                code = zygote.wait(pid)
                if not (out / "manifest.json").exists() or retries == 10:
                    break
                retries += 1
                shutil.rmtree(out)
                pid = zygote.spawn(args, tmp_path / f"run{n}.log")
        else:
            if kind == "delay":
                time.sleep(arg)
            elif kind == "lock":
                _wait_for(lambda t=before_tok: _token(out) not in (None, t), pid, spin=True)
            elif kind == "tmp":
                _wait_for(lambda: _chunk_tmp(out), pid)
            else:
                _wait_for(lambda r=before_rec + arg: _records(out) >= r, pid)
            os.kill(pid, signal.SIGKILL)
            code = zygote.wait(pid)
        states.append("finished" if code == 0 else "no folder" if not out.exists() else
                      "no manifest" if not (out / "manifest.json").exists() else
                      f"{_records(out)} chunks")
        assert code in (0, -signal.SIGKILL), (n, kind, code, _log(tmp_path / f"run{n}.log"))
        if (out / "manifest.json").exists():  # a kill never corrupts a recorded chunk
            v = StudyStore.open(out).verify()
            assert v["corrupt"] == [] and v["foreign"] == [], (n, kind, v)
    assert zygote.wait(zygote.spawn(args, tmp_path / "final.log")) == 0
    log = (tmp_path / "final.log").read_text()
    assert "Traceback" not in log
    assert zygote.wait(zygote.spawn(args, tmp_path / "again.log")) == 0
    assert "already complete" in (tmp_path / "again.log").read_text()
    logs = "".join(_log(tmp_path / f"run{n}.log") for n in range(len(plan))) + log
    assert "Traceback" not in logs
    assert "took over a stale lock" in logs  # the killed runs' locks
    leftovers = [p.name for p in out.rglob("*") if p.name.endswith((".tmp", ".corrupt"))
                 or p.name.startswith(LOCK_NAME)]
    assert leftovers == []
    _same(StudyStore.open(out).arrays(), reference)
    print("states left by the kills:", states, "extra kills:", retries)
    assert sum(s in ("no folder", "no manifest") for s in states) >= 1, states


def _complete(toml: Path, out: Path) -> None:
    assert main(["study", "run", str(toml), "-o", str(out), "--workers", "1"]) == 0


def _one_line_error(capsys, argv: list[str], match: str) -> str:
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("carpus: error: ") and match in err, err
    assert "Traceback" not in err
    return err


def test_truncated_or_foreign_chunk_is_recomputed_never_complete(toml, reference,
                                                                 reference_folder, tmp_path,
                                                                 capsys):
    out = tmp_path / "study"
    _copy_complete(reference_folder, out)
    c1, c2 = out / "chunks" / "chunk-000001.parquet", out / "chunks" / "chunk-000002.parquet"
    c1.write_bytes(c1.read_bytes()[: c1.stat().st_size // 2])          # truncated
    c2.write_bytes((out / "chunks" / "chunk-000003.parquet").read_bytes())  # foreign
    for cmd in ("status", "report"):
        _one_line_error(capsys, ["study", cmd, str(out)], "chunk-000001.parquet is missing, "
                        "truncated or not the file the manifest records")
    assert not (out / "report").exists()
    assert StudyStore.open(out).verify()["corrupt"] == [1, 2]
    capsys.readouterr()
    _complete(toml, out)
    cap = capsys.readouterr()
    assert "2 chunks (2 samples)" in cap.out
    assert cap.err.count("carpus: warning:") == 2 and "moved to chunk-000001.parquet.corrupt" in cap.err
    _same(StudyStore.open(out).arrays(), reference)
    assert main(["study", "status", str(out)]) == 0


@pytest.fixture(scope="module")
def small_study(toml, tmp_path_factory) -> Path:
    """A complete 2-sample study of the same definition."""
    out = tmp_path_factory.mktemp("small") / "study"
    run_study(dataclasses.replace(read_study(toml), samples=2), out, workers=1)
    return out


@pytest.mark.parametrize("garble", [b"{\"format\": \"carpus-study/2\"", b"\xff\xfe\x00",
                                    b"[1, 2, 3]", b"{\"format\": \"carpus-study/2\", \"fingerprint\": 3}",
                                    b"{\"format\": \"carpus-study/1\"}"])
def test_garbled_manifest_is_one_line(toml, small_study, tmp_path, capsys, garble):
    out = tmp_path / "study"
    shutil.copytree(small_study, out)
    (out / "manifest.json").write_bytes(garble)
    for cmd in ("status", "report"):
        _one_line_error(capsys, ["study", cmd, str(out)], "manifest.json")
    _one_line_error(capsys, ["study", "run", str(toml), "-o", str(out)], "manifest.json")


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def _write_lock(out: Path, pid: int, process_start: int | None = None) -> None:
    (out / LOCK_NAME).write_text(json.dumps({"pid": pid, "host": os.uname().nodename,
                                             "started": "2026-01-01T00:00:00Z",
                                             "process_start": process_start, "token": "0" * 16}))


def test_states_before_the_manifest_resume(toml, reference, tmp_path):
    """The states a kill before ``manifest.json`` can leave: a folder with only ``chunks/``
    (the issue's case, from older carpus), a stale lock, temporary files; a lock of a
    live process whose PID was reused is stale too."""
    warnings: list[str] = []
    d = read_study(toml)
    out = tmp_path / "a"
    (out / "chunks").mkdir(parents=True)
    (out / "chunks" / ".chunk-000000.parquet.0123456789ab.tmp").write_bytes(b"half")
    _write_lock(out, _dead_pid())
    (out / ".manifest.json.0123456789ab.tmp").write_text("{")
    s = run_study(d, out, workers=1, on_warning=warnings.append)
    assert s.chunks_computed == 30 and len(warnings) == 1 and "stale lock" in warnings[0]
    assert sorted(p.name for p in out.iterdir()) == ["chunks", "manifest.json", "samples.parquet"]
    _same(StudyStore.open(out).arrays(), reference)

    b = tmp_path / "b"  # a live PID, but not the process that took the lock: reused
    b.mkdir()
    start = int(Path(f"/proc/{os.getpid()}/stat").read_text().rsplit(")", 1)[1].split()[19])
    _write_lock(b, os.getpid(), start + 1)
    warnings.clear()
    run_study(dataclasses.replace(d, samples=2), b, workers=1, on_warning=warnings.append)
    assert len(warnings) == 1 and StudyStore.open(b).status()["complete"]


def test_states_after_the_manifest_resume(toml, reference, reference_folder, small_study,
                                          tmp_path):
    """Manifest without samples; a chunk written but not recorded (kill between the two);
    a recorded chunk deleted: each resumes to the uninterrupted result."""
    d = read_study(toml)
    out = tmp_path / "s"
    _copy_complete(reference_folder, out)
    (out / "samples.parquet").unlink()
    m = json.loads((out / "manifest.json").read_text())
    del m["chunks"]["4"]  # chunk 4's file stays: written, never recorded
    (out / "manifest.json").write_text(json.dumps(m))
    (out / "chunks" / "chunk-000007.parquet").unlink()  # recorded, then lost
    assert StudyStore.open(out).verify() == {"corrupt": [7], "unrecorded": [4], "foreign": []}
    warnings: list[str] = []
    s = run_study(d, out, workers=1, on_warning=warnings.append)
    assert s.chunks_computed == 2 and len(warnings) == 1 and "chunk-000007.parquet is missing" in warnings[0]
    assert (out / "samples.parquet").exists()
    _same(StudyStore.open(out).arrays(), reference)

    fresh = tmp_path / "f"  # killed right after writing the manifest: no chunks/ yet
    shutil.copytree(small_study, fresh)
    m = json.loads((fresh / "manifest.json").read_text())
    m["chunks"] = {}
    (fresh / "manifest.json").write_text(json.dumps(m))
    shutil.rmtree(fresh / "chunks")
    assert run_study(dataclasses.replace(d, samples=2), fresh, workers=1).chunks_computed == 2


def test_second_concurrent_run_is_refused_by_the_lock(toml, zygote, tmp_path, capsys):
    out = tmp_path / "study"
    first = zygote.spawn(["study", "run", str(toml), "-o", str(out), "--workers", "1"],
                         tmp_path / "first.log")
    assert _wait_for(lambda: _records(out) >= 1, first, timeout=120)
    err = _one_line_error(capsys, ["study", "run", str(toml), "-o", str(out), "--workers", "1"],
                          f"is in use by another `carpus study run` (PID {first}")
    assert "started" in err
    if _alive(first):  # still running (it usually is): status names it
        assert main(["study", "status", str(out)]) == 0
    assert zygote.wait(first) == 0
    assert StudyStore.open(out).status()["complete"] and not (out / LOCK_NAME).exists()
    assert StudyLock.holder(out) is None


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                stat = Path("/proc", name, "stat").read_text()
            except OSError:
                continue
            ppid = int(stat[stat.rfind(")") + 2:].split()[1])
            children.setdefault(ppid, []).append(int(name))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def test_pool_workers_exit_when_the_run_is_killed(toml, zygote, tmp_path):
    """``--workers 2``: after a SIGKILL of the run, its pool workers and the resource
    tracker are gone (measured: within 0.2 s, the polling step; before the fix they were
    all alive 20 s later), and the run resumes."""
    out = tmp_path / "study"
    run = zygote.spawn(["study", "run", str(toml), "-o", str(out), "--workers", "2"],
                       tmp_path / "pool.log")
    try:
        assert _wait_for(lambda: _records(out) >= 1, run, timeout=180)
        kids = _descendants(run)
        assert len(kids) >= 2  # two workers (and the resource tracker)
    finally:
        os.kill(run, signal.SIGKILL)
        zygote.wait(run)
    t0 = time.monotonic()
    while any(_alive(k) for k in kids) and time.monotonic() - t0 < 20.0:
        time.sleep(0.05)
    assert not any(_alive(k) for k in kids), [k for k in kids if _alive(k)]
    s = run_study(read_study(toml), out, workers=1, on_warning=lambda m: None)
    assert s.chunks_skipped >= 1 and StudyStore.open(out).status()["complete"]
