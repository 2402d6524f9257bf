"""Writers for result files other than time-series tables: figures, JSON, CSV records.

All of them write atomically (temporary file, then rename) through
:mod:`carpus.io.atomic`, so no output is ever left half-written.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from carpus.io.atomic import atomic_path, atomic_write_text

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from carpus.geometry.sweep import CoordinateSweep

__all__ = ["save_figure", "write_json", "write_records_csv", "write_sweep_csv", "sweep_rows"]

StrPath = str | os.PathLike[str]


def save_figure(fig: Figure, path: StrPath, dpi: int = 120) -> Path:
    """Save a matplotlib figure (format from the suffix) atomically, then close it."""
    import matplotlib.pyplot as plt

    target = Path(path)
    try:
        with atomic_path(target) as tmp:
            fig.savefig(tmp, dpi=dpi, format=target.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return target


def write_json(obj: Any, path: StrPath) -> Path:
    """Write ``obj`` as indented JSON atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def write_records_csv(path: StrPath, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
    """Write rows under ``header`` as CSV atomically; floats keep full precision."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([repr(v) if isinstance(v, float) else v for v in row])
    return atomic_write_text(path, buf.getvalue())


def sweep_rows(sweep: CoordinateSweep) -> tuple[list[str], list[list[Any]]]:
    """Long-format rows of a sweep: muscle, pose (deg), length (m), moment arms (m)."""
    import numpy as np

    rot = np.asarray(sweep.coordinate_rotational, dtype=bool)
    header = ["muscle", *[f"{c}_{'deg' if r else 'm'}" for c, r in zip(sweep.coordinate_names, rot, strict=True)],
              "length_m",
              *[f"moment_arm_{c}_{'m' if r else 'unitless'}" for c, r in zip(sweep.coordinate_names, rot, strict=True)]]
    q_deg = np.where(rot, np.rad2deg(sweep.q), sweep.q)
    rows: list[list[Any]] = []
    for i, name in enumerate(sweep.muscle_names):
        for k in range(len(sweep.q)):
            rows.append([name, *map(float, q_deg[k]), float(sweep.length[k, i]),
                         *map(float, sweep.moment_arms[k, i])])
    return header, rows


def write_sweep_csv(sweep: CoordinateSweep, path: StrPath) -> Path:
    """Write a coordinate sweep in the ``moment-arms`` CLI format."""
    header, rows = sweep_rows(sweep)
    return write_records_csv(path, header, rows)
