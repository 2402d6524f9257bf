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
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from carpus.errors import CarpusError

__all__ = ["quantiles", "sobol_indices_saltelli", "src_indices", "prcc_indices", "StudyReport",
           "analyse", "QUANTILES"]

FloatArray = NDArray[np.float64]
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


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
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 1 or y.size % (d + 2):
        raise CarpusError(f"sobol indices: expected N (d + 2) = N x {d + 2} outputs; got {y.shape}")
    blocks = y.reshape(-1, d + 2)
    blocks = blocks[np.all(np.isfinite(blocks), axis=1)]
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
        return {"name": self.name, "workflow": self.workflow, "method": self.method,
                "complete": self.complete, "n_samples": self.n_samples,
                "n_flagged": self.n_flagged, "parameters": list(self.parameters),
                "statistics": {o: {k: clean(v) for k, v in s.items()} for o, s in self.statistics.items()},
                "sensitivity_method": self.sensitivity_method, "sensitivity": sens}


def analyse(store: Any) -> StudyReport:
    """Statistics and sensitivity indices of every output of an opened :class:`StudyStore`.

    Sobol' indices need the whole Saltelli design; an incomplete Saltelli study
    uses the complete base blocks only. Raises :class:`CarpusError` when the folder
    holds no result yet.
    """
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
    else:
        method = "prcc"
        for o in outputs:
            sens[o] = {"prcc": prcc_indices(x, cols[o]), "src": src_indices(x, cols[o])}
    return StudyReport(
        name=definition.name, workflow=definition.workflow, method=definition.method,
        parameters=params, outputs=outputs, n_samples=n,
        n_flagged=int(np.count_nonzero(cols["status"])), statistics=statistics,
        sensitivity_method=method, sensitivity=sens, values=cols,
        complete=len(store.pending()) == 0)
