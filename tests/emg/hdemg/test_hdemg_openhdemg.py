"""openhdemg's JSON emgfile: a file laid out as openhdemg's save_json_emgfile writes it,
and carpus's writer read back."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest

from carpus.emg.hdemg import as_recording
from carpus.emg.hdemg.decompose import DecompositionResult, MotorUnit
from carpus.emg.hdemg.openhdemg_json import read_openhdemg, write_openhdemg
from carpus.errors import FileFormatError

N = 600


def _split(a):
    a = np.asarray(a)
    if a.ndim == 1:
        a = a[:, None]
    return json.dumps({"columns": list(range(a.shape[1])), "index": list(range(a.shape[0])),
                       "data": a.tolist()})


def _openhdemg_file(path, emg_uv, pulses, ipts, sil, ref):
    # the layout of openhdemg.library.openfiles.save_json_emgfile (>= 0.1.0): every value
    # a JSON string, DataFrames as to_json(orient="split"), gzip-compressed
    binary = np.zeros((N, len(pulses)), dtype=int)
    for j, k in enumerate(pulses):
        binary[k[k < N], j] = 1
    doc = {"SOURCE": json.dumps("OTB"), "FILENAME": json.dumps("x.mat"),
           "RAW_SIGNAL": _split(emg_uv), "REF_SIGNAL": _split(ref),
           "ACCURACY": _split(np.array(sil)[:, None]), "IPTS": _split(ipts),
           "MUPULSES": json.dumps([list(map(int, k)) for k in pulses]),
           "FSAMP": json.dumps(2048.0), "IED": json.dumps(8.0), "EMG_LENGTH": json.dumps(N),
           "NUMBER_OF_MUS": json.dumps(len(pulses)), "BINARY_MUS_FIRING": _split(binary),
           "EXTRAS": json.dumps({"columns": [], "index": [], "data": []})}
    with gzip.open(path, "wt", encoding="utf-8", compresslevel=4) as fh:
        json.dump(doc, fh)


def test_reads_the_openhdemg_layout(tmp_path):
    rng = np.random.default_rng(0)
    emg = rng.standard_normal((N, 64)) * 50.0
    pulses = [np.array([10, 200, 390]), np.array([55, 300])]
    ipts = rng.random((N, 2))
    ref = np.linspace(0, 20, N)
    _openhdemg_file(tmp_path / "f.json", emg, pulses, ipts, [0.93, 0.88], ref)
    f = read_openhdemg(tmp_path / "f.json", grid="VL")
    assert f.source == "OTB" and f.ied_mm == 8.0
    assert f.recording.grids == ("VL",) and f.recording.layouts[0].name == "GR08MM1305"
    np.testing.assert_allclose(f.recording.data, emg * 1e-6)
    np.testing.assert_allclose(f.discharges.units["VL"][0], pulses[0] / 2048.0)
    np.testing.assert_allclose(f.discharges.units["VL"][1], pulses[1] / 2048.0)
    np.testing.assert_allclose(f.sources, ipts.T)
    np.testing.assert_allclose(f.sil, [0.93, 0.88])
    np.testing.assert_allclose(f.ref_signal, ref)


def test_carpus_writer_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    rec = as_recording(rng.standard_normal((N, 64)) * 1e-5, 2048.0, grids=("CST_FLE",))
    units = []
    for j, k in enumerate((np.array([5, 100, 250, 400]), np.array([33, 333]))):
        src = rng.random(N).astype(np.float32)
        units.append(MotorUnit(grid="CST_FLE", samples=k, times=k / 2048.0, sil=0.9 + 0.01 * j,
                               pnr=25.0, rate=10.0, cov=0.1, source=src,
                               muap=np.zeros((10, 64))))
    dec = DecompositionResult(units=tuple(units), grids=("CST_FLE",), sample_rate=2048.0,
                        n_samples=N)
    ref = np.sin(np.arange(N) / 50.0)
    path = write_openhdemg(tmp_path / "c.json", rec, dec, ref_signal=ref)
    assert path.read_bytes()[:2] == b"\x1f\x8b"                   # gzip, as openhdemg
    doc = json.loads(gzip.decompress(path.read_bytes()))
    assert json.loads(doc["SOURCE"]) == "CUSTOMCSV" and json.loads(doc["NUMBER_OF_MUS"]) == 2
    assert set(doc) >= {"RAW_SIGNAL", "REF_SIGNAL", "ACCURACY", "IPTS", "MUPULSES", "FSAMP",
                        "IED", "EMG_LENGTH", "BINARY_MUS_FIRING", "EXTRAS"}
    back = read_openhdemg(path, grid="CST_FLE")
    np.testing.assert_allclose(back.recording.data, rec.data, rtol=1e-12)
    for u, t in zip(units, back.discharges.units["CST_FLE"], strict=True):
        np.testing.assert_allclose(t, u.times)
    np.testing.assert_allclose(back.sources, np.stack([u.source for u in units]), rtol=1e-6)
    np.testing.assert_allclose(back.sil, [0.9, 0.91])
    np.testing.assert_allclose(back.ref_signal, ref)
    binary = np.array(json.loads(doc["BINARY_MUS_FIRING"])["data"])
    assert binary.shape == (N, 2) and binary.sum() == 6 and binary[100, 0] == 1


def test_bad_openhdemg_files(tmp_path):
    (tmp_path / "a.json").write_text("[1, 2]")
    with pytest.raises(FileFormatError, match="JSON object"):
        read_openhdemg(tmp_path / "a.json")
    (tmp_path / "b.json").write_text(json.dumps({"SOURCE": json.dumps("OTB_REFSIG")}))
    with pytest.raises(FileFormatError, match="only a reference signal"):
        read_openhdemg(tmp_path / "b.json")
    (tmp_path / "c.json").write_bytes(b"\x1f\x8bnot gzip")
    with pytest.raises(FileFormatError, match="not an openhdemg JSON"):
        read_openhdemg(tmp_path / "c.json")
    emg = np.zeros((N, 64))
    _openhdemg_file(tmp_path / "d.json", emg, [np.array([10, N + 5])], np.zeros((N, 1)),
                    [0.9], np.zeros(N))
    with pytest.raises(FileFormatError, match="MUPULSES\\[0\\] has samples outside"):
        read_openhdemg(tmp_path / "d.json")
