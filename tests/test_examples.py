"""Every script in examples/ runs and returns without error."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(path, capsys):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    result = module.main()
    assert capsys.readouterr().out.strip()
    assert result is not None


def test_monsabert_example_signs():
    """Flexors have positive, extensors negative FE moment arms at neutral."""
    path = next(p for p in EXAMPLES if p.stem == "monsabert_moment_arms")
    spec = importlib.util.spec_from_file_location("ex", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    arms = module.main()
    assert all(arms[m] > 0 for m in ("FCU", "FCR", "PL", "APL"))
    assert all(arms[m] < 0 for m in ("ECU", "ECRL", "ECRB"))


def test_opensim_export_example_numbers(capsys):
    """The exported file computes the OpenSim-rule model exactly, and differs from the paper's rule."""
    path = next(p for p in EXAMPLES if p.stem == "opensim_export")
    spec = importlib.util.spec_from_file_location("ex2", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    gaps = module.main()
    assert gaps["file_vs_opensim_rule_mm"] < 1e-9
    assert gaps["file_vs_paper_rule_mm"] > 1.0


def test_closed_loop_example_tracks_better_with_gain(capsys):
    path = next(p for p in EXAMPLES if p.stem == "closed_loop_posture")
    spec = importlib.util.spec_from_file_location("ex3", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    final = module.main()
    errors = [abs(final[g] - module.TARGET_DEG) for g in module.GAINS]
    assert errors[0] > errors[1] >= errors[2] and errors[2] < 2.0  # measured 5.2, 1.3, 1.05 deg
