"""OTBioLab+ ``.mat`` exports: the real file of issue 19, and exports written here."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.io import savemat

from carpus.emg.hdemg import read_hdemg
from carpus.emg.hdemg.otb_mat import is_otb_mat, read_otb_mat
from carpus.errors import FileFormatError
from hdemg_helpers import real_file

_PRE = "Biceps - MULTIPLE IN 1 (Channel 1->64) - GR08MM1305"


def _cell(strings):
    c = np.empty((len(strings), 1), dtype=object)
    for i, s in enumerate(strings):
        c[i, 0] = s
    return c


def _write_export(path, *, n=2000, shuffle=False, units="uV"):
    rng = np.random.default_rng(4)
    emg = rng.standard_normal((n, 64)) * 20.0
    dec = np.zeros((n, 2))
    dec[[100, 400, 900], 0] = 1
    dec[[50, 1500], 1] = 1
    force = np.linspace(0, 30, n)
    desc = ([f"{_PRE} ({k})[{units}]" for k in range(1, 65)]
            + [f"1 - 2 - Decomposition of {_PRE} (1)[a.u]", f"Decomposition of {_PRE} (1)[a.u]",
               "acquired data[ %(MVC)]"])
    cols = np.column_stack([emg, dec, force]).astype(np.float32)
    order = np.arange(cols.shape[1])
    if shuffle:
        order = np.random.default_rng(1).permutation(order)
    data = np.empty((1, 1), dtype=object)
    data[0, 0] = cols[:, order]
    time = np.empty((1, 1), dtype=object)
    time[0, 0] = (3.0 + np.arange(n) / 2048.0)[:, None]
    savemat(path, {"Data": data, "Description": _cell([desc[i] for i in order]),
                   "SamplingFrequency": np.array([[2048]], dtype=np.uint16), "Time": time})
    return emg, force


@pytest.mark.parametrize("shuffle", [False, True])
def test_export_written_here(tmp_path, shuffle):
    emg, force = _write_export(tmp_path / "a.mat", shuffle=shuffle)
    exp = read_otb_mat(tmp_path / "a.mat", reference_shift=0)
    rec = exp.recording
    assert rec.grids == ("Biceps",) and rec.layouts[0].name == "GR08MM1305"
    assert rec.sample_rate == 2048.0 and rec.t0 == 3.0
    # channels chosen and ordered by Description, not by column position; uV -> V
    np.testing.assert_allclose(rec.data, emg.astype(np.float32) * 1e-6, rtol=1e-6)
    np.testing.assert_allclose(exp.force, force.astype(np.float32))
    ref = exp.reference.units["Biceps"]
    np.testing.assert_allclose(ref[0], 3.0 + np.array([100, 400, 900]) / 2048.0)
    np.testing.assert_allclose(ref[1], 3.0 + np.array([50, 1500]) / 2048.0)
    shifted = read_otb_mat(tmp_path / "a.mat")          # openhdemg's ext_factor = 8
    np.testing.assert_allclose(shifted.reference.units["Biceps"][0], ref[0] - 8 / 2048.0)
    assert is_otb_mat(tmp_path / "a.mat")
    assert read_hdemg(tmp_path / "a.mat").grids == ("Biceps",)   # no sidecar needed


def test_export_in_mv_and_renamed(tmp_path):
    emg, _ = _write_export(tmp_path / "a.mat", units="mV")
    exp = read_otb_mat(tmp_path / "a.mat", grids=["CST_FLE"])
    assert exp.recording.grids == ("CST_FLE",)
    np.testing.assert_allclose(exp.recording.data, emg.astype(np.float32) * 1e-3, rtol=1e-6)
    assert tuple(exp.reference.units) == ("CST_FLE",)


def test_bad_exports(tmp_path):
    savemat(tmp_path / "x.mat", {"emg": np.zeros((10, 64))})
    with pytest.raises(FileFormatError, match="not an OTBioLab\\+ export"):
        read_otb_mat(tmp_path / "x.mat")
    with pytest.raises(FileFormatError, match="no sidecar x.json .*OTBioLab"):
        read_hdemg(tmp_path / "x.mat")
    data = np.empty((1, 1), dtype=object)
    data[0, 0] = np.zeros((10, 3))
    savemat(tmp_path / "y.mat", {"Data": data, "Description": _cell(["a", "b", "c"]),
                                 "SamplingFrequency": np.array([[2048]])})
    with pytest.raises(FileFormatError, match="no EMG column names a known grid layout"):
        read_otb_mat(tmp_path / "y.mat")
    savemat(tmp_path / "z.mat", {"Data": data, "Description": _cell(["a", "b"]),
                                 "SamplingFrequency": np.array([[2048]])})
    with pytest.raises(FileFormatError, match="3 columns but 'Description' names 2"):
        read_otb_mat(tmp_path / "z.mat")


def test_sidecar_error_is_wrapped_once(tmp_path):
    savemat(tmp_path / "a.mat", {"emg": np.zeros((64, 500)), "other": np.zeros((3, 3))})
    (tmp_path / "a.json").write_text(json.dumps({
        "sample_rate_hz": 2048, "variable": "nope",
        "grids": [{"name": "g", "layout": "GR08MM1305"}]}))
    with pytest.raises(FileFormatError) as info:
        read_hdemg(tmp_path / "a.mat")
    msg = str(info.value)
    assert "no 2-D variable 'nope'" in msg and "cannot read" not in msg
    assert msg.count("a.mat") == 1


def test_real_otb_export():
    exp = read_otb_mat(real_file())
    rec = exp.recording
    assert rec.grids == ("Vastus Lateralis",) and rec.n_channels == 64
    assert rec.sample_rate == 2048.0 and rec.n_samples == 66560 and rec.t0 == 7.0
    # README of the data: 5 reference units with 137, 154, 197, 293, 292 discharges
    assert [t.size for t in exp.reference.units["Vastus Lateralis"]] == [137, 154, 197, 293, 292]
    assert len(exp.reference_sources["Vastus Lateralis"]) == 5
    f = exp.force
    assert f is not None and 20 < f.max() < 30              # trapezoid to ~26 % MVC
    rms = np.sqrt(np.mean(rec.data ** 2, axis=0))
    assert np.all((rms > 1e-6) & (rms < 1e-3))              # tens of uV, in volts
    t = exp.reference.units["Vastus Lateralis"][0]
    assert rec.t0 <= t[0] and t[-1] <= rec.t0 + rec.duration
