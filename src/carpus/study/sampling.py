"""Sample designs: Latin hypercube, scrambled Sobol' and Saltelli designs, seeded.

Points are drawn in the unit hypercube with :mod:`scipy.stats.qmc` and mapped to
each parameter's distribution through its inverse CDF
(:meth:`carpus.study.definition.Distribution.ppf`). The same definition (seed,
method, sample count, parameter order) gives bit-identical samples on any machine
with the same numpy/scipy.

Saltelli design (Saltelli et al. 2010, Comput Phys Commun 181:259, Sec. 3): a
scrambled Sobol' sequence of dimension ``2d`` gives ``A`` (first ``d`` columns) and
``B`` (last ``d``); for every base point ``j`` the rows ``A_j, B_j, AB_j^(1..d)``
follow each other (``AB^(i)`` is ``A`` with column ``i`` from ``B``), so
``N (d + 2)`` rows in all, the layout :func:`carpus.study.analysis.sobol_indices_saltelli`
reads back.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from carpus.study.definition import StudyDefinition

__all__ = ["unit_samples", "draw_samples"]

FloatArray = NDArray[np.float64]


def _sobol(d: int, n: int, seed: int) -> FloatArray:
    engine = qmc.Sobol(d, scramble=True, rng=np.random.default_rng(seed))
    m = int(np.ceil(np.log2(max(n, 1))))
    if 2**m == n:
        return engine.random_base2(m)
    # Saltelli base counts need not be powers of two: take the first n of 2^m points.
    return engine.random_base2(m)[:n]


def unit_samples(definition: StudyDefinition) -> FloatArray:
    """Design points in (0, 1)^d, shape ``(n_runs, d)``."""
    d = len(definition.parameters)
    n = definition.samples
    if definition.method == "lhs":
        return qmc.LatinHypercube(d, rng=np.random.default_rng(definition.seed)).random(n)
    if definition.method == "sobol":
        return _sobol(d, n, definition.seed)
    base = _sobol(2 * d, n, definition.seed)
    a, b = base[:, :d], base[:, d:]
    out = np.empty((n, d + 2, d))
    out[:, 0] = a
    out[:, 1] = b
    for i in range(d):
        out[:, 2 + i] = a
        out[:, 2 + i, i] = b[:, i]
    return out.reshape(n * (d + 2), d)


def draw_samples(definition: StudyDefinition) -> FloatArray:
    """Parameter values ``(n_runs, d)`` (SI units; index of the choice for named choices)."""
    u = unit_samples(definition)
    cols = [p.distribution.ppf(u[:, k]) for k, p in enumerate(definition.parameters)]
    return np.ascontiguousarray(np.column_stack(cols), dtype=np.float64)
