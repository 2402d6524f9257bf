"""Bootstrap confidence intervals of Sobol' and PRCC indices, and the small-sample warning.

Independent truths: the Ishigami function's analytic Sobol' indices (covered by the
intervals; the interval width shrinks as 1/sqrt(N)), Fisher's z approximation of a
partial correlation's sampling spread (the PRCC bootstrap interval has about its
width), and the residual definition of PRCC (:func:`prcc_indices`) for the matrix form
the bootstrap uses. Measured (seed 11 design, 500 resamples): N = 16 intervals up to
1.36 wide; N = 1024 up to 0.17, N = 4096 up to 0.088 (ratio 1.96, sqrt(4) = 2);
PRCC width / Fisher width 0.85-1.06 at n = 200 and 1000.
"""

from __future__ import annotations

import json
import types

import numpy as np
import pytest
from scipy import stats

from carpus.errors import CarpusError
from carpus.study.analysis import (MAX_CI_WIDTH, MIN_SOBOL_BASE, _prcc_from_ranks, analyse, bootstrap_prcc,
                                   bootstrap_sobol, prcc_indices, sample_size_warnings, sobol_indices_saltelli)
from carpus.study.definition import parse_study
from carpus.study.sampling import unit_samples
from carpus.study.store import StudyWarning

A, B = 7.0, 0.1
V = A**2 / 8 + B * np.pi**4 / 5 + B**2 * np.pi**8 / 18 + 0.5
V1, V2, V13 = 0.5 * (1 + B * np.pi**4 / 5) ** 2, A**2 / 8, B**2 * np.pi**8 * (1 / 18 - 1 / 50)
FIRST = np.array([V1 / V, V2 / V, 0.0])
TOTAL = np.array([(V1 + V13) / V, V2 / V, V13 / V])
PARAMS = {f"tremor.B_{k}": {"dist": "uniform", "low": 0.01, "high": 0.1} for k in ("FE", "RUD", "PS")}


def _ishigami(x):
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def _design(n, method="saltelli"):
    return parse_study({"study": {"name": "ishigami", "workflow": "tremor", "samples": n,
                                  "method": method, "seed": 11}, "parameters": PARAMS})


def _outputs(n):
    d = _design(n)
    return d, _ishigami(-np.pi + 2 * np.pi * unit_samples(d))


def _widths(ci):
    return ci[:, 1] - ci[:, 0]


@pytest.mark.parametrize("n", [1024, 4096])
def test_sobol_intervals_cover_the_analytic_indices(n):
    _, y = _outputs(n)
    ci = bootstrap_sobol(y, 3)
    assert int(ci["n"]) == n
    for key, truth in (("first", FIRST), ("total", TOTAL)):
        lo, hi = ci[key][:, 0], ci[key][:, 1]
        assert np.all(lo <= truth) and np.all(truth <= hi), (key, ci[key], truth)
        est = sobol_indices_saltelli(y, 3)[key]
        assert np.all(lo <= est) and np.all(est <= hi)
    # measured: 0.17 (1024) and 0.088 (4096)
    assert max(_widths(ci["first"]).max(), _widths(ci["total"]).max()) <= (0.35 if n == 1024 else 0.18)


def test_sobol_interval_width_shrinks_as_one_over_sqrt_n():
    w = [_widths(bootstrap_sobol(_outputs(n)[1], 3)["total"]) for n in (1024, 4096)]
    ratio = w[0] / w[1]
    np.testing.assert_allclose(ratio, 2.0, rtol=0.25)  # measured 1.70..2.10


def test_a_16_point_design_is_flagged():
    """The shipped example's size: intervals over a unit wide and a sample-size message."""
    _, y = _outputs(16)
    ci = bootstrap_sobol(y, 3)
    assert _widths(ci["first"]).max() > 0.5  # measured 1.36
    notes = sample_size_warnings(method="sobol", n=16, d=3, output="rms",
                                 intervals={"first": ci["first"], "total": ci["total"]})
    assert len(notes) == 2
    assert notes[0] == (f"rms: 16 Saltelli base points are too few for meaningful Sobol' indices "
                        f"(aim for {MIN_SOBOL_BASE} or more; samples = N)")
    assert f"(> {MAX_CI_WIDTH:g})" in notes[1]
    big = bootstrap_sobol(_outputs(4096)[1], 3)
    assert sample_size_warnings(method="sobol", n=4096, d=3, output="rms",
                                intervals={"first": big["first"], "total": big["total"]}) == []


