"""The array aliases of carpus's type hints, defined once.

``FloatArray`` is a float64 array (values in SI units unless a docstring says
otherwise); ``IntArray`` an int64 array (indices, counts, status codes); ``StrPath``
a file name as ``str`` or ``os.PathLike``.
"""

from __future__ import annotations

import os

import numpy as np
from numpy.typing import NDArray

__all__ = ["FloatArray", "IntArray", "StrPath"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
StrPath = str | os.PathLike[str]
