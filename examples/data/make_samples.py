"""Write the sample files the docs use (``python examples/data/make_samples.py``).

Deterministic; the files are committed, and ``tests/docs/test_docs_run.py`` checks
that this script reproduces them. Each file is small (a few kB):

* ``wrist_sweep.mot``: 1 s at 50 Hz, ``flexion`` = 60 sin(2 pi t) deg and ``deviation``
  = 10 sin(2 pi t) deg (within monsabert2018's -90..90 and -30..40 deg), OpenSim
  ``Coordinates`` storage with ``inDegrees=yes``: for ``carpus static-opt --motion`` and
  ``carpus view --motion``.
* ``pcsa.csv``: PCSAs (cm^2) for ``carpus compare-datasets --variant pcsa=FILE``: an
  illustration, monsabert2018's own PCSAs times 1.1 (a 10 % stronger participant), not
  literature data.
* ``controls.sto``: 2 s at 100 Hz of excitations (0..1) for ``carpus simulate
  --controls``: ECRB and FCU ramp from 0.01 to 0.3 over the first second and hold, the
  other monsabert2018 muscles at 0.01.
* ``pw.csv``: 2 s of FES pulse widths (us) for ``carpus tremor --pw-file``: ECRB and
  FCU alternate 300 us in 5-Hz anti-phase square bursts, sampled every 10 ms.
* ``hdemg_sample.otb+``: **synthetic** HD-EMG in OT Bioelettronica's ``.otb+`` layout
  (:func:`write_otb_sample`; README.md beside it cites the layout): 2 s at 2048 Hz of one
  32-channel GR10MM0804 grid (8 x 4, 10 mm) from carpus's own generator
  (:data:`OTB_SAMPLE_SETTINGS`), 16-bit, QUATTROCENTO conversion (5 V range, adapter gain
  150), 287 kB: for ``carpus hdemg decompose`` and ``read_hdemg``.
"""

from __future__ import annotations

import io
import tarfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
#: The generator settings of ``hdemg_sample.otb+`` (carpus.emg.hdemg.GeneratorSettings
#: keywords): one 32-channel grid, 12 motor units at 50 % excitation, 20 dB SNR, MUAPs
#: scaled to surface-EMG amplitudes (peaks ~0.6 mV) so that the 16-bit steps (0.51 uV)
#: stay below the noise (2 uV SD).
OTB_SAMPLE_SETTINGS = {"duration": 2.0, "groups": ("CST_FLE",), "layout": "GR10MM0804",
                       "n_units": 12, "level": 0.5, "snr_db": 20.0, "amplitude": 200e-6,
                       "seed": 3}
#: QUATTROCENTO: ADC range (V), bits, the adapter's gain (OT's conversion rule).
OTB_SAMPLE_DEVICE = {"name": "QUATTROCENTO", "range_v": 5.0, "ad_bits": 16, "gain": 150.0}


