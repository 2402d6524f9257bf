"""Shared muscle parameter sets for the muscle tests."""

from __future__ import annotations

import numpy as np

from carpus.muscles import MuscleTendonParameters, curve_set

FAMILIES = ("yao2012", "ceinms", "thelen2003", "degroote2016", "millard2012")


def wrist_params(family: str = "thelen2003", **kw) -> MuscleTendonParameters:
    """Three wrist-like MTUs (CEINMS-like magnitudes: long tendons, short fibres)."""
    args = dict(
        max_isometric_force=np.array([300.0, 150.0, 80.0]),
        optimal_fiber_length=np.array([0.06, 0.08, 0.05]),
        tendon_slack_length=np.array([0.24, 0.22, 0.26]),
        pennation_angle=np.array([0.05, 0.15, 0.3]),
        curves=(curve_set(family),) * 3,
    )
    args.update(kw)
    return MuscleTendonParameters(**args)


def mtu_grid(params: MuscleTendonParameters, n: int = 9,
             lo: float = 0.7, hi: float = 1.4) -> np.ndarray:
    """(n, n_mus) MTU lengths from lo to hi optimal fibre lengths past the slack tendon."""
    s = np.linspace(lo, hi, n)[:, None]
    return params.tendon_slack_length + s * params.optimal_fiber_length * np.cos(
        params.pennation_angle)
