"""Every code block of README.md and docs/*.md runs, exactly as written (issue 16).

Blocks fenced as ``python`` are executed with :func:`exec`, the blocks of one page in
order in one namespace (as cells of a notebook: a later block may use an earlier one's
names);
``bash``, ``sh``, ``shell`` and ``console`` blocks are split into commands (``$``
prompts and output lines of ``console`` blocks, comments and ``\\`` continuations
handled as a shell would) and each ``carpus ...`` command runs through the CLI's
:func:`carpus.cli.main.main` in-process, which must return 0. ``pip install`` and
``python -m pytest`` commands are skipped (the environment is already set up; the suite
runs itself), each named in the test's output. Any other command, and any block that
cannot run here, must be marked in the Markdown, right before the fence::

    <!-- docs-test: skip (the reason) -->

:func:`test_skipped_blocks_are_listed_with_a_reason` lists them. Other fence languages
(``text``, ``toml``) are not run: ``text`` holds command synopses with ``[options]``.

The working folder mirrors a checkout of the repository: one temporary folder per page
(the page's blocks run in order there, so a later block sees an earlier one's output),
with ``examples/`` and ``tests/`` linked from the repository and ``../shared`` linked to
the shared OpenSim data. Paths in the docs are therefore written from the repository
root (``examples/data/wrist_sweep.mot``, ``../shared/data/opensim/wrist.osim``), as a
user in a checkout types them. A block that names a ``../shared/data/...`` file absent
from the machine skips cleanly, naming it. ``carpus demo -o DIR`` (minutes) reuses the session's ``demo_run`` fixture
(the same :func:`carpus.cli.demo.run_demo`), linked as ``DIR``.
"""

from __future__ import annotations

