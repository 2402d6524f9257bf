"""Closed-loop control on the forward-dynamics core: hold the Monsabert wrist in extension.

A proportional-derivative law on the flexion error drives the extensors or the flexors,
called at 200 Hz (zero-order hold), for three gains at once (a batch of three members).

Run: ``python examples/closed_loop_posture.py`` (prints the final flexion per gain).
"""

from __future__ import annotations

import numpy as np

import carpus
from carpus.dynamics.controls import CallbackControls

TARGET_DEG = -20.0
GAINS = (1.0, 4.0, 16.0)  # excitation per rad of error


def main() -> dict[float, float]:
    model = carpus.load_model("monsabert2018")  # palm down, de Leva hand, Table 1 passive moments
    flex = model.coordinate("flexion")
    extensors = [model.muscle(n) for n in ("ECRB", "ECRL", "ECU")]
    flexors = [model.muscle(n) for n in ("FCR", "FCU")]
    gains = np.array(GAINS)[:, None]  # one gain per member

    def pd(t: float, states) -> np.ndarray:
        error = states.q[:, [flex]] - np.deg2rad(TARGET_DEG)
        drive = np.clip(gains * error + 0.3 * states.qdot[:, [flex]], -1.0, 1.0)
        u = np.full((states.q.shape[0], model.n_muscles), 0.02)
        u[:, extensors] += np.clip(drive, 0.0, None)
        u[:, flexors] += np.clip(-drive, 0.0, None)
        return np.clip(u, 0.0, 1.0)

    sim = carpus.simulate([model] * len(GAINS), CallbackControls(function=pd, rate=200.0),
                          (0.0, 1.5), curves="thelen2003")  # rigid tendons, Thelen curves
    final = {g: float(np.rad2deg(sim.q[i, -1, flex])) for i, g in enumerate(GAINS)}
    for g, f in final.items():
        print(f"gain {g:4.1f}: flexion {f:6.2f} deg after 1.5 s (target {TARGET_DEG} deg)")
    return final


if __name__ == "__main__":
    main()
