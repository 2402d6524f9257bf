"""Yao 2012's FES tremor: the paper's protocol, then a batch over the FE damping.

Run: ``python examples/tremor_fes.py`` (prints the dominant frequency and amplitude).
"""

from __future__ import annotations

import numpy as np

from carpus.activation import StimulationProtocol
from carpus.dynamics.tremor import tremor_metrics
from carpus.models.yao2012 import Yao2012Parameters
from carpus.models.yao2012_tremor import simulate_yao2012 as simulate


def main() -> dict[str, float]:
    params = Yao2012Parameters()  # every default named, with its unit and status
    protocol = StimulationProtocol.yao2012()  # ECRB 300 us / FCU 400 us, anti-phase 5-Hz bursts
    flexion = tremor_metrics(simulate(params, protocol, (0.0, 2.0))).summary()["flexion"]
    print(f"FE tremor: {flexion['dominant_frequency_hz']:.2f} Hz, RMS {flexion['rms_deg']:.1f} deg")
    dampings = (0.3, 1.0, 3.0)  # N m s/rad; the paper's value was lost (a documented default)
    batch = simulate(params, protocol, (0.0, 2.0), batch=[{"B_FE": b} for b in dampings])
    rms = np.rad2deg(tremor_metrics(batch).rms[:, 0])  # (3 members, flexion), one core call
    for b, r in zip(dampings, rms, strict=True):
        print(f"  B_FE = {b:3.1f} N m s/rad: RMS {r:5.1f} deg")
    return flexion


if __name__ == "__main__":
    main()
