"""One notebook-style tutorial per workflow (issue 16): ``docs/tutorials/*.py``, jupytext
percent scripts, each run here with plain Python as a user runs it (in a folder laid out
like a checkout: ``examples/`` linked, ``../shared`` the shared OpenSim data), its
figures written, and its numbers checked against the papers' values or another
independent truth (OpenSim's run, the synthetic participant's known parameters, an
analytic invariance)."""

from __future__ import annotations

import runpy
import warnings
from pathlib import Path

import numpy as np
import pytest

from carpus.plot.report import paper_values

ROOT = Path(__file__).resolve().parents[2]
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.py"))
WORKFLOWS = {"tremor_yao2012", "emg_driven_ceinms", "static_opt_monsabert2018", "forward_opensim_model"}
FIGURES = {
    "tremor_yao2012": ["tremor_vs_yao2012.png", "tremor_damping.png"],
    "emg_driven_ceinms": ["emg_torque_vs_measured.png", "emg_hdemg_cst.png"],
    "static_opt_monsabert2018": ["static_opt_geometry.png", "static_opt_forces_vs_paper.png",
                                 "static_opt_pcsa_comparison.png"],
    "forward_opensim_model": ["forward_vs_opensim.png", "forward_monsabert_controls.png"],
}


def _run(name: str, tmp_path: Path) -> dict:
    """Run ``docs/tutorials/<name>.py`` in a checkout-like folder; its ``RESULTS``."""
    from conftest import OPENSIM_DIR

    work = tmp_path / "checkout"
    work.mkdir()
    (work / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    if OPENSIM_DIR.is_dir():
        (tmp_path / "shared").symlink_to(OPENSIM_DIR.parents[1], target_is_directory=True)
    import os

    old = Path.cwd()
    os.chdir(work)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")  # a user sees warnings; numpy errors still raise
            namespace = runpy.run_path(str(ROOT / "docs" / "tutorials" / f"{name}.py"), run_name="__main__")
    finally:
        os.chdir(old)
    for fig in FIGURES[name]:
        assert (work / "tutorial_figures" / fig).stat().st_size > 10_000, fig
    return namespace["RESULTS"]


def test_one_tutorial_per_workflow():
    assert {p.stem for p in TUTORIALS} == WORKFLOWS


@pytest.mark.parametrize("path", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_is_a_percent_notebook(path: Path):
    """Percent format without jupytext: a header, markdown cells, code cells."""
    text = path.read_text(encoding="utf-8")
    assert "format_name: percent" in text
    lines = text.splitlines()
    markdown = [ln for ln in lines if ln.startswith("# %% [markdown]")]
    code = [ln for ln in lines if ln.strip() == "# %%"]
    assert len(markdown) >= 3 and len(code) >= 4, (len(markdown), len(code))


@pytest.mark.parametrize("path", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_round_trips_through_jupytext(path: Path):
    jupytext = pytest.importorskip("jupytext", reason="jupytext not installed (pip install -e '.[test]')")
    text = path.read_text(encoding="utf-8")
    nb = jupytext.reads(text, fmt="py:percent")
    kinds = [c.cell_type for c in nb.cells]
    assert kinds.count("markdown") >= 3 and kinds.count("code") >= 4
    again = jupytext.reads(jupytext.writes(nb, fmt="py:percent"), fmt="py:percent")
    assert [c.source for c in again.cells] == [c.source for c in nb.cells]


def test_tremor_tutorial_against_yao2012(tmp_path):
    res = _run("tremor_yao2012", tmp_path)
    paper = paper_values()["yao2012"]
    for run in res["runs"].values():  # the paper's 5-Hz bursts set the tremor frequency
        for c in ("flexion", "deviation"):
            assert abs(run["metrics"][c]["dominant_frequency_hz"] - paper["tremor_frequency_hz"]) < 0.1
    lo, hi = paper["fig3_angle_axis_deg"]
    a0, a1 = res["runs"]["B = 1 N m s/rad"]["angle_range_deg"]
    assert lo <= a0 and a1 <= hi  # within Fig. 3's axis (measured -7.6 .. 27.4 deg)
    rms = list(res["rms_fe_by_damping_deg"].values())
    assert rms[0] > rms[1] > rms[2] > 0  # more damping, less tremor (measured 1.41, 0.42, 0.13 deg)
    assert all(abs(f - 5.0) < 0.1 for f in res["dominant_frequency_by_damping_hz"])


def test_emg_tutorial_against_the_paper_and_the_truth(tmp_path):
    res = _run("emg_driven_ceinms", tmp_path)
    lo, _ = paper_values()["emg"]["r_range"]
    assert res["held_out_trials"] == ["trial1", "trial2"]  # calibration trials left out
    assert res["held_out_r_mean"] >= lo  # measured 0.99996 (the paper: 0.89-0.99)
    assert max(res["rmse_Nm"].values()) < 0.4  # measured 0.035-0.041 N m (noise SD 0.05)
    assert max(res["strength_relative_error"]) < 0.05  # vs the known truth: measured 0.6 %
    h = res["hdemg"]
    assert h["n_units"] >= 3 and h["n_matched"] == h["n_units"]  # measured 6 of 6
    assert h["min_roa"] >= 0.9 and h["cst_r"] >= 0.9  # measured RoA 1.00, CST R 0.993


def test_static_opt_tutorial_against_monsabert2018(tmp_path):
    res = _run("static_opt_monsabert2018", tmp_path)
    assert res["solved"] == {"palm-down": res["n_frames"], "thumb-up": res["n_frames"]}
    # uniform PCSA scaling leaves the stress-objective optimum unchanged: measured 5.3e-9 N
    assert res["largest_pcsa_difference_N"] < 1e-6
    # Figs. 6-7: within the factor docs/static_opt.md states (measured 0.26x .. 2.95x)
    ratios = [ours / paper for paper, ours, _ in res["peaks"].values()]
    assert min(ratios) > 0.2 and max(ratios) < 3.5, ratios
    # geometry extremes vs the paper's Results: measured -43 % .. +10 %
    rel = [g["carpus"][1] / g["paper"][1] - 1 for g in res["geometry"].values()]
    assert max(abs(r) for r in rel) < 0.5, rel


def test_forward_tutorial_against_opensim(tmp_path, opensim_dir):
    res = _run("forward_opensim_model", tmp_path)
    assert res["max_error_vs_opensim_deg"] < 5e-3  # measured 7.0e-4 deg
    flex = res["final_flexion_by_ecrb_deg"]
    assert flex[0] > flex[1] > flex[2] and res["status"] == [0, 0, 0]  # more ECRB, more extension
    assert np.all(np.isfinite(res["monsabert_final_deg"]))
