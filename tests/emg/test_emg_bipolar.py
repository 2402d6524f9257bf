"""Bipolar surface EMG → envelopes → EMG-driven calibration, with the EMG in C3D files.

Truths: scipy's own frequency response (``sosfreqz``) of the Butterworth stages, the
closed-form envelope of a rectified sine (2A/π), the test's own scipy chain on the raw
channels that ezc3d reads, and the synthetic participant's known torque (held-out R).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from emg_helpers import small_subject
from scipy.signal import butter, sosfiltfilt, sosfreqz

from carpus.emg import EMGDrivenModel, default_parameters, load_subject
from carpus.emg.c3d import read_c3d_analogs, write_c3d_analogs
from carpus.emg.processing import (
    BipolarSettings,
    bandpass,
    bipolar_envelope,
    bipolar_sos,
    lowpass,
)
from carpus.emg.synthetic import write_bipolar_subject
from carpus.errors import CarpusError, FileFormatError

ezc3d = pytest.importorskip("ezc3d")
FS = 2000.0


def _steady_gain(y: np.ndarray, x: np.ndarray) -> float:
    """Amplitude ratio of two sinusoids over the middle half (away from the edges)."""
    k = slice(y.size // 4, 3 * y.size // 4)
    return float(np.sqrt(np.mean(y[k] ** 2) / np.mean(x[k] ** 2)))


@pytest.mark.parametrize("zero_phase", [True, False])
def test_filter_stages_match_scipy_frequency_response(zero_phase: bool) -> None:
    """A sine through each stage keeps |H(f)| (causal) or |H(f)|² (zero-phase), H from
    ``sosfreqz`` of scipy's Butterworth design, over the middle half of 8 s (the start-up
    transient excluded). Measured worst error 1.6e-13 on gains in [0, 1]; bound 1.5e-12."""
    t = np.arange(int(8 * FS)) / FS
    power = 2 if zero_phase else 1
    band = butter(4, (20.0, 450.0), btype="bandpass", fs=FS, output="sos")
    low = butter(4, 6.0, btype="low", fs=FS, output="sos")
    ours_band, ours_low = bipolar_sos(BipolarSettings(), FS)
    np.testing.assert_array_equal(ours_band, band)
    np.testing.assert_array_equal(ours_low, low)
    for f in (5.0, 15.0, 20.0, 60.0, 150.0, 450.0, 600.0):
        x = np.sin(2 * np.pi * f * t)
        h = abs(sosfreqz(band, worN=[f], fs=FS)[1][0]) ** power
        assert abs(_steady_gain(bandpass(x, FS, zero_phase=zero_phase), x) - h) < 1.5e-12, f
    for f in (1.0, 3.0, 6.0, 9.0, 20.0):
        x = np.sin(2 * np.pi * f * t)
        h = abs(sosfreqz(low, worN=[f], fs=FS)[1][0]) ** power
        y = lowpass(x, FS, cutoff=6.0, order=4, zero_phase=zero_phase)
        assert abs(_steady_gain(y, x) - h) < 1.5e-12, f
    # at the cut-offs: -3 dB one pass, -6 dB zero-phase (Butterworth)
    x = np.sin(2 * np.pi * 6.0 * t)
    y = lowpass(x, FS, cutoff=6.0, zero_phase=zero_phase)
    assert _steady_gain(y, x) == pytest.approx(0.5 ** (power / 2), abs=1e-12)


def test_envelope_of_a_sine_is_two_a_over_pi() -> None:
    """A 100 Hz sine of amplitude A gives the envelope A |H(100 Hz)|² × mean |sin| (the
    band-pass gain there is 1 - 4e-15); sampled 20 times a period, the mean of |sin| is
    cot(π/20)/10 = 0.63138 rather than 2/π. Its 200 Hz ripple is gone after the 6 Hz
    low-pass, to a measured relative 3.1e-7; bound 3e-6."""
    t = np.arange(int(4 * FS)) / FS
    band = butter(4, (20.0, 450.0), btype="bandpass", fs=FS, output="sos")
    gain = abs(sosfreqz(band, worN=[100.0], fs=FS)[1][0]) ** 2
    for a in (1e-4, 2e-3):
        env = bipolar_envelope(a * np.sin(2 * np.pi * 100.0 * t), FS)
        mid = env[env.size // 4: 3 * env.size // 4]
        np.testing.assert_allclose(mid, a * gain / (10 * np.tan(np.pi / 20)), rtol=3e-6)
    # zero-phase and causal agree in the steady state; the causal one lags a step
    step = np.where(t > 2.0, 1.0, 0.0) * np.sin(2 * np.pi * 100.0 * t)
    zp = bipolar_envelope(step, FS)
    ca = bipolar_envelope(step, FS, BipolarSettings(zero_phase=False))
    half = 1.0 / np.pi  # half of 2/π
    assert t[np.argmax(ca > half)] - t[np.argmax(zp > half)] > 0.02  # measured 0.078 s


def test_bad_filter_settings_are_named() -> None:
    x = np.random.default_rng(0).standard_normal(1000)
    with pytest.raises(CarpusError, match="Nyquist"):
        bipolar_envelope(x, 800.0)  # 450 Hz above the 400 Hz Nyquist frequency
    with pytest.raises(CarpusError, match="band"):
        BipolarSettings(band=(450.0, 20.0))
    with pytest.raises(CarpusError, match="normalisation"):
        BipolarSettings(normalisation="peak")
    y = x.copy()
    y[17] = np.nan
    with pytest.raises(CarpusError, match=r"sample \(17,\) is nan"):
        bipolar_envelope(y, FS)


def test_c3d_analog_round_trip_and_errors(tmp_path: Path) -> None:
    """ezc3d stores 32-bit floats: values come back to 1e-7 relative; labels, units and
    rate exactly."""
    rng = np.random.default_rng(1)
    ch = {"EMG_A": 1e-3 * rng.standard_normal(4000), "Torque": np.linspace(-2, 3, 4000)}
    p = write_c3d_analogs(tmp_path / "x.c3d", FS, ch, units=["V", "N.m"])
    rec = read_c3d_analogs(p)
    assert rec.labels == ("EMG_A", "Torque") and rec.units == ("V", "N.m")
    assert rec.rate == FS and rec.data.shape == (4000, 2)
    np.testing.assert_allclose(rec.channel("Torque"), ch["Torque"], rtol=2e-7, atol=1e-12)
    raw = ezc3d.c3d(str(p))  # ezc3d directly: the same numbers
    np.testing.assert_array_equal(rec.data.T, raw["data"]["analogs"][0])
    with pytest.raises(FileFormatError, match="no analog channel 'EMG_B'.*EMG_A, Torque"):
        rec.channel("EMG_B")
    (tmp_path / "bad.c3d").write_bytes(b"not a c3d file at all" * 30)
    with pytest.raises(FileFormatError, match="bad.c3d: not a readable C3D file"):
        read_c3d_analogs(tmp_path / "bad.c3d")
    with pytest.raises(CarpusError, match="no such C3D file"):
        read_c3d_analogs(tmp_path / "none.c3d")
    assert sorted(f.name for f in tmp_path.iterdir()) == ["bad.c3d", "x.c3d"]  # no temp left


@pytest.fixture(scope="module")
def bipolar_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("bipolar")
    write_bipolar_subject(small_subject(), folder, mvc=True)
    return folder


def _own_chain(x: np.ndarray) -> np.ndarray:
    """The envelope computed here with scipy alone (20-450 Hz, |.|, 6 Hz, zero-phase)."""
    band = butter(4, (20.0, 450.0), btype="bandpass", fs=FS, output="sos")
    low = butter(4, 6.0, btype="low", fs=FS, output="sos")
    y = sosfiltfilt(low, np.abs(sosfiltfilt(band, x, padlen=27)), padlen=15)
    return np.maximum(y, 0.0)


def test_c3d_subject_excitation_is_the_mvc_normalised_envelope(bipolar_folder: Path) -> None:
    """load_subject's excitation of a C3D trial = the test's own scipy envelope of the raw
    channel (read with ezc3d directly) / its own maximum over mvc.c3d, at the model grid.
    Measured difference 0 (the same scipy calls); bound 1e-12. The torque and angle
    channels arrive on the 100 Hz grid (measured 0.07-0.11 N m from the truth: the 40 Hz
    anti-alias filter on the 0.05 N m noise)."""
    sub = load_subject(bipolar_folder)
    truth = small_subject()
    mvc = ezc3d.c3d(str(bipolar_folder / "mvc.c3d"))["data"]["analogs"][0]
    for j, g in enumerate(sub.mapping.group_names):
        label = {"CST_FLE": "EMG_FLE", "CST_EXT": "EMG_EXT"}[g]
        k = ["EMG_FLE", "EMG_EXT"].index(label)
        peak = _own_chain(mvc[k]).max()
        for tr, tr0 in zip(sub.trials, truth.trials, strict=True):
            raw = ezc3d.c3d(str(bipolar_folder / f"{tr.name}.c3d"))["data"]["analogs"][0]
            env = _own_chain(raw[k]) / peak
            t_emg = np.arange(env.size) / FS
            expected = np.clip(np.interp(tr.time, t_emg, env), 0.0, 1.0)
            np.testing.assert_allclose(tr.excitation[:, j], expected, rtol=0, atol=1e-12)
            assert tr.time.size == tr0.time.size
            # the EMG amplitude follows the excitation it was made from
            assert np.corrcoef(tr.excitation[:, j], tr0.excitation[:, j])[0, 1] > 0.95  # 0.984+
    for tr, tr0 in zip(sub.trials, truth.trials, strict=True):
        assert np.max(np.abs(tr.torque - tr0.torque)) < 0.5  # measured 0.07-0.11 N m
        # measured up to 3.4e-3 rad at the last frame (the written channel is held constant
        # past the last model frame, and the anti-alias filter sees that corner), <= 1e-3
        # elsewhere
        np.testing.assert_allclose(tr.kinematics.angle, tr0.kinematics.angle, atol=5e-3)


def test_bipolar_envelopes_calibrate_and_predict_held_out_torque(bipolar_folder: Path,
                                                                tmp_path: Path) -> None:
    """Synthetic participant → raw bipolar EMG (modulated noise carrier) in C3D files →
    envelopes (normalised to the trials' maximum) → fast calibration from the default
    parameters on trials 3-4 → held-out R on trials 1-2. Measured R 0.998 and 0.997
    (25 Levenberg-Marquardt iterations, 6 s); the issue's bound 0.95, and 0.97 (1 - R
    ten times the measured)."""
    info = json.loads((bipolar_folder / "subject.json").read_text())
    info["c3d"]["normalisation"] = "max"
    del info["c3d"]["mvc_trials"]
    folder = tmp_path / "max"
    folder.mkdir()
    for f in bipolar_folder.glob("trial*.c3d"):
        (folder / f.name).symlink_to(f)
    (folder / "subject.json").write_text(json.dumps(info))
    sub = load_subject(folder)
    assert sub.normalisation.shape == (2,)
    for j in range(2):  # normalised to the trials' maximum: the largest excitation is 1
        assert max(tr.excitation[:, j].max() for tr in sub.trials) == pytest.approx(1.0)
    model = EMGDrivenModel(parameters=default_parameters(), mapping=sub.mapping, n_starts=1,
                           max_evaluations=25).fit(sub.trials[2:4])
    assert model.objective_ < 0.3 * model.initial_objective_  # measured 0.104 -> 0.013
    for tr in sub.trials[:2]:
        ev = model.evaluate(tr)
        assert ev.n_cycles >= 2
        assert ev.r >= 0.95, f"{tr.name}: R {ev.r:.4f}"
        assert ev.r >= 0.97, f"{tr.name}: R {ev.r:.4f}"
        assert ev.rmse < 0.1 * np.ptp(tr.torque)  # measured 2.1-2.8 %


def test_subject_json_c3d_section_errors(bipolar_folder: Path, tmp_path: Path) -> None:
    info = json.loads((bipolar_folder / "subject.json").read_text())

    def load(doc: dict) -> None:
        d = tmp_path / "s"
        d.mkdir(exist_ok=True)
        (d / "subject.json").write_text(json.dumps(doc))
        for f in bipolar_folder.glob("*.c3d"):
            if not (d / f.name).exists():
                (d / f.name).symlink_to(f)
        load_subject(d)

    bad = json.loads(json.dumps(info))
    del bad["c3d"]["channels"]["CST_EXT"]
    with pytest.raises(FileFormatError, match=r"field c3d.channels: no channel for group\(s\) CST_EXT; got \{'CST_FLE'"):
        load(bad)
    bad = json.loads(json.dumps(info))
    bad["c3d"]["band_hz"] = [450, 20]
    with pytest.raises(FileFormatError, match=r"field c3d.band_hz: must be \[low, high\]"):
        load(bad)
    bad = json.loads(json.dumps(info))
    bad["c3d"]["channels"]["CST_EXT"] = "EMG_XYZ"
    with pytest.raises(FileFormatError, match="trial1.c3d: no analog EMG channel 'EMG_XYZ'"):
        load(bad)
    bad = json.loads(json.dumps(info))
    del bad["c3d"]["angle_unit"]
    with pytest.raises(FileFormatError, match="angle_channel needs angle_unit"):
        load(bad)
    bad = json.loads(json.dumps(info))
    bad["c3d"]["angle_unit"] = "rad"  # degrees read as radians: refused
    with pytest.raises(FileFormatError, match="beyond ±180 deg"):
        load(bad)
    bad = json.loads(json.dumps(info))
    bad["trials"][0]["c3d"] = "missing.c3d"
    with pytest.raises(CarpusError, match="trial trial1: no such C3D file"):
        load(bad)
    bad = json.loads(json.dumps(info))
    del bad["c3d"]
    with pytest.raises(FileFormatError, match=r"field trials\[0\].c3d: trial 'trial1' names a C3D file but"):
        load(bad)
