"""Analysis of study results: distributions, quantiles and sensitivity indices.

* :func:`quantiles`: per output, over the samples with a finite value.
* :func:`sobol_indices_saltelli`: first-order indices with the Saltelli et al. 2010
  estimator (Comput Phys Commun 181:259, Table 2 (b)),
  ``S_i = mean(f(B) (f(AB_i) - f(A))) / V``, and total indices with Jansen's
  (1999) estimator, ``ST_i = mean((f(A) - f(AB_i))^2) / (2 V)``, with
  ``V = var([f(A), f(B)])``; the design is :func:`carpus.study.sampling.unit_samples`
  with ``method = "saltelli"``.
* :func:`src_indices` (standardised regression coefficients) and
  :func:`prcc_indices` (partial rank correlation coefficients, Marino et al. 2008,
  J Theor Biol 254:178) for any design (Latin hypercube, Sobol').

:func:`analyse` picks Sobol' indices for a Saltelli design and PRCC otherwise, and
returns a :class:`StudyReport`.

Confidence intervals (issue 16)
-------------------------------
Every index comes with a percentile bootstrap confidence interval (Efron & Tibshirani
1993, ch. 13; for Sobol' indices as in Archer, Saltelli & Sobol' 1997, J Stat Comput
Simul 58:99, which resample the base points): :func:`bootstrap_sobol` resamples the
Saltelli base blocks ``(A_j, B_j, AB_j)`` with replacement, :func:`bootstrap_prcc`
the samples, and the estimator is re-run on each of ``n_bootstrap`` resamples
[DEFAULT 500, seeded]. The report's ``warnings`` (with ``analyse(..., warn=True)`` also
a :class:`~carpus.study.store.StudyWarning`) say when the sample is too small for the
indices to mean much: fewer
than :data:`MIN_SOBOL_BASE` base points or :data:`MIN_PRCC_PER_PARAMETER` samples per
parameter, or a Sobol' interval wider than :data:`MAX_CI_WIDTH`. The shipped
16-sample Saltelli example gives total indices of 5.2 with intervals several units
wide, and says so.

Departures: the bootstrap intervals are percentile intervals (not BCa); resamples in
which the output is constant give NaN indices and are left out of the percentiles.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from carpus.errors import CarpusError

__all__ = ["quantiles", "sobol_indices_saltelli", "src_indices", "prcc_indices", "bootstrap_sobol",
           "bootstrap_prcc", "sample_size_warnings", "StudyReport", "analyse", "QUANTILES",
           "N_BOOTSTRAP", "CONFIDENCE_LEVEL", "MIN_SOBOL_BASE", "MIN_PRCC_PER_PARAMETER", "MAX_CI_WIDTH"]

FloatArray = NDArray[np.float64]
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
#: Bootstrap resamples per index [DEFAULT]: the 2.5 % / 97.5 % percentiles of 500
#: resamples are within about 0.01 of their limit for the intervals seen here.
N_BOOTSTRAP = 500
#: Two-sided level of the confidence intervals [DEFAULT].
CONFIDENCE_LEVEL = 0.95
#: Fewer Saltelli base points than this: indices not meaningful [DEFAULT; Saltelli et al.
#: 2010 use N of 500 and more, the Ishigami test here needs ~4096 for 0.02].
MIN_SOBOL_BASE = 256
#: Fewer samples than this many per parameter (and fewer than 50): PRCC not meaningful
#: [DEFAULT; Marino et al. 2008 advise N well above the number of parameters].
MIN_PRCC_PER_PARAMETER = 10
#: A Sobol' index whose confidence interval is wider than this is flagged [DEFAULT].
MAX_CI_WIDTH = 0.2


def quantiles(values: Any, q: Sequence[float] = QUANTILES) -> dict[str, float]:
    """Mean, sd, min, max and quantiles ``q`` of the finite entries of ``values``.

    Returns NaN statistics (and ``n = 0``) when no entry is finite.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    out: dict[str, float] = {"n": float(v.size)}
    if v.size == 0:
        return {**out, "mean": np.nan, "sd": np.nan, "min": np.nan, "max": np.nan,
                **{f"q{100 * p:g}": np.nan for p in q}}
    out.update(mean=float(v.mean()), sd=float(v.std(ddof=1)) if v.size > 1 else 0.0,
               min=float(v.min()), max=float(v.max()))
    qs = np.quantile(v, q)
    out.update({f"q{100 * p:g}": float(x) for p, x in zip(q, qs, strict=True)})
    return out