import os
import re
import shlex
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUN = {"python", "bash", "sh", "shell", "console"}
FENCE = re.compile(r"^```[ \t]*(\w*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
DIRECTIVE = re.compile(r"<!--\s*docs-test:\s*(\w+)\s*(?:\((.*)\))?\s*-->")
#: README.md is the lead's file: blocks waiting for an edit there (text in the block -> the
#: edit needed), skipped with that reason until it lands; remove the entry then.
README_PENDING: dict[str, str] = {}
#: Blocks whose commands a named test runs exactly as written, with its own checks of the
#: results (block id -> "module:NAME" of the commands, the test that runs them): here the
#: block is checked to still say exactly that, and is not run a second time. Only for a
#: block whose files no later block of its page reads (the page's folder lacks them).
COVERED = {"docs/hdemg.md:25": ("cli.test_cli_hdemg", "DOCS_QUICK_RUN",
                                "tests/cli/test_cli_hdemg.py::test_synth_decompose_score")}
SKIPPED_COMMANDS = {  # command prefix -> reason (printed, not failed)
    ("pip", "install"): "pip install: the environment is already installed",
    ("python", "-m", "pytest"): "python -m pytest: the test suite runs itself",
}


@dataclass(frozen=True, slots=True, kw_only=True)
class Block:
    """One fenced code block: page, 1-based line of its fence, language, text, directive."""

    page: Path
    line: int
    lang: str
    text: str
    directive: str | None = None
    reason: str | None = None

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def extract_blocks(path: Path) -> list[Block]:
    """The fenced blocks of a Markdown page, with the ``docs-test`` comment right before each."""
    text = path.read_text(encoding="utf-8")
    out = []
    for m in FENCE.finditer(text):
        before = text[: m.start()].rstrip().splitlines()
        d = DIRECTIVE.fullmatch(before[-1].strip()) if before else None
        out.append(Block(page=path, line=text[: m.start()].count("\n") + 1, lang=m.group(1).lower(),
                         text=m.group(2), directive=d.group(1) if d else None,
                         reason=(d.group(2) or "").strip() if d else None))
    return out


def shell_commands(block: Block) -> list[list[str]]:
    """The commands of a shell block, each as argv (``&&`` chains split)."""
    lines = block.text.replace("\\\n", " ").splitlines()
    if block.lang == "console":
        lines = [ln[2:] for ln in lines if ln.startswith("$ ")]
    commands = []
    for line in lines:
        words = shlex.split(line, comments=True)
        current: list[str] = []
        for w in [*words, "&&"]:
            if w in ("&&", ";"):
                if current:
                    commands.append(current)
                current = []
            else:
                current.append(w)
    return commands


BLOCKS = [b for page in PAGES for b in extract_blocks(page)]
RUNNABLE = [b for b in BLOCKS if b.lang in RUN]


SHARED_PATH = re.compile(r"\.\./shared/data/[\w./+-]*\w")


def _missing_shared(block: Block, cwd: Path) -> list[str]:
    """The ``../shared/data/...`` files a block names that are absent from this machine."""
    return [m for m in SHARED_PATH.findall(block.text) if not (cwd / m).exists()]


@pytest.fixture(scope="session")
def page_dirs(tmp_path_factory):
    """One working folder per page, laid out like a checkout (see the module docstring)."""
    from conftest import OPENSIM_DIR

    base = tmp_path_factory.mktemp("docs")
    if OPENSIM_DIR.is_dir():
        (base / "shared").symlink_to(OPENSIM_DIR.parents[1], target_is_directory=True)
    made: dict[Path, Path] = {}
    namespaces: dict[Path, dict] = {}

    def get(page: Path) -> Path:
        if page not in made:
            d = base / page.stem
            d.mkdir()
            for name in ("examples", "tests"):
                (d / name).symlink_to(ROOT / name, target_is_directory=True)
            made[page] = d
        return made[page]

    get.namespace = lambda page: namespaces.setdefault(page, {"__name__": "__docs__"})  # type: ignore[attr-defined]
    return get


def _run_carpus(argv: list[str], cwd: Path, request) -> None:
    from carpus.cli.main import main

    if argv[:1] == ["demo"] and len(argv) == 3 and argv[1] in ("-o", "--output"):
        demo_out, _ = request.getfixturevalue("demo_run")  # the same run_demo, once per session
        (cwd / argv[2]).symlink_to(demo_out, target_is_directory=True)
        assert (cwd / argv[2] / "summary.json").is_file()
        return
    code = main(argv)
    assert code == 0, f"`carpus {shlex.join(argv)}` exited with {code}"


def _runs_demo(block: Block) -> bool:
    """A shell block that runs ``carpus demo -o DIR`` (it reads the session's demo)."""
    return block.lang != "python" and any(argv[:2] == ["carpus", "demo"]
                                          for argv in shell_commands(block))


#: Blocks that run ``carpus demo`` read the session's demo: marked ``demo``, so that the
#: suite runs them with the other demo tests, last (``tests/conftest.py``).
PARAMS = [pytest.param(b, id=b.id, marks=[pytest.mark.demo] if _runs_demo(b) else [])
          for b in RUNNABLE]


@pytest.mark.parametrize("block", PARAMS)
def test_docs_block_runs(block: Block, page_dirs, request, capsys, monkeypatch):
    if block.directive == "skip":
        pytest.skip(f"marked in the page: {block.reason}")
    pending = [r for text, r in README_PENDING.items() if block.page.name == "README.md" and text in block.text]
    if pending:
        pytest.skip(f"pending: {pending[0]}")
    if block.id in COVERED:
        import importlib

        module, name, test = COVERED[block.id]
        commands = getattr(importlib.import_module(module), name)
        assert shell_commands(block) == [["carpus", *argv] for argv in commands], (
            f"{block.id} no longer runs {module}.{name}, which {test} runs: update both")
        print(f"{block.id}: run as written by {test}")
        return
    cwd = page_dirs(block.page)
    if missing := _missing_shared(block, cwd):
        pytest.skip(f"the shared data is absent: {', '.join(missing)}")
    monkeypatch.chdir(cwd)
    start = time.perf_counter()
    if block.lang == "python":
        with warnings.catch_warnings():
            warnings.simplefilter("default")  # a user sees warnings; numpy errors still raise
            exec(compile(block.text, block.id, "exec"), page_dirs.namespace(block.page))  # noqa: S102
    else:
        for argv in shell_commands(block):
            reason = next((r for p, r in SKIPPED_COMMANDS.items() if tuple(argv[: len(p)]) == p), None)
            if reason is not None:
                print(f"skipped `{shlex.join(argv)}`: {reason}")
                continue
            assert argv[0] == "carpus", (
                f"{block.id}: `{shlex.join(argv)}` is not a carpus command; mark the block "
                "<!-- docs-test: skip (reason) --> if it cannot run in the test suite")
            _run_carpus(argv[1:], cwd, request)
    print(f"{block.id}: {time.perf_counter() - start:.1f} s")


def test_skipped_blocks_are_listed_with_a_reason(capsys):
    skipped = [b for b in BLOCKS if b.directive is not None]
    for b in skipped:
        assert b.directive == "skip", f"{b.id}: unknown docs-test directive {b.directive!r}"
        assert b.reason, f"{b.id}: a docs-test skip needs a reason in parentheses"
        assert b.lang in RUN, f"{b.id}: a {b.lang or 'plain'} block is not run anyway; drop the marker"
    with capsys.disabled():
        print("\ndocs blocks not run (marked in the pages):")
        for b in skipped:
            print(f"  {b.id}: {b.reason}")


def test_markers_sit_right_before_a_fence():
    """A ``docs-test`` comment anywhere else would be silently ignored."""
    for page in PAGES:
        lines = page.read_text(encoding="utf-8").splitlines()
        for k, line in enumerate(lines):
            if DIRECTIVE.search(line):
                following = next((ln for ln in lines[k + 1:] if ln.strip()), "")
                assert following.startswith("```"), f"{page.name}:{k + 1}: docs-test marker not before a fence"


def test_the_extractor_on_a_page(tmp_path):
    """Fences, markers, console prompts, continuations, comments and && chains."""
    page = tmp_path / "p.md"
    page.write_text("text\n\n<!-- docs-test: skip (needs X) -->\n```python\nx = 1\n```\n\n"
                    "```console\n$ carpus models   # list\nmonsabert2018\n$ carpus inspect a \\\n  --json\n```\n"
                    "```bash\npip install -e . && carpus demo -o d\n```\n```text\ncarpus [x]\n```\n")
    blocks = extract_blocks(page)
    assert [(b.lang, b.directive, b.reason) for b in blocks] == [
        ("python", "skip", "needs X"), ("console", None, None), ("bash", None, None), ("text", None, None)]
    assert shell_commands(blocks[1]) == [["carpus", "models"], ["carpus", "inspect", "a", "--json"]]
    assert shell_commands(blocks[2]) == [["pip", "install", "-e", "."], ["carpus", "demo", "-o", "d"]]
    assert os.fspath(blocks[0].page) == os.fspath(page)


def test_sample_files_are_what_make_samples_writes(tmp_path):
    """examples/data/*: committed files equal what examples/data/make_samples.py writes."""
    import importlib.util

    path = ROOT / "examples" / "data" / "make_samples.py"
    spec = importlib.util.spec_from_file_location("make_samples", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    written = module.write_samples(tmp_path)
    assert len(written) == 5
    for p in written:
        shipped = ROOT / "examples" / "data" / p.name
        if p.suffix == ".otb+":  # tar of int16 samples rounded from floats: the metadata
            _same_otb(p, shipped)  # exactly, the samples to one count (a rounding tie)
        else:
            assert p.read_bytes() == shipped.read_bytes(), p.name


def _same_otb(made: Path, shipped: Path) -> None:
    import tarfile

    import numpy as np

    with tarfile.open(made) as a, tarfile.open(shipped) as b:
        assert a.getnames() == b.getnames()
        for name in a.getnames():
            x, y = a.extractfile(name).read(), b.extractfile(name).read()  # type: ignore[union-attr]
            if name.endswith(".sig"):
                d = np.abs(np.frombuffer(x, "<i2").astype(int) - np.frombuffer(y, "<i2"))
                assert len(x) == len(y) and d.max() <= 1, name
            else:
                assert x == y, name
