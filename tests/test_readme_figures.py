"""The README's speed rows are the stored benchmark results (benchmarks/report.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _report():
    spec = importlib.util.spec_from_file_location("report", REPO / "benchmarks" / "report.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_rows_match_the_stored_results(capsys):
    assert _report().main(["--check"]) == 0


def test_a_drifted_figure_is_caught(tmp_path, capsys):
    report = _report()
    text = (REPO / "README.md").read_text(encoding="utf-8")
    row = next(ln for ln in text.split("\n") if ln.startswith("| `bench_forward.py`"))
    drifted = tmp_path / "README.md"
    drifted.write_text(text.replace(row, row.replace("ms per", "ms (fast!) per", 1)),
                       encoding="utf-8")
    assert report.main(["--check", "--readme", str(drifted)]) == 1
    assert "expected" in capsys.readouterr().out
