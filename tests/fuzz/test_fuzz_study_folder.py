"""Fuzzing a study folder's manifest and chunk files under ``study status|report|run``.

A finished tiny study is copied, then its ``manifest.json`` or a chunk file is
damaged: bytes cut or flipped, random bytes, a JSON field replaced by a hostile
value or removed. Through ``carpus.cli.main.main`` in-process, for every case:

* ``status`` and ``report`` exit 0 (the damage changed nothing that matters) or 2
  with one line ``carpus: error: ...``, never a traceback; a damaged chunk is never
  reported complete (``status`` exits 2);
* ``run`` then either refuses the folder with one line (a manifest that cannot be
  trusted: the results are kept, nothing is written) or repairs it: the folder ends
  complete and its results equal the undamaged study's, row for row.

``CARPUS_FUZZ_EXAMPLES`` sets the number of cases (this file runs a fifth of it: 20 by
default; each case copies, damages, reports and resumes a study).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from carpus.cli.main import main
from fuzz.fuzz_limits import bounded_run

pytest.importorskip("pyarrow")

N_EXAMPLES = max(10, int(os.environ.get("CARPUS_FUZZ_EXAMPLES", "100")) // 5)

TOML = """
[study]
name = "fuzz-folder"
workflow = "static-opt"
samples = 4
seed = 3
chunk_size = 2

[settings]
rate = 2.0

[parameters]
"pcsa.ECU" = { dist = "uniform", low = 6e-4, high = 12e-4 }
"""

HOSTILE = st.one_of(st.sampled_from([None, 0, -1, 10**9, 1.5, "", "x", True, [], {}, [1], "0" * 64,
                                     float("nan"), "carpus-study/1"]),
                    st.integers(), st.text(max_size=6))


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, Path, dict]:
    from carpus.study.store import StudyStore

    root = tmp_path_factory.mktemp("folder")
    toml = root / "s.toml"
    toml.write_text(TOML)
    out = root / "study"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["study", "run", str(toml), "-o", str(out), "--workers", "1"]) == 0
    return toml, out, StudyStore.open(out).arrays()


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, (*prefix, i))
    return out


@st.composite
def damages(draw) -> tuple[str, Any]:
    target = draw(st.sampled_from(["manifest-json", "manifest-bytes", "chunk-bytes"]))
    if target == "manifest-json":
        return target, (draw(st.integers(0, 10**6)), draw(st.booleans()), draw(HOSTILE))
    return target, (draw(st.sampled_from(["cut", "flip", "random", "empty"])),
                    draw(st.integers(0, 10**6)), draw(st.integers(0, 255)),
                    draw(st.binary(max_size=64)), draw(st.integers(0, 1)))


def _damage_bytes(data: bytes, how: str, at: int, byte: int, junk: bytes) -> bytes:
    i = at % max(len(data), 1)
    if how == "cut":
        return data[:i]
    if how == "flip":
        return data[:i] + bytes([(data[i] ^ (byte or 1)) if data else byte]) + data[i + 1:]
    if how == "random":
        return junk
    return b""


def _apply(out: Path, target: str, args: Any) -> None:
    manifest = out / "manifest.json"
    if target == "manifest-json":
        pick, delete, value = args
        doc = json.loads(manifest.read_text())
        paths = _paths(doc)
        where = paths[pick % len(paths)]
        parent = doc
        for k in where[:-1]:
            parent = parent[k]
        if delete and isinstance(parent, dict):
            del parent[where[-1]]
        else:
            parent[where[-1]] = value
        manifest.write_text(json.dumps(doc))
    elif target == "manifest-bytes":
        how, at, byte, junk, _ = args
        manifest.write_bytes(_damage_bytes(manifest.read_bytes(), how, at, byte, junk))
    else:
        how, at, byte, junk, which = args
        chunk = out / "chunks" / f"chunk-{which:06d}.parquet"
        chunk.write_bytes(_damage_bytes(chunk.read_bytes(), how, at, byte, junk))


def _cli(argv: list[str]) -> tuple[int, str]:
    so, se = io.StringIO(), io.StringIO()
    with bounded_run(argv), contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        code = main(argv)
    text = so.getvalue() + se.getvalue()
    assert "Traceback" not in text
    if code == 2:
        lines = se.getvalue().splitlines()
        assert len(lines) == 1 and lines[0].startswith("carpus: error: "), se.getvalue()
    else:
        assert code == 0, (code, text)
    return code, se.getvalue()


@settings(max_examples=N_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(damages())
def test_damaged_folder_is_one_line_or_repaired(finished, damage) -> None:
    from carpus.study.store import StudyStore

    toml, clean, reference = finished
    target, args = damage
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "study"
        shutil.copytree(clean, out)
        _apply(out, target, args)
        changed_chunk = target == "chunk-bytes"
        code, _ = _cli(["study", "status", str(out)])
        if changed_chunk:
            assert code == 2  # a damaged chunk is never complete
        _cli(["study", "report", str(out)])
        files = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and "report" not in p.parts}
        code, _ = _cli(["study", "run", str(toml), "-o", str(out), "--workers", "1"])
        if code == 2:  # refused: nothing written or removed
            assert {p: p.read_bytes() for p in out.rglob("*")
                    if p.is_file() and "report" not in p.parts} == files
            return
        res = StudyStore.open(out).arrays()
        assert list(res) == list(reference)
        for k, v in res.items():
            np.testing.assert_allclose(v, reference[k], rtol=1e-12, atol=1e-12, err_msg=k)
        assert _cli(["study", "status", str(out)])[0] == 0