def test_prcc_matrix_form_is_the_residual_definition():
    rng = np.random.default_rng(2)
    x = rng.uniform(size=(300, 4))
    x[:, 3] = 0.5  # a constant column: NaN in both
    y = np.exp(2 * x[:, 0]) - x[:, 1] + rng.normal(scale=0.3, size=300)
    fast = _prcc_from_ranks(stats.rankdata(np.column_stack([x, y]), axis=0))
    ref = prcc_indices(x, y)
    np.testing.assert_allclose(fast[:3], ref[:3], rtol=0, atol=1e-13)
    assert np.isnan(fast[3]) and np.isnan(ref[3])


@pytest.mark.parametrize("n", [200, 1000])
def test_prcc_interval_has_the_fisher_width_and_covers_zero_for_an_inert_input(n):
    rng = np.random.default_rng(0)
    x = rng.uniform(size=(n, 3))
    y = 3.0 * x[:, 0] - x[:, 1] + rng.normal(scale=0.5, size=n)  # x2 inert
    p = prcc_indices(x, y)
    ci = bootstrap_prcc(x, y)
    assert np.all(ci[:, 0] <= p) and np.all(p <= ci[:, 1])
    assert ci[2, 0] < 0.0 < ci[2, 1] and ci[0, 0] > 0.5 and ci[1, 1] < -0.2
    se = 1.0 / np.sqrt(n - 3 - 2)  # Fisher z of a partial correlation, 2 variables held
    z = np.arctanh(p)
    fisher = np.tanh(z + 1.96 * se) - np.tanh(z - 1.96 * se)
    np.testing.assert_allclose(_widths(ci) / fisher, 1.0, atol=0.3)  # measured 0.85..1.06
    small = sample_size_warnings(method="prcc", n=20, d=3, output="o", intervals={"prcc": ci})
    assert small == ["o: 20 samples are too few for meaningful PRCC with 3 parameters (aim for 50 or more)"]


def test_bad_settings_are_named():
    _, y = _outputs(16)
    with pytest.raises(CarpusError, match="n_bootstrap must be an integer in 10..100000; got 3"):
        bootstrap_sobol(y, 3, n_bootstrap=3)
    with pytest.raises(CarpusError, match=r"confidence level must be in \(0, 1\); got 1.5"):
        bootstrap_sobol(y, 3, level=1.5)


class _Store:
    """The part of StudyStore that analyse reads, over in-memory columns."""

    def __init__(self, definition, columns, outputs):
        self.definition = definition
        self.manifest = {"outputs": list(outputs)}
        self.directory = "memory"
        self._cols = columns

    def arrays(self):
        return self._cols

    def pending(self):
        return []


def _store(n, method):
    d = _design(n, method)
    u = unit_samples(d)
    cols = {p: u[:, k] for k, p in enumerate(d.parameter_paths)}
    cols.update(sample_id=np.arange(len(u)), status=np.zeros(len(u), dtype=np.int64),
                out=_ishigami(-np.pi + 2 * np.pi * u))
    return _Store(d, cols, ["out"])


def test_analyse_reports_intervals_and_warns_when_asked():
    store = _store(16, "saltelli")
    report = analyse(store, n_bootstrap=200)
    assert report.n_bootstrap == 200 and report.confidence_level == 0.95
    assert report.confidence["out"]["total"].shape == (3, 2)
    assert len(report.warnings) == 1 and report.warnings[0].startswith("out: 16 Saltelli base points")
    with pytest.warns(StudyWarning, match="study 'ishigami': out: 16 Saltelli base points"):
        analyse(store, n_bootstrap=200, warn=True)
    doc = report.to_json()
    text = json.dumps(doc, allow_nan=False)  # strict JSON
    back = json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c} in report.json"))
    ci = back["confidence_interval"]
    assert ci["level"] == 0.95 and ci["resamples"] == 200 and ci["method"] == "percentile bootstrap"
    lo, hi = ci["bounds"]["out"]["total"]["tremor.B_FE"]
    assert lo <= back["sensitivity"]["out"]["total"]["tremor.B_FE"] <= hi
    assert back["warnings"] == list(report.warnings)


def test_analyse_prcc_design_has_prcc_intervals():
    report = analyse(_store(256, "lhs"), n_bootstrap=100)
    assert report.sensitivity_method == "prcc" and report.warnings == ()
    ci = report.confidence["out"]["prcc"]
    assert ci.shape == (3, 2) and np.all(ci[:, 0] <= ci[:, 1])
    assert isinstance(types.SimpleNamespace(**report.to_json()).confidence_interval, dict)
