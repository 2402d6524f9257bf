"""Shared helpers of the benchmark scripts (run them as ``python benchmarks/bench_*.py``):
timing, and strict JSON results written atomically."""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["best_of", "machine", "skipped", "strict_json", "write_json"]

ROOT = Path(__file__).resolve().parents[1]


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


def machine(baselines: tuple[str, ...] = ("opensim", "mujoco")) -> dict[str, Any]:
    """Platform, cores, library versions (numba, numpy and each baseline's) and the git
    commit, with the files of ``src`` modified since it."""
    import numba

    info: dict[str, Any] = {
        "platform": platform.platform(), "machine": platform.machine(),
        "processor": platform.processor(), "cpu_count": os.cpu_count(),
        "numba_threads": numba.get_num_threads(), "python": platform.python_version(),
        "numpy": np.__version__, "numba": numba.__version__,
        "load_average_start": list(os.getloadavg()),
        "load_note": "1/5/15-min load averages: the 2 cores are shared with other jobs",
    }
    for name in baselines:
        try:
            mod = __import__(name)
            info[name] = getattr(mod, "__version__", None) or mod.GetVersion()
        except Exception as exc:  # noqa: BLE001 - a missing baseline is reported, not fatal
            info[name] = skipped(f"{type(exc).__name__}: {exc}")
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, text=True,
                              capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "src"],
                               cwd=ROOT, text=True, capture_output=True, check=True).stdout
        info["commit"] = head
        info["src_modified_files"] = [ln[3:] for ln in dirty.splitlines() if ln.strip()]
    except (OSError, subprocess.CalledProcessError) as exc:
        info["commit"] = skipped(f"git: {exc}")
    return info
