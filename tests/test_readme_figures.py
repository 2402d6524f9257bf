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


def test_every_stored_result_renders_rows_that_name_their_file():
    report = _report()
    for name, rows in report.rendered().items():
        assert rows, name
        for row in rows:
            assert row.startswith(f"| `bench_{name}.py`") and row.endswith("|"), row
        if name in report.PENDING or name in ("forward", "mujoco", "tremor"):
            assert any(f"benchmarks/results/{name}.json" in row for row in rows), name


def test_a_generated_row_of_a_pending_benchmark_is_checked(tmp_path, capsys):
    """Once report.py has written a PENDING benchmark's rows, --check holds them to the
    results like any other: a drifted figure fails."""
    report = _report()
    rows = report.rendered()
    names = sorted(report.PENDING & rows.keys())
    if not names:
        return
    copy = tmp_path / "README.md"
    copy.write_text((REPO / "README.md").read_text(encoding="utf-8"), encoding="utf-8")
    assert report.main(["--readme", str(copy)]) == 0
    text = copy.read_text(encoding="utf-8")
    assert not report.pending(text, frozenset(names))
    for name in names:
        row = next(ln for ln in text.split("\n") if ln.startswith(f"| `bench_{name}.py`"))
        assert row in rows[name]
        copy.write_text(text.replace(row, row.replace(" | ", " | 9", 1), 1), encoding="utf-8")
        assert report.main(["--check", "--readme", str(copy)]) == 1, name
    copy.write_text(text, encoding="utf-8")
    capsys.readouterr()
    report.main(["--check", "--readme", str(copy)])
    assert "not checked yet" not in capsys.readouterr().out