def _saltelli_blocks(y: Any, d: int) -> FloatArray:
    """``y`` (N (d + 2),) as (n, d + 2) base-point blocks ``A_j, B_j, AB_j^(1..d)``, the
    blocks with a non-finite output dropped (``n <= N``)."""
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 1 or y.size % (d + 2):
        raise CarpusError(f"sobol indices: expected N (d + 2) = N x {d + 2} outputs; got {y.shape}")
    blocks = y.reshape(-1, d + 2)
    return blocks[np.all(np.isfinite(blocks), axis=1)]


def sobol_indices_saltelli(y: Any, d: int) -> dict[str, FloatArray]:
    """First-order (Saltelli 2010) and total (Jansen 1999) Sobol' indices.

    Parameters
    ----------
    y : (N (d + 2),)
        Outputs in the row order of the Saltelli design: per base point ``A_j, B_j,
        AB_j^(1..d)``. Base points with a non-finite output anywhere are dropped.
    d : int
        Number of parameters.

    Returns
    -------
    dict
        ``first`` (d,), ``total`` (d,), ``n`` (number of base points used), ``variance``.
    """
    blocks = _saltelli_blocks(y, d)
    n = blocks.shape[0]
    nan = np.full(d, np.nan)
    if n < 2:
        return {"first": nan, "total": nan.copy(), "n": np.array(n), "variance": np.array(np.nan)}
    fa, fb, fab = blocks[:, 0], blocks[:, 1], blocks[:, 2:]
    var = np.var(np.concatenate([fa, fb]), ddof=1)
    if not var > 0:
        return {"first": nan, "total": nan.copy(), "n": np.array(n), "variance": np.array(var)}
    first = np.mean(fb[:, None] * (fab - fa[:, None]), axis=0) / var
    total = 0.5 * np.mean((fa[:, None] - fab) ** 2, axis=0) / var
    return {"first": first, "total": total, "n": np.array(n), "variance": np.array(var)}