def write_samples(folder: Path = HERE) -> list[Path]:
    """Write the four sample files into ``folder``; returns their paths."""
    import carpus
    from carpus.io import table_from_arrays, write_table

    folder = Path(folder)
    model = carpus.load_model("monsabert2018")
    t = np.round(np.arange(51) / 50.0, 6)
    wave = np.sin(2 * np.pi * t)
    sweep = table_from_arrays(t, {"flexion": np.round(60.0 * wave, 6), "deviation": np.round(10.0 * wave, 6)},
                              name="Coordinates", in_degrees=True)
    out = [write_table(sweep, folder / "wrist_sweep.mot")]

    lines = ["# illustration: monsabert2018's PCSAs x 1.1 (examples/data/make_samples.py), not literature data",
             "muscle,pcsa_cm2"]
    lines += [f"{m},{round(float(p) * 1e4 * 1.1, 4)}" for m, p in zip(model.muscle_names, model.pcsa, strict=True)]
    (folder / "pcsa.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    out.append(folder / "pcsa.csv")

    tc = np.round(np.arange(201) / 100.0, 6)
    ramp = np.round(0.01 + 0.29 * np.clip(tc, 0.0, 1.0), 6)
    cols = {m: (ramp if m in ("ECRB", "FCU") else np.full_like(tc, 0.01)) for m in model.muscle_names}
    out.append(write_table(table_from_arrays(tc, cols, name="Controls"), folder / "controls.sto"))

    tp = np.round(np.arange(201) / 100.0, 6)
    ext_on = (np.floor(tp * 5.0 * 2.0) % 2) == 0  # first half of each 200-ms period
    pw = table_from_arrays(tp, {"ECRB": np.where(ext_on, 300.0, 0.0), "FCU": np.where(ext_on, 0.0, 300.0)})
    out.append(write_table(pw, folder / "pw.csv"))
    out.append(write_otb_sample(folder / "hdemg_sample.otb+"))
    return out


def otb_sample_raw() -> np.ndarray:
    """The integer samples of ``hdemg_sample.otb+``: (n_samples, 33) int16, the 32 EMG
    channels (the generator's volts / LSB, rounded) then a ramp (sample counter) channel."""
    import carpus.emg.hdemg as hd

    syn = hd.generate(hd.GeneratorSettings(**OTB_SAMPLE_SETTINGS))
    d = OTB_SAMPLE_DEVICE
    lsb = d["range_v"] / 2 ** d["ad_bits"] / d["gain"]  # V per count, 0.509 uV
    emg = np.round(syn.recording.data / lsb)
    n = emg.shape[0]
    ramp = (np.arange(n) % 2 ** 15)[:, None]
    return np.concatenate([emg, ramp], axis=1).astype("<i2")


def _otb_xml(n_emg: int, n_total: int) -> bytes:
    d, s = OTB_SAMPLE_DEVICE, OTB_SAMPLE_SETTINGS
    chans = "".join(f'<Channel ID="{s["layout"]}" Index="{i}" Prefix="MULTIPLE IN 1" '
                    f'Muscle="SYNTHETIC" Gain="1"/>' for i in range(n_emg))
    xml = (f'<?xml version="1.0" encoding="utf-8"?>\n'
           f'<Device Name="{d["name"]}" SampleFrequency="2048" DeviceTotalChannels="{n_total}" '
           f'ad_bits="{d["ad_bits"]}" Description="SYNTHETIC recording written by carpus '
           f'examples/data/make_samples.py, not a measurement">'
           f'<Channels><Adapter ID="AdapterQuattrocento" Description="SYNTHETIC" '
           f'Gain="{d["gain"]:g}" ChannelStartIndex="0" HighPassFilter="10" LowPassFilter="500">'
           f'{chans}</Adapter>'
           f'<Adapter ID="AdapterControl" Gain="1" ChannelStartIndex="{n_emg}">'
           f'<Channel ID="RampChannel" Index="0" Gain="1"/>'
           f'</Adapter></Channels></Device>\n')
    return xml.encode("utf-8")


def write_otb_sample(path: Path) -> Path:
    """Write ``hdemg_sample.otb+``: a plain tar of ``hdemg_sample.sig`` (interleaved
    little-endian int16, sample-major), ``hdemg_sample.xml`` and ``patient.xml``, with
    fixed tar metadata (mtime 0, uid 0) so the bytes are reproducible."""
    from carpus.io import atomic_path

    raw = otb_sample_raw()
    members = (("hdemg_sample.sig", raw.tobytes()),
               ("hdemg_sample.xml", _otb_xml(raw.shape[1] - 1, raw.shape[1])),
               ("patient.xml", (b'<?xml version="1.0" encoding="utf-8"?>\n<Patient><Name>SYNTHETIC'
                                b'</Name><Notes>carpus generator, no participant</Notes></Patient>\n')))
    path = Path(path)
    with atomic_path(path) as tmp, tarfile.open(tmp, "w", format=tarfile.USTAR_FORMAT) as tar:
        for name, data in members:
            info = tarfile.TarInfo(name)
            info.size, info.mtime, info.mode = len(data), 0, 0o644
            tar.addfile(info, io.BytesIO(data))
    return path


if __name__ == "__main__":
    for p in write_samples():
        print(f"wrote {p}")
