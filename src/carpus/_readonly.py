"""Read-only arrays for frozen records (models, states, results)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import DTypeLike, NDArray

__all__ = ["frozen", "read_only"]


def frozen(a: Any, dtype: DTypeLike | None = np.float64) -> NDArray[Any]:
    """A C-ordered, read-only copy of ``a`` (as ``dtype``; ``None`` keeps its own)."""
    arr = np.array(a, dtype=dtype, order="C")
    arr.setflags(write=False)
    return arr


def read_only(a: NDArray[Any]) -> NDArray[Any]:
    """``a`` itself, flagged read-only (for arrays the caller has just created)."""
    a.setflags(write=False)
    return a
