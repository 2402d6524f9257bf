"""The run report: the papers' values beside carpus's, embedded figures, strict handling
of what it reads, named errors."""

from __future__ import annotations

import base64
import json
import re

import pytest

from carpus.errors import CarpusError
from carpus.plot.report import paper_rows, paper_values, report_html, report_sections, write_report


def _png(path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1], [0, 1])
    fig.savefig(path)
    plt.close(fig)


def test_reference_values_are_the_demo_s_and_name_their_sources():
    from carpus.cli.demo import PAPER_GEOMETRY

    ref = paper_values()
    geo = {k: (v["muscle"], v["value"]) for k, v in ref["monsabert2018"]["geometry_mm"].items()}
    assert geo == PAPER_GEOMETRY
    assert ref["emg"]["r_range"] == [0.89, 0.99]
    assert ref["yao2012"]["fig3_angle_axis_deg"] == [-20.0, 50.0]
    assert ref["yao2012"]["fig4_acceleration_axis_deg_s2"] == [-300.0, 400.0]
    for block in ("monsabert2018", "yao2012", "emg"):
        assert "2018" in ref[block]["source"] or "2012" in ref[block]["source"] \
            or "spec" in ref[block]["source"]


def test_static_opt_folder_sets_figs_6_7_beside_carpus(tmp_path):
    run = tmp_path / "palm-down"
    run.mkdir()
    (run / "jrf.sto").write_text("x\n")
    summary = {"frames": 101, "muscles": {"FCU": {"peak_force_N": 125.2, "peak_time_s": 0.75},
                                          "ECRL": {"peak_force_N": 45.0, "peak_time_s": 0.7}},
               "settings": {"posture": "palm-down"}}
    (run / "summary.json").write_text(json.dumps(summary))
    _png(run / "forces.png")
    (sec,) = report_sections(tmp_path)
    assert sec.workflow == "static-opt" and sec.figures == ("palm-down/forces.png",)
    rows = {r[0]: r for r in sec.paper}
    fcu = rows["palm-down: FCU at 0.75 s (co-contraction)"]
    assert fcu[1] == "62.6 N (0.75 s)" and fcu[3] == f"{125.2 / 62.6:.2f}×"  # 2.00x
    assert rows["palm-down: ECRL peak"][3] == f"{45.0 / 90.0:.2f}×"
    assert rows["palm-down: FCR peak"][2] == "—"  # not in this summary
    page = report_html(tmp_path)
    assert not re.search(r"""<(script|img|link)[^>]+(src|href)=["']https?:""", page)
    imgs = re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", page)
    assert len(imgs) == 1 and base64.b64decode(imgs[0])[:4] == b"\x89PNG"
    assert "Settings" in page and "Report written with" in page and "numpy" in page


def test_emg_and_tremor_rows_and_non_strict_json_is_flagged(tmp_path):
    emg = {"participant_average": {"n_trials": 1, "r_mean": 0.93, "include_calibration": False},
           "trials": [{"trial": "trial1", "r": 0.93, "role": "held-out"},
                      {"trial": "trial3", "r": None, "status": "excluded",
                       "reason": "no complete cycle", "role": "held-out"}]}
    rows = paper_rows("emg-predict", "emg", emg)
    assert rows[0][1] == "0.89–0.99 (per participant)" and rows[0][2] == "0.9300"
    assert rows[2][2] == "excluded: no complete cycle"
    tremor = tmp_path / "tremor"
    tremor.mkdir()
    (tremor / "tremor.sto").write_text("x\n")
    # an old run's summary with a bare NaN: read as missing, and the page says so
    (tremor / "summary.json").write_text('{"flexion": {"range_deg": [-10.0, 60.0], '
                                         '"dominant_frequency_hz": 5.0, "rms_deg": NaN}}')
    (sec,) = report_sections(tmp_path)
    assert sec.workflow == "tremor" and "bare NaN" in sec.notes[0]
    rows = {r[0]: r for r in sec.paper}
    assert rows["flexion angle range (deg)"][3] == "outside the axis"  # 60 > 50
    assert rows["flexion dominant frequency"][1:3] == ("5 Hz", "5.00 Hz")


def test_errors_name_the_folder(tmp_path):
    with pytest.raises(CarpusError, match="no such folder"):
        report_sections(tmp_path / "missing")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(CarpusError, match="no results to report"):
        write_report(tmp_path, tmp_path / "r.html")
    assert not (tmp_path / "r.html").exists()
