"""Sensitivity indices against functions with known indices."""

from __future__ import annotations

import numpy as np

from carpus.study.analysis import prcc_indices, quantiles, sobol_indices_saltelli, src_indices
from carpus.study.definition import parse_study
from carpus.study.sampling import unit_samples


def _ishigami(x, a=7.0, b=0.1):
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def test_sobol_indices_of_ishigami():
    """Saltelli first-order and Jansen total indices on the Ishigami function (a=7, b=0.1)."""
    d = parse_study({"study": {"name": "ishigami", "workflow": "tremor", "samples": 4096,
                               "method": "saltelli", "seed": 11},
                     "parameters": {f"tremor.B_{k}": {"dist": "uniform", "low": 0.01, "high": 0.1}
                                    for k in ("FE", "RUD", "PS")}})
    x = -np.pi + 2 * np.pi * unit_samples(d)
    r = sobol_indices_saltelli(_ishigami(x), 3)
    a, b = 7.0, 0.1
    v = a**2 / 8 + b * np.pi**4 / 5 + b**2 * np.pi**8 / 18 + 0.5
    v1 = 0.5 * (1 + b * np.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * np.pi**8 * (1 / 18 - 1 / 50)
    np.testing.assert_allclose(r["first"], [v1 / v, v2 / v, 0.0], atol=0.02)
    np.testing.assert_allclose(r["total"], [(v1 + v13) / v, v2 / v, v13 / v], atol=0.02)


def test_correlation_indices_of_a_linear_and_a_monotone_model():
    rng = np.random.default_rng(0)
    x = rng.uniform(size=(2000, 3))
    y = 3.0 * x[:, 0] - 1.0 * x[:, 1]  # x2 inert
    src = src_indices(x, y)
    sd = np.array([3.0, 1.0]) / np.sqrt(10.0)
    np.testing.assert_allclose(src[:2], [sd[0], -sd[1]], atol=0.03)
    assert abs(src[2]) < 0.03
    p = prcc_indices(x, np.exp(y))  # monotone: ranks unchanged
    assert p[0] > 0.99 and p[1] < -0.95 and abs(p[2]) < 0.1


def test_quantiles_skip_nan():
    q = quantiles([1.0, 2.0, np.nan, 3.0, 4.0, 5.0])
    assert q["n"] == 5 and q["q50"] == 3.0 and q["min"] == 1.0
    assert np.isnan(quantiles([np.nan])["mean"])
