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
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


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
    return out


if __name__ == "__main__":
    for p in write_samples():
        print(f"wrote {p}")
