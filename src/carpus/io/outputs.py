"""Writers for result files other than time-series tables: figures, JSON, CSV records.

All of them write atomically (temporary file, then rename) through
:mod:`carpus.io.atomic`, so no output is ever left half-written.

Every JSON file is strict JSON (RFC 8259): :func:`write_json` passes the object through
:func:`strict_json`, which writes a non-finite float (NaN, ±inf, which Python's
``json`` would write as the bare tokens ``NaN``/``Infinity`` that ``JSON.parse`` and
jq reject) as ``null`` and adds a sibling ``"<key>_status"`` saying why, unless the
caller already gave one. numpy scalars and arrays become plain numbers and lists.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from carpus._types import StrPath
from carpus.io.atomic import atomic_path, atomic_write_text

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from carpus.geometry.sweep import CoordinateSweep

__all__ = ["save_figure", "write_json", "strict_json", "json_text", "write_records_csv", "write_sweep_csv", "sweep_rows"]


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


def _describe(x: float) -> str:
    return "not computed (NaN)" if math.isnan(x) else f"not finite ({'+' if x > 0 else '-'}inf)"


def _clean(obj: Any) -> tuple[Any, str | None]:
    """(strict copy of ``obj``, reason if ``obj`` or a list element was not finite)."""
    import numpy as np

    if isinstance(obj, np.ndarray):
        obj = obj.tolist()
    elif isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, bool) or obj is None or isinstance(obj, (int, str)):
        return obj, None
    if isinstance(obj, float):
        return (obj, None) if math.isfinite(obj) else (None, _describe(obj))
    if isinstance(obj, Mapping):
        return strict_json(obj), None
    if isinstance(obj, (list, tuple)):
        items = [_clean(v) for v in obj]
        bad = [r for _, r in items if r is not None]
        reason = None
        if bad:
            reason = f"{len(bad)} of {len(items)} values {bad[0]}, written as null"
        return [v for v, _ in items], reason
    if isinstance(obj, os.PathLike):
        return os.fspath(obj), None
    raise TypeError(f"write_json: {type(obj).__name__} is not JSON serialisable")


def strict_json(obj: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``obj`` that is strict JSON: no NaN or infinity anywhere.

    A non-finite float becomes ``None`` (JSON ``null``); in a mapping, the key gets a
    sibling ``"<key>_status"`` with the reason (``"not computed (NaN)"``,
    ``"not finite (+inf)"``, or for a list ``"2 of 5 values not computed (NaN), written
    as null"``) unless ``obj`` already holds that key, in which case the caller's
    reason is kept. numpy scalars and arrays become Python numbers and lists,
    tuples become lists, paths become strings; keys must be strings.

    Raises
    ------
    TypeError
        A value that JSON cannot hold (as :func:`json.dumps` would).
    """
    out: dict[str, Any] = {}
    for key, value in obj.items():
        if not isinstance(key, str):
            raise TypeError(f"write_json: keys must be strings; got {key!r}")
        clean, reason = _clean(value)
        out[key] = clean
        if reason is not None and f"{key}_status" not in obj:
            out[f"{key}_status"] = reason
    return out


def json_text(obj: Any) -> str:
    """Indented strict JSON text of ``obj`` (see :func:`strict_json`), newline-terminated."""
    clean = strict_json(obj) if isinstance(obj, Mapping) else _clean(obj)[0]
    return json.dumps(clean, indent=2, sort_keys=False, allow_nan=False) + "\n"


def write_json(obj: Any, path: StrPath) -> Path:
    """Write ``obj`` as indented, strict JSON atomically (see :func:`strict_json`)."""
    return atomic_write_text(path, json_text(obj))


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
