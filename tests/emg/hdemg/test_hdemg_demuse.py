"""DEMUSE and MUedit .mat decompositions written here in each tool's layout."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.io import savemat

from carpus.emg.hdemg.demuse import read_decomposition_mat
from carpus.errors import FileFormatError


def _cell(arrays, shape=None):
    c = np.empty(shape or (1, len(arrays)), dtype=object)
    for i, a in enumerate(arrays):
        c.flat[i] = np.asarray(a, dtype=np.float64).reshape(1, -1)
    return c


def test_demuse_layout(tmp_path):
    pulses = [[11, 211, 411], [51, 301]]                      # 1-based, MATLAB
    savemat(tmp_path / "d.mat", {"MUPulses": _cell(pulses), "fsamp": np.array([[2048.0]]),
                                 "IPTs": np.zeros((2, 500)), "IED": np.array([[8]])})
    d = read_decomposition_mat(tmp_path / "d.mat", grids=["VL"])
    assert d.groups == ("VL",) and d.n_units("VL") == 2
    np.testing.assert_allclose(d.units["VL"][0], (np.array(pulses[0]) - 1) / 2048.0)
    np.testing.assert_allclose(d.units["VL"][1], (np.array(pulses[1]) - 1) / 2048.0)


def test_muedit_layout_and_edited_result(tmp_path):
    dis = _cell([[3, 103, 203], [7, 77], [1, 50, 99], [10, 20, 30]], shape=(2, 2))
    signal = {"fsamp": np.array([[2000.0]]), "Dischargetimes": dis}
    savemat(tmp_path / "m.mat", {"signal": signal})
    d = read_decomposition_mat(tmp_path / "m.mat")
    assert d.groups == ("grid1", "grid2") and d.n_units("grid1") == 2
    np.testing.assert_allclose(d.units["grid1"][0], np.array([2, 102, 202]) / 2000.0)
    edited = _cell([[3, 103], [7], [1], [10, 20]], shape=(2, 2))
    savemat(tmp_path / "e.mat", {"signal": signal, "edition": {"Distimeclean": edited}})
    e = read_decomposition_mat(tmp_path / "e.mat")
    np.testing.assert_allclose(e.units["grid1"][0], np.array([2, 102]) / 2000.0)


def test_bad_decomposition_files(tmp_path):
    savemat(tmp_path / "x.mat", {"emg": np.zeros((3, 3))})
    with pytest.raises(FileFormatError, match="neither a DEMUSE"):
        read_decomposition_mat(tmp_path / "x.mat")
    savemat(tmp_path / "y.mat", {"MUPulses": _cell([[0, 5]]), "fsamp": np.array([[2048.0]])})
    with pytest.raises(FileFormatError, match="1-based"):
        read_decomposition_mat(tmp_path / "y.mat")
    savemat(tmp_path / "z.mat", {"MUPulses": _cell([[1, 5]])})
    with pytest.raises(FileFormatError, match="fsamp"):
        read_decomposition_mat(tmp_path / "z.mat")
