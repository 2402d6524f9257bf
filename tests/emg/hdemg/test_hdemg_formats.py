"""HD-EMG files: generic arrays + JSON sidecar, and an .otb+ archive built here."""

from __future__ import annotations

import io
import json
import tarfile

import numpy as np
import pytest
from scipy.io import savemat

from carpus.emg.hdemg import as_recording, read_hdemg, read_otb_plus, write_hdemg
from carpus.errors import CarpusError, FileFormatError


def _rec(n=300, grids=2):
    x = np.random.default_rng(0).standard_normal((n, 64 * grids)) * 1e-5
    return as_recording(x, 2048.0, grids=tuple(f"g{i}" for i in range(grids)))


def test_npy_and_csv_round_trip(tmp_path):
    rec = _rec()
    for suffix in (".npy", ".csv"):
        files = write_hdemg(rec, tmp_path / f"r{suffix}")
        assert files[1].suffix == ".json"
        back = read_hdemg(files[0])
        assert back.grids == rec.grids and back.sample_rate == 2048.0
        assert back.layouts[0].name == "GR08MM1305"
        np.testing.assert_allclose(back.data, rec.data, rtol=1e-8 if suffix == ".csv" else 0)


def test_mat_with_sidecar_and_units(tmp_path):
    x = np.random.default_rng(1).standard_normal((64, 500))      # channels x samples, mV
    savemat(tmp_path / "a.mat", {"emg": x, "fsamp": np.array([[2048]])})
    (tmp_path / "a.json").write_text(json.dumps({
        "sample_rate_hz": 2048, "units": "mV", "variable": "emg",
        "grids": [{"name": "CST_FLE", "layout": "GR08MM1305"}]}))
    rec = read_hdemg(tmp_path / "a.mat")
    assert rec.data.shape == (500, 64)
    np.testing.assert_allclose(rec.data, x.T * 1e-3)


def test_bad_files(tmp_path):
    rec = _rec(grids=1)
    write_hdemg(rec, tmp_path / "r.npy")
    side = tmp_path / "r.json"
    meta = json.loads(side.read_text())
    meta["grids"][0]["layout"] = "GR99MM0101"
    side.write_text(json.dumps(meta))
    with pytest.raises(FileFormatError, match="unknown grid layout 'GR99MM0101'"):
        read_hdemg(tmp_path / "r.npy")
    meta["grids"][0]["layout"] = "GR10MM0808"
    meta["grids"].append({"name": "b", "layout": "GR10MM0804"})
    side.write_text(json.dumps(meta))
    with pytest.raises(FileFormatError, match="96"):
        read_hdemg(tmp_path / "r.npy")
    side.unlink()
    with pytest.raises(FileFormatError, match="no sidecar"):
        read_hdemg(tmp_path / "r.npy")
    with pytest.raises(CarpusError, match="does not fit"):
        as_recording(np.zeros((10, 63)), 2048.0)


def _otb(path, raw: np.ndarray, *, bits=16, grid_id="GR08MM1305", gain=150.0,
         device="QUATTROCENTO", channel_gain=1.0):
    """Write a minimal .otb+ archive: one 64-ch grid on adapter 1, 2 AUX channels, with the
    ``<Device Name=...>`` header of ``device``."""
    n_ch = raw.shape[1]
    chans = "".join(f'<Channel Index="{i}" ID="{grid_id}" Gain="{channel_gain}"/>'
                    for i in range(64))
    xml = (f'<Device Name="{device}" SampleFrequency="2048" DeviceTotalChannels="{n_ch}" '
           f'ad_bits="{bits}"><Channels>'
           f'<Adapter ID="AdapterLP" Gain="{gain}" ChannelStartIndex="0" HighPassFilter="10" '
           f'LowPassFilter="500">{chans}</Adapter>'
           '<Adapter ID="AdapterControl" Gain="1" ChannelStartIndex="64">'
           '<Channel Index="0" ID="AUX Acc"/><Channel Index="1" ID="BufferChannel"/></Adapter>'
           '</Channels></Device>')
    if bits == 16:
        payload = raw.astype("<i2").tobytes()
    else:
        v = raw.astype(np.int64).ravel() & 0xFFFFFF
        payload = np.stack([v & 0xFF, (v >> 8) & 0xFF, (v >> 16) & 0xFF], axis=1) \
            .astype(np.uint8).tobytes()
    with tarfile.open(path, "w") as tar:
        for name, data in (("abc.sig", payload), ("abc.xml", xml.encode()),
                           ("patient.xml", b"<patient><name>x</name></patient>")):
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))


@pytest.mark.parametrize("bits", [16, 24])
def test_otb_plus(tmp_path, bits):
    rng = np.random.default_rng(3)
    top = 2 ** (bits - 1) - 1
    raw = rng.integers(-top, top, size=(400, 66))
    _otb(tmp_path / "rec.otb+", raw, bits=bits)
    rec = read_hdemg(tmp_path / "rec.otb+")
    assert rec.grids == ("grid1",) and rec.data.shape == (400, 64)
    assert rec.layouts[0].name == "GR08MM1305" and rec.sample_rate == 2048.0
    # QUATTROCENTO: 5 V ADC range, the adapter gain only (OT's conversion script)
    np.testing.assert_allclose(rec.data, raw[:, :64] * 5.0 / 2 ** bits / 150.0)
    named = read_otb_plus(tmp_path / "rec.otb+", grids=("CST_FLE",))
    assert named.grids == ("CST_FLE",)


@pytest.mark.parametrize(("device", "volts", "bits", "gain"), [
    ("QUATTROCENTO", 5.0, 16, 150.0), ("QUATTRO", 5.0, 16, 150.0), ("DUE", 5.0, 16, 200.0),
    ("DUE+", 3.3, 16, 202.0), ("QUATTRO+", 3.3, 16, 202.0),
    ("SESSANTAQUATTRO", 4.8, 24, 256.0), ("MUOVI", 4.8, 16, 256.0)])
def test_otb_plus_conversion_per_device(tmp_path, device, volts, bits, gain):
    rng = np.random.default_rng(5)
    raw = rng.integers(-3000, 3000, size=(200, 66))
    # a channel gain in the header is not applied: the vendor divides by the adapter's
    _otb(tmp_path / "d.otb+", raw, bits=bits, gain=gain, device=device, channel_gain=2.0)
    rec = read_otb_plus(tmp_path / "d.otb+")
    np.testing.assert_allclose(rec.data, raw[:, :64] * volts / 2 ** bits / gain, rtol=1e-12)
    assert rec.meta["adc_range_V"] == volts and rec.meta["device"] == device


def test_otb_plus_unknown_device(tmp_path):
    raw = np.ones((20, 66))
    _otb(tmp_path / "x.otb+", raw, device="SYNCSTATION")
    with pytest.raises(FileFormatError, match="unknown OT Bioelettronica device 'SYNCSTATION'"):
        read_otb_plus(tmp_path / "x.otb+")
    rec = read_otb_plus(tmp_path / "x.otb+", adc_range=5.0)
    np.testing.assert_allclose(rec.data, 5.0 / 2 ** 16 / 150.0)


def test_otb_plus_errors(tmp_path):
    raw = np.zeros((10, 66))
    _otb(tmp_path / "u.otb+", raw, grid_id="ELSCH064")
    with pytest.raises(FileFormatError, match="unknown grid layout 'ELSCH064'"):
        read_hdemg(tmp_path / "u.otb+")
    (tmp_path / "bad.otb+").write_bytes(b"not a tar")
    with pytest.raises(FileFormatError, match="not a readable"):
        read_hdemg(tmp_path / "bad.otb+")
