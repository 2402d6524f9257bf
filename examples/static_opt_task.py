"""Monsabert 2018's task: muscle forces by static optimisation with joint-reaction limits.

Run: ``python examples/static_opt_task.py`` (prints each muscle's peak force).
"""

from __future__ import annotations

import numpy as np

import carpus
from carpus.optimization import JointReactionLimits, StaticOptimizationProblem, static_optimization


def main() -> dict[str, float]:
    model = carpus.load_model("monsabert2018")
    motion = carpus.sine_motion(model)  # 70 deg sin(2 pi t) of flexion, 1 s at 100 Hz
    problem = StaticOptimizationProblem(model=model, motion=motion,
                                        gravity=carpus.gravity_vector(model, "palm-down"),
                                        jrf=JointReactionLimits.monsabert2018())
    result = static_optimization(problem)  # forces (101, 7) N, one convex QP per frame
    peaks = {m: float(np.nanmax(result.forces[:, i])) for i, m in enumerate(result.muscle_names)}
    print(f"{int(result.solved.sum())} of {len(result.t)} frames solved; peak forces (N):")
    for m, f in peaks.items():
        print(f"  {m:5s} {f:7.1f}")
    return peaks


if __name__ == "__main__":
    main()
