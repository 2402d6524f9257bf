"""Moment arms of the Monsabert 2018 wrist over a flexion sweep, at two deviations.

Run: ``python examples/monsabert_moment_arms.py`` (prints a small table).
"""

from __future__ import annotations

import numpy as np

import carpus


def main() -> dict[str, float]:
    model = carpus.load_model("monsabert2018")
    flexion = np.deg2rad(np.arange(-60, 61, 30))
    deviation = np.deg2rad([0.0, 15.0])
    q = np.stack(np.meshgrid(flexion, deviation, indexing="ij"), axis=-1)  # (5, 2, n_dof)
    arms = carpus.moment_arms(model, q)  # (5, 2, n_muscles, n_dof), metres
    fe = model.coordinate("flexion")
    print("FE moment arm (mm) at deviation 0 deg")
    print("flexion " + " ".join(f"{m:>6}" for m in model.muscle_names))
    for k, f in enumerate(np.rad2deg(flexion)):
        print(f"{f:7.0f} " + " ".join(f"{v * 1e3:6.1f}" for v in arms[k, 0, :, fe]))
    return {m: float(arms[2, 0, i, fe]) for i, m in enumerate(model.muscle_names)}


if __name__ == "__main__":
    main()
