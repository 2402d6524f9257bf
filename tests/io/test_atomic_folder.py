"""carpus.io.atomic.output_folder: a command's output set appears whole or not at all.

The truths are the file system's: the bytes of every file before and after, inode
numbers (a carried-over file is the same file), and what survives a SIGKILL at
random moments of a writer running in a subprocess."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from carpus.errors import CarpusError
from carpus.io import atomic
from carpus.io.atomic import check_output_folder, output_folder, stale_temporaries

OWNS = ("a.txt", "b.txt", "*summary.json")


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.rglob("*") if ".carpus-" in p.name)


def _write_set(folder: Path, tag: str) -> None:
    (folder / "a.txt").write_text(f"a {tag}")
    (folder / "b.txt").write_text(f"b {tag}")


def test_new_folder_and_parents_created_nothing_left(tmp_path):
    out = tmp_path / "x" / "y" / "run"
    with output_folder(out, OWNS) as stage:
        assert stage.parent == out.parent and stage.name.startswith(".run.carpus-new-")
        assert stage.name.endswith(".tmp") and not out.exists()
        _write_set(stage, "1")
    assert _snapshot(out) == {"a.txt": b"a 1", "b.txt": b"b 1"}
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "rename-aside"])
def test_existing_folder_replaced_user_files_kept(tmp_path, monkeypatch, exchange):
    if not exchange:
        monkeypatch.setattr(atomic, "_exchange", lambda a, b: False)
    out = tmp_path / "run"
    with output_folder(out, OWNS) as stage:
        _write_set(stage, "old")
        (stage / "old_summary.json").write_text("{}")  # owned: the old run's, dropped
    (out / "motion.mot").write_text("user data")         # the user's: carried over
    inode = (out / "motion.mot").stat().st_ino
    with output_folder(out, OWNS) as stage:
        _write_set(stage, "new")
        assert _snapshot(out)["a.txt"] == b"a old"  # old set intact while the run writes
    assert _snapshot(out) == {"a.txt": b"a new", "b.txt": b"b new", "motion.mot": b"user data"}
    assert (out / "motion.mot").stat().st_ino == inode
    assert _leftovers(tmp_path) == []


def test_failure_leaves_old_folder_untouched(tmp_path):
    out = tmp_path / "run"
    with output_folder(out, OWNS) as stage:
        _write_set(stage, "old")
    before = _snapshot(out)
    with pytest.raises(RuntimeError), output_folder(out, OWNS) as stage:
        (stage / "a.txt").write_text("a new")
        raise RuntimeError("injected after the first file")
    assert _snapshot(out) == before
    assert _leftovers(tmp_path) == []


def test_failure_creates_nothing(tmp_path):
    out = tmp_path / "deep" / "er" / "run"
    with pytest.raises(KeyboardInterrupt), output_folder(out, OWNS) as stage:
        _write_set(stage, "1")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_folders_that_are_not_output_folders_refused(tmp_path, monkeypatch):
    out = tmp_path / "project"
    (out / "data").mkdir(parents=True)
    (out / "notes.txt").write_text("x")
    with pytest.raises(CarpusError, match=r"holds folders carpus does not write there \(data\)"), \
            output_folder(out, OWNS):
        pytest.fail("refused before the body")
    assert sorted(p.name for p in out.iterdir()) == ["data", "notes.txt"]
    (tmp_path / "file").write_text("x")
    with pytest.raises(CarpusError, match="exists and is not a folder"):
        check_output_folder(tmp_path / "file")
    monkeypatch.chdir(out / "data")
    for target in (Path("."), out):
        with pytest.raises(CarpusError, match="is the working folder or one of its parents"):
            check_output_folder(target)
    assert _leftovers(tmp_path) == []


def test_symlink_followed(tmp_path):
    real = tmp_path / "real"
    with output_folder(real, OWNS) as stage:
        _write_set(stage, "1")
    link = tmp_path / "link"
    link.symlink_to(real)
    with output_folder(link, OWNS) as stage:
        _write_set(stage, "2")
    assert link.is_symlink() and _snapshot(real)["a.txt"] == b"a 2"


def test_stale_temporaries_of_dead_processes_removed(tmp_path):
    out = tmp_path / "run"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    pid = int(dead.stdout)
    stale = tmp_path / f".run.carpus-new-{pid}-0123456789ab.tmp"
    aside = tmp_path / f".run.carpus-old-{pid}-0123456789ab.tmp"
    live = tmp_path / f".run.carpus-new-{os.getppid()}-0123456789ab.tmp"  # a live process
    other = tmp_path / f".other.carpus-new-{pid}-0123456789ab.tmp"      # another folder's
    for d in (stale, aside, live, other):
        d.mkdir()
        (d / "a.txt").write_text("partial")
    assert stale_temporaries(out) == sorted([aside, stale])
    with output_folder(out, OWNS) as stage:
        _write_set(stage, "1")
    assert not stale.exists() and not aside.exists() and live.exists() and other.exists()


_WRITER = textwrap.dedent("""
    import sys, time, types
    from pathlib import Path
    # carpus.io.atomic alone (and carpus.errors), without the package's imports: a
    # writer starts in ~50 ms, so the kills land while it writes
    for name, sub in (("carpus", ""), ("carpus.io", "io")):
        pkg = types.ModuleType(name)
        pkg.__path__ = [str(Path(sys.argv[3]) / sub)]
        sys.modules[name] = pkg
    from carpus.io.atomic import output_folder
    out, tag = Path(sys.argv[1]), sys.argv[2]
    with output_folder(out, ("part*.txt",)) as stage:
        print("writing", flush=True)
        for k in range(6):
            (stage / f"part{k}.txt").write_text(tag * 1000)
            time.sleep(0.02)
    print("done", flush=True)
""")


def test_sigkill_at_random_moments_old_or_new_never_mixed(tmp_path):
    """20 writers into one folder, each SIGKILLed a random 0-0.2 s after it starts
    writing its 6 files (0.12 s; so some die while writing, some after the swap):
    every time the folder is one complete set (the previous or the new), and the next
    writer removes what the killed one left."""
    out = tmp_path / "run"
    rng = random.Random(17)
    complete = {f"part{k}.txt": b"0" * 1000 for k in range(6)}
    with output_folder(out, ("part*.txt",)) as stage:
        for name, data in complete.items():
            (stage / name).write_bytes(data)
    finished = 0
    for i in range(20):
        tag = "ABCDEFGHIJKLMNOPQRST"[i]
        proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(out), tag,
                                 str(Path(atomic.__file__).parents[1])],
                                stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None and proc.stdout.readline().strip() == "writing"
        time.sleep(rng.uniform(0.0, 0.2))
        proc.send_signal(signal.SIGKILL)
        stdout, _ = proc.communicate()
        finished += stdout.strip() == "done"
        files = _snapshot(out)
        assert sorted(files) == sorted(complete), (i, sorted(files))
        tags = {data[:1] for data in files.values()}
        assert len(tags) == 1 and all(len(v) == 1000 for v in files.values()), (i, tags)
        complete = files
    with output_folder(out, ("part*.txt",)) as stage:
        _write_set(stage, "final")
    assert _leftovers(tmp_path) == []
    # both kinds of moment were hit (measured: 7 of 20 writers finished)
    assert 0 < finished < 20, finished
