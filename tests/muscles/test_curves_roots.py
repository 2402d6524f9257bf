"""The compiled root finder that clips SimmSpline curves, against numpy's per-piece roots
(companion-matrix eigenvalues, an independent method)."""

from __future__ import annotations

import numpy as np

from carpus.muscles.curves import _cubic_roots, _cubic_roots_many


def test_batched_roots_equal_the_per_piece_roots():
    rng = np.random.default_rng(1)
    pieces = rng.normal(size=(4000, 5))
    pieces[:, 4] = np.abs(pieces[:, 4]) + 0.1
    pieces[::7, 3] = 0.0          # quadratics
    pieces[::11, 2:4] = 0.0       # lines
    pieces[::17, :4] = 0.0        # zero
    one = [_cubic_roots(*row) for row in pieces]
    many = _cubic_roots_many(pieces)
    assert sum(len(r) for r in one) > 900
    for a, b in zip(one, many, strict=True):
        assert len(a) == len(b)
        # measured: equal, or 1 ulp apart (bracketed Newton vs polished eigenvalues)
        np.testing.assert_allclose(b, a, rtol=0, atol=4.5e-16)
    for (yv, b, c, d, h), roots in zip(pieces, many, strict=True):
        for t in roots:  # each is a root in (0, h)
            assert 0.0 < t < h
            assert abs(yv + t * (b + t * (c + t * d))) <= 1e-12 * (1 + abs(yv) + abs(b) + abs(c)
                                                                  + abs(d))
