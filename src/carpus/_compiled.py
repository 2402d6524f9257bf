"""One loop over a batch, compiled twice by numba: serial and parallel (threads).

Small batches run the serial version (thread start-up would dominate), large ones the
parallel one. Each variant is cached under its own qualified name, since numba keys its
cache files by function name and would otherwise hand one variant to both.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

from numba import njit

__all__ = ["serial_and_parallel"]


def _renamed(fn: Callable[..., Any], suffix: str) -> Callable[..., Any]:
    copy = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + suffix, fn.__defaults__,
                              fn.__closure__)
    copy.__qualname__ = fn.__qualname__ + suffix
    copy.__doc__ = fn.__doc__
    return copy


def serial_and_parallel(fn: Callable[..., Any]) -> tuple[Any, Any]:
    """``(serial, parallel)`` numba compilations of ``fn``, whose batch loop uses ``prange``."""
    return (njit(cache=True)(_renamed(fn, "_serial")),
            njit(cache=True, parallel=True)(_renamed(fn, "_parallel")))
