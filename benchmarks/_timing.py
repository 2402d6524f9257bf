"""Shared helpers of the benchmark scripts (run them as ``python benchmarks/bench_*.py``):
timing, and strict JSON results written atomically."""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["best_of", "skipped", "strict_json", "write_json"]


def best_of(fn: Callable[[], object], repeats: int) -> float:
    """The shortest wall time (s) of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def skipped(reason: str) -> dict[str, str]:
    """The JSON value of a figure that could not be measured."""
    return {"status": "skipped", "reason": reason}


def strict_json(obj: Any) -> Any:
    """``obj`` with numpy scalars made Python ones and non-finite floats made records."""
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict_json(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return skipped(f"not finite ({obj})")
    return obj


def write_json(results: dict[str, Any], path: Path) -> None:
    """Strict JSON, atomically (temporary file in the same folder, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(strict_json(results), indent=2, allow_nan=False)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
