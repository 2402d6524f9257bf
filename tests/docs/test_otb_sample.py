"""The shipped synthetic HD-EMG sample ``examples/data/hdemg_sample.otb+`` (issue 16): the
``.otb+`` reader reads it back as the generator made it (independent truth: the generator
rerun from the same settings), and the file is small and labelled synthetic."""

from __future__ import annotations

import importlib.util
import tarfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import carpus.emg.hdemg as hd

DATA = Path(__file__).resolve().parents[2] / "examples" / "data"
SAMPLE = DATA / "hdemg_sample.otb+"


@pytest.fixture(scope="module")
def maker():
    spec = importlib.util.spec_from_file_location("make_samples", DATA / "make_samples.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_sample_is_small_and_labelled_synthetic():
    assert SAMPLE.stat().st_size < 300_000  # measured 286 720 bytes
    with tarfile.open(SAMPLE) as tar:
        assert sorted(tar.getnames()) == ["hdemg_sample.sig", "hdemg_sample.xml", "patient.xml"]
        root = ET.fromstring(tar.extractfile("hdemg_sample.xml").read())
    assert "SYNTHETIC" in root.get("Description", "")
    assert {c.get("Muscle") for c in root.iter("Channel") if c.get("ID") == "GR10MM0804"} == {"SYNTHETIC"}


def test_reader_reads_the_generator_signal_back(maker):
    rec = hd.read_hdemg(SAMPLE)
    assert rec.data.shape == (4096, 32) and rec.sample_rate == 2048.0  # 2 s, 32 channels
    assert rec.layouts[0].name == "GR10MM0804" and rec.meta["device"] == "QUATTROCENTO"
    truth = hd.generate(hd.GeneratorSettings(**maker.OTB_SAMPLE_SETTINGS)).recording
    lsb = 5.0 / 2 ** 16 / 150.0  # V per count: QUATTROCENTO range / 16 bits / adapter gain
    err = np.abs(rec.data - truth.data).max()
    assert err <= 0.5 * lsb * (1 + 1e-9), err / lsb  # rounding only: measured 0.5 count
    assert np.abs(truth.data).max() > 500 * lsb  # the signal spans many counts (measured 1172)


def test_ramp_channel_is_in_the_file_but_not_in_the_recording():
    with tarfile.open(SAMPLE) as tar:
        raw = np.frombuffer(tar.extractfile("hdemg_sample.sig").read(), dtype="<i2").reshape(-1, 33)
    np.testing.assert_array_equal(raw[:, 32], np.arange(4096))


def test_sample_decomposes(maker):
    """The 2-s sample gives motor units that match the generator's true ones."""
    rec = hd.read_hdemg(SAMPLE)
    syn = hd.generate(hd.GeneratorSettings(**maker.OTB_SAMPLE_SETTINGS))
    dec = hd.decompose(rec, hd.DecompositionSettings(iterations=30))
    assert len(dec.units) >= 3  # measured 6
    m = hd.match_units(syn.discharges.units["CST_FLE"], [u.times for u in dec.grid_units("grid1")], 2048)
    assert m.n_matched == len(dec.units)  # no false unit (measured: 6 of 6)
    roa = m.roa[np.arange(len(dec.units)), m.true_index]
    assert roa.min() >= 0.9, roa  # measured RoA 1.00 for all 6