def _finite_rows(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    ok = np.isfinite(y) & np.all(np.isfinite(x), axis=1)
    return x[ok], y[ok]


def src_indices(x: Any, y: Any) -> FloatArray:
    """Standardised regression coefficients of ``y`` (n,) on the columns of ``x`` (n, d).

    Constant columns get NaN. ``sum(SRC^2)`` is the R^2 of a linear model when the
    inputs are uncorrelated.
    """
    x, y = _finite_rows(np.asarray(x, np.float64), np.asarray(y, np.float64))
    d = x.shape[1]
    sx, sy = x.std(axis=0), y.std()
    out = np.full(d, np.nan)
    live = sx > 0
    if x.shape[0] <= live.sum() + 1 or not sy > 0:
        return out
    z = (x[:, live] - x[:, live].mean(axis=0)) / sx[live]
    coef, *_ = np.linalg.lstsq(np.column_stack([np.ones(len(y)), z]), (y - y.mean()) / sy, rcond=None)
    out[live] = coef[1:]
    return out


def prcc_indices(x: Any, y: Any) -> FloatArray:
    """Partial rank correlation of ``y`` with each column of ``x``, the others removed.

    Ranks of every column are regressed on the ranks of the other columns; the PRCC
    is the correlation of the residuals. Constant columns get NaN.
    """
    x, y = _finite_rows(np.asarray(x, np.float64), np.asarray(y, np.float64))
    n, d = x.shape
    out = np.full(d, np.nan)
    rx = np.column_stack([stats.rankdata(x[:, k]) for k in range(d)]) if n else x
    ry = stats.rankdata(y) if n else y
    live = [k for k in range(d) if n and np.ptp(rx[:, k]) > 0]
    if n <= len(live) + 2 or not np.ptp(ry) > 0:
        return out
    for k in live:
        others = np.column_stack([np.ones(n)] + [rx[:, j] for j in live if j != k])
        ex = rx[:, k] - others @ np.linalg.lstsq(others, rx[:, k], rcond=None)[0]
        ey = ry - others @ np.linalg.lstsq(others, ry, rcond=None)[0]
        den = np.sqrt((ex @ ex) * (ey @ ey))
        out[k] = float(ex @ ey / den) if den > 0 else np.nan
    return out


def _percentiles(samples: FloatArray, level: float) -> FloatArray:
    """(d, 2) percentile interval of ``samples`` (B, d), NaN resamples left out."""
    if not 0.0 < level < 1.0:
        raise CarpusError(f"confidence level must be in (0, 1); got {level!r}")
    out = np.full((samples.shape[1], 2), np.nan)
    alpha = 0.5 * (1.0 - level)
    for k in range(samples.shape[1]):
        v = samples[:, k][np.isfinite(samples[:, k])]
        if v.size >= 2:
            out[k] = np.quantile(v, [alpha, 1.0 - alpha])
    return out


def _check_bootstrap(n_bootstrap: int) -> None:
    if not isinstance(n_bootstrap, int | np.integer) or not 10 <= n_bootstrap <= 100_000:
        raise CarpusError(f"n_bootstrap must be an integer in 10..100000; got {n_bootstrap!r}")


def bootstrap_sobol(y: Any, d: int, *, n_bootstrap: int = N_BOOTSTRAP, level: float = CONFIDENCE_LEVEL,
                    seed: int = 0) -> dict[str, FloatArray]:
    """Percentile bootstrap intervals of :func:`sobol_indices_saltelli`'s indices.

    Parameters
    ----------
    y : (N (d + 2),)
        As for :func:`sobol_indices_saltelli` (base points with a non-finite output are
        dropped first).
    d : int
    n_bootstrap : int
        Resamples of the base points, with replacement.
    level : float
        Two-sided confidence level.
    seed : int
        Seed of the resampling (:func:`numpy.random.default_rng`).

    Returns
    -------
    dict
        ``first`` and ``total`` (d, 2): lower and upper bounds (NaN with fewer than 2
        base points); ``n`` base points used.
    """
    _check_bootstrap(n_bootstrap)
    blocks = _saltelli_blocks(y, d)
    n = blocks.shape[0]
    nan = np.full((d, 2), np.nan)
    if n < 2:
        return {"first": nan, "total": nan.copy(), "n": np.array(n)}
    rng = np.random.default_rng(seed)
    first = np.empty((n_bootstrap, d))
    total = np.empty((n_bootstrap, d))
    step = max(1, int(2e6 // (n * (d + 2))))  # resamples per batch: ~16 MB of blocks
    for b0 in range(0, n_bootstrap, step):
        idx = rng.integers(0, n, size=(min(step, n_bootstrap - b0), n))
        bl = blocks[idx]  # (b, n, d + 2)
        fa, fb, fab = bl[:, :, 0], bl[:, :, 1], bl[:, :, 2:]
        var = np.var(np.concatenate([fa, fb], axis=1), axis=1, ddof=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            good = var > 0
            v = np.where(good, var, 1.0)[:, None]
            s1 = np.mean(fb[:, :, None] * (fab - fa[:, :, None]), axis=1) / v
            st = 0.5 * np.mean((fa[:, :, None] - fab) ** 2, axis=1) / v
        s1[~good], st[~good] = np.nan, np.nan
        first[b0:b0 + len(idx)], total[b0:b0 + len(idx)] = s1, st
    return {"first": _percentiles(first, level), "total": _percentiles(total, level), "n": np.array(n)}


def bootstrap_prcc(x: Any, y: Any, *, n_bootstrap: int = N_BOOTSTRAP, level: float = CONFIDENCE_LEVEL,
                   seed: int = 0) -> FloatArray:
    """Percentile bootstrap interval (d, 2) of :func:`prcc_indices` (samples resampled).

    Rows with a non-finite value are dropped first; NaN bounds where the PRCC is NaN in
    (nearly) every resample (a constant column, too few samples).
    """
    _check_bootstrap(n_bootstrap)
    x, y = _finite_rows(np.asarray(x, np.float64), np.asarray(y, np.float64))
    n, d = x.shape
    if n < 3:
        return np.full((d, 2), np.nan)
    rng = np.random.default_rng(seed)
    samples = np.empty((n_bootstrap, d))
    for b in range(n_bootstrap):
        idx = rng.integers(0, n, size=n)
        samples[b] = _prcc_from_ranks(stats.rankdata(np.column_stack([x[idx], y[idx]]), axis=0))
    return _percentiles(samples, level)


def _prcc_from_ranks(r: FloatArray) -> FloatArray:
    """PRCC of the last column of the ranks ``r`` (n, d + 1) with each other column, from
    the inverse P of their correlation matrix: ``-P_ky / sqrt(P_kk P_yy)`` (the
    correlation of the regression residuals, as :func:`prcc_indices`, in one
    (d + 1)-square inversion). Constant columns, a constant output or too few rows: NaN."""
    n, m = r.shape
    d = m - 1
    out = np.full(d, np.nan)
    live = [k for k in range(d) if np.ptp(r[:, k]) > 0]
    if n <= len(live) + 2 or not np.ptp(r[:, -1]) > 0:
        return out
    cols = [*live, d]
    c = np.corrcoef(r[:, cols], rowvar=False)
    try:
        p = np.linalg.inv(c)
    except np.linalg.LinAlgError:
        return out
    diag = np.diag(p)
    if not np.all(diag > 0):
        return out
    out[live] = -p[:-1, -1] / np.sqrt(diag[:-1] * diag[-1])
    return out


def sample_size_warnings(*, method: str, n: int, d: int, output: str,
                         intervals: Mapping[str, FloatArray]) -> list[str]:
    """The messages for a sample too small for meaningful indices (module docstring).

    ``method`` is ``"sobol"`` (``n`` base points) or ``"prcc"`` (``n`` samples);
    ``intervals`` the (d, 2) bounds by index name.
    """
    out = []
    if method == "sobol":
        if n < MIN_SOBOL_BASE:
            out.append(f"{output}: {n} Saltelli base points are too few for meaningful Sobol' indices "
                       f"(aim for {MIN_SOBOL_BASE} or more; samples = N)")
        widths = [float(np.nanmax(ci[:, 1] - ci[:, 0])) for ci in intervals.values()
                  if np.isfinite(ci).any()]
        if widths and max(widths) > MAX_CI_WIDTH:
            out.append(f"{output}: Sobol' confidence intervals up to {max(widths):.2g} wide "
                       f"(> {MAX_CI_WIDTH:g}); the indices are not resolved at this sample size")
    else:
        need = max(50, MIN_PRCC_PER_PARAMETER * d)
        if n < need:
            out.append(f"{output}: {n} samples are too few for meaningful PRCC with {d} parameters "
                       f"(aim for {need} or more)")
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class StudyReport:
    """Analysis of a study folder.

    Attributes
    ----------
    name, workflow, method : str
    parameters, outputs : tuple of str
    n_samples : int
        Samples present (completed chunks).
    n_flagged : int
        Samples with a non-zero status.
    statistics : {output: {statistic: value}}
        :func:`quantiles` of each output.
    sensitivity_method : "sobol" or "prcc"
    sensitivity : {output: {"first"/"total" or "prcc"/"src": (d,) array}}
    values : {column: array}
        The result columns (parameters, status, outputs).
    complete : bool
    confidence : {output: {"first"/"total" or "prcc": (d, 2) array}}
        Percentile bootstrap bounds (lower, upper) of the indices (module docstring).
    confidence_level : float
    n_bootstrap : int
    warnings : tuple of str
        Sample-size messages (:func:`sample_size_warnings`), also issued as
        :class:`~carpus.study.store.StudyWarning`.
    """

    name: str
    workflow: str
    method: str
    parameters: tuple[str, ...]
    outputs: tuple[str, ...]
    n_samples: int
    n_flagged: int
    statistics: Mapping[str, Mapping[str, float]]
    sensitivity_method: str
    sensitivity: Mapping[str, Mapping[str, FloatArray]]
    values: Mapping[str, NDArray[Any]] = field(repr=False)
    complete: bool = True
    confidence: Mapping[str, Mapping[str, FloatArray]] = field(default_factory=dict)
    confidence_level: float = CONFIDENCE_LEVEL
    n_bootstrap: int = N_BOOTSTRAP
    warnings: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary (NaN become None)."""
        def clean(v: Any) -> Any:
            if isinstance(v, np.ndarray):
                return [clean(float(x)) for x in v]
            if isinstance(v, float | np.floating):
                return float(v) if np.isfinite(v) else None
            return v

        sens = {o: {k: {p: clean(float(x)) for p, x in zip(self.parameters, v, strict=True)}
                    for k, v in s.items()} for o, s in self.sensitivity.items()}
        conf = {o: {k: {p: [clean(float(lo)), clean(float(hi))] for p, (lo, hi) in zip(self.parameters, v, strict=True)}
                    for k, v in c.items()} for o, c in self.confidence.items()}
        return {"name": self.name, "workflow": self.workflow, "method": self.method,
                "complete": self.complete, "n_samples": self.n_samples,
                "n_flagged": self.n_flagged, "parameters": list(self.parameters),
                "statistics": {o: {k: clean(v) for k, v in s.items()} for o, s in self.statistics.items()},
                "sensitivity_method": self.sensitivity_method, "sensitivity": sens,
                "confidence_interval": {"level": self.confidence_level, "method": "percentile bootstrap",
                                        "resamples": self.n_bootstrap, "bounds": conf},
                "warnings": list(self.warnings)}


def _joined(output: str, messages: list[str]) -> list[str]:
    """One message per output: ``"out: a; b"`` from ``["out: a", "out: b"]``."""
    if not messages:
        return []
    return [f"{output}: " + "; ".join(m.removeprefix(f"{output}: ") for m in messages)]


def analyse(store: Any, *, n_bootstrap: int = N_BOOTSTRAP, level: float = CONFIDENCE_LEVEL,
            seed: int = 0, warn: bool = False) -> StudyReport:
    """Statistics, sensitivity indices and their confidence intervals of every output of
    an opened :class:`StudyStore`.

    Sobol' indices need the whole Saltelli design; an incomplete Saltelli study
    uses the complete base blocks only. Intervals: :func:`bootstrap_sobol` /
    :func:`bootstrap_prcc` with ``n_bootstrap``, ``level`` and ``seed``. A sample too
    small for meaningful indices gives one message per output in
    ``StudyReport.warnings`` (and ``report.json``); with ``warn`` each is also issued as a
    :class:`~carpus.study.store.StudyWarning`. Raises :class:`CarpusError` when the
    folder holds no result yet.
    """
    from carpus.study.store import StudyWarning

    _check_bootstrap(n_bootstrap)
    definition = store.definition
    cols = store.arrays()
    n = len(cols["sample_id"])
    if n == 0:
        raise CarpusError(f"{store.directory}: no completed chunk yet; run the study first")
    params = tuple(definition.parameter_paths)
    outputs = tuple(store.manifest["outputs"])
    x = np.column_stack([cols[p] for p in params])
    statistics = {o: quantiles(cols[o]) for o in outputs}
    sens: dict[str, dict[str, FloatArray]] = {}
    conf: dict[str, dict[str, FloatArray]] = {}
    notes: list[str] = []
    d = len(params)
    if definition.method == "saltelli":
        method = "sobol"
        ids = cols["sample_id"]
        full = np.full(definition.n_runs, np.nan)
        for o in outputs:
            y = full.copy()
            y[ids] = cols[o]
            r = sobol_indices_saltelli(y, d)
            sens[o] = {"first": r["first"], "total": r["total"]}
            ci = bootstrap_sobol(y, d, n_bootstrap=n_bootstrap, level=level, seed=seed)
            conf[o] = {"first": ci["first"], "total": ci["total"]}
            notes += _joined(o, sample_size_warnings(method=method, n=int(r["n"]), d=d, output=o,
                                                     intervals=conf[o]))
    else:
        method = "prcc"
        for o in outputs:
            sens[o] = {"prcc": prcc_indices(x, cols[o]), "src": src_indices(x, cols[o])}
            conf[o] = {"prcc": bootstrap_prcc(x, cols[o], n_bootstrap=n_bootstrap, level=level, seed=seed)}
            n_ok = int(np.count_nonzero(np.isfinite(cols[o]) & np.all(np.isfinite(x), axis=1)))
            notes += _joined(o, sample_size_warnings(method=method, n=n_ok, d=d, output=o,
                                                     intervals=conf[o]))
    for message in notes if warn else ():
        warnings.warn(f"study {definition.name!r}: {message}", StudyWarning, stacklevel=2)
    return StudyReport(
        name=definition.name, workflow=definition.workflow, method=definition.method,
        parameters=params, outputs=outputs, n_samples=n,
        n_flagged=int(np.count_nonzero(cols["status"])), statistics=statistics,
        sensitivity_method=method, sensitivity=sens, values=cols,
        complete=len(store.pending()) == 0, confidence=conf, confidence_level=level,
        n_bootstrap=n_bootstrap, warnings=tuple(notes))
