"""The README's agreement table and its tests cannot drift apart silently.

``benchmarks/bench_agreement.py`` measures each agreement figure the way its test does
and stores it in ``benchmarks/results/agreement.json`` with the test's bound;
``benchmarks/report.py`` writes the README's table from that file (``--check`` in
``tests/test_readme_figures.py``). Here, reading only the stored file (nothing is
re-measured): every figure is within its test's bound, and the bound is at most 10x the
figure (the house rule; a figure below one ulp counts as one ulp, ``ROUNDING``), except
the rows listed in ``LOOSE`` with the reason; the named
test exists and its source carries the bound; the stored rows are the benchmark's.
"""

from __future__ import annotations

import ast
import importlib.util
import json
import sys
from functools import cache
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "agreement.json"

#: Rows whose test bound is more than 10x the stored figure: id -> why, and the change
#: that would bring it within 10x. The list must be exactly the rows that break the rule,
#: so tightening a test (and re-running the benchmark) forces its entry out. Empty: every
#: bound is within 10x of its figure.
LOOSE: dict[str, str] = {}

#: Figures at rounding level are judged at the spacing of doubles where the quantity
#: lives: lengths and moment arms below 1 m have a spacing of at most 2**-53 m (1.1e-16 m).
#: A figure of 0 (``scale_wrist``: carpus and OpenSim scale to the same doubles) is then
#: bounded by at most 10 such ulps, which leaves another platform's rounding some room.
ROUNDING: dict[str, float] = {"m": 2.0**-53}


def _results() -> dict[str, Any]:
    if not RESULTS.is_file():
        pytest.fail(f"{RESULTS} missing: run python benchmarks/bench_agreement.py")
    return json.loads(RESULTS.read_text(encoding="utf-8"))


def _measured(results: dict[str, Any]) -> list[dict[str, Any]]:
    return [r for r in results["rows"] if isinstance(r["measured"], float | int)]


@cache
def _constants(test: str) -> frozenset[float]:
    """Every number written in the test function (decorators included) of ``file::name``."""
    rel, name = test.split("::")
    tree = ast.parse((REPO / rel).read_text(encoding="utf-8"))
    fn = next((n for n in ast.walk(tree)
               if isinstance(n, ast.FunctionDef) and n.name == name), None)
    assert fn is not None, f"{test}: no such test function"
    return frozenset(float(n.value) for n in ast.walk(fn)
                     if isinstance(n, ast.Constant) and type(n.value) in (int, float))


def test_no_row_failed_and_every_skip_says_why():
    for r in _results()["rows"]:
        m = r["measured"]
        if isinstance(m, dict):
            assert m.get("status") == "skipped" and m.get("reason"), (r["id"], m)


def test_every_stored_figure_is_within_its_tests_bound():
    for r in _measured(_results()):
        assert 0 <= r["measured"] <= r["bound"], (r["id"], r["measured"], r["bound"])


def test_every_bound_is_at_most_ten_times_its_figure_or_listed():
    rows = _measured(_results())
    loose = {r["id"] for r in rows
             if r["bound"] > 10 * max(r["measured"], ROUNDING.get(r["unit"], 0.0))}
    measured_ids = {r["id"] for r in rows}
    assert loose == set(LOOSE) & measured_ids, (
        f"bound more than 10x the figure, not listed: {sorted(loose - set(LOOSE))}; "
        f"listed but within 10x now: {sorted(set(LOOSE) & measured_ids - loose)}")


def test_each_row_names_a_test_whose_source_carries_the_bound():
    for r in _results()["rows"]:
        assert r["bound_literal"] in _constants(r["test"]), (
            f"{r['id']}: {r['bound_literal']:g} is not written in {r['test']} (its bound "
            f"changed? update the row in benchmarks/bench_agreement.py, run it, then "
            f"python benchmarks/report.py)")


def test_the_stored_rows_are_the_benchmarks():
    spec = importlib.util.spec_from_file_location(
        "bench_agreement", REPO / "benchmarks" / "bench_agreement.py")
    bench = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("bench_agreement", bench)  # its dataclass resolves its module
    spec.loader.exec_module(bench)
    stored = {r["id"]: r for r in _results()["rows"]}
    defined = bench.rows()
    assert list(stored) == [row.id for row in defined]
    for row in defined:
        s = stored[row.id]
        assert (s["test"], s["bound"], s["bound_literal"], s["unit"]) == (
            row.test, row.bound, row.bound_literal, row.unit), (
            f"{row.id}: benchmarks/results/agreement.json is older than its row in "
            f"bench_agreement.py: run python benchmarks/bench_agreement.py --only {row.id}")


def test_a_drifted_agreement_figure_is_caught(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("report", REPO / "benchmarks" / "report.py")
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    text = (REPO / "README.md").read_text(encoding="utf-8")
    body = report.block_of(text, "agreement")
    assert body is not None, "README has no agreement block"
    row = next(ln for ln in body if ln.startswith("| ") and "relative" in ln)
    copy = tmp_path / "README.md"
    copy.write_text(text.replace(row, row.replace("e-0", "e-1", 1)), encoding="utf-8")
    assert report.main(["--check", "--readme", str(copy)]) == 1
    copy.write_text(text.replace(row, ""), encoding="utf-8")
    assert report.main(["--check", "--readme", str(copy)]) == 1
    assert "expected" in capsys.readouterr().out
