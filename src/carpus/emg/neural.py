"""Neural input: motor-unit discharge times → cumulative spike trains (spec 2.1).

A cumulative spike train (CST) is the sum over the motor units of a group of their
discharge impulse trains, sampled at the EMG rate (2048 Hz for the HD-EMG grids of
the CEINMS wrist paper). Each discharge adds one count to the sample it falls in,
``k = floor((t - t0) fs)`` (Negro et al. 2016; the paper's Table I groups CST_FLE
and CST_EXT).

Discharge files are long-format CSV, one row per discharge::

    group,unit,time_s
    CST_FLE,0,0.1234
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from carpus.errors import CarpusError, FileFormatError
from carpus.io import write_records_csv

__all__ = ["MotorUnitDischarges", "cumulative_spike_train", "read_discharges", "write_discharges"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class MotorUnitDischarges:
    """Discharge times of the motor units of one or more groups.

    Attributes
    ----------
    units : mapping group name → tuple of (n_discharges_j,) arrays, seconds, one
        array per motor unit, sorted.
    """

    units: Mapping[str, tuple[FloatArray, ...]]

    def __post_init__(self) -> None:
        clean: dict[str, tuple[FloatArray, ...]] = {}
        for group, trains in self.units.items():
            arrays = []
            for j, times in enumerate(trains):
                t = np.sort(np.asarray(times, dtype=np.float64).ravel())
                if not np.all(np.isfinite(t)):
                    raise CarpusError(f"discharges: group {group!r} unit {j} has a non-finite time")
                t.setflags(write=False)
                arrays.append(t)
            clean[str(group)] = tuple(arrays)
        object.__setattr__(self, "units", clean)

    @property
    def groups(self) -> tuple[str, ...]:
        """Group names in order."""
        return tuple(self.units)

    def n_units(self, group: str) -> int:
        """Number of motor units of ``group``."""
        return len(self.units[group])

    def cst(self, group: str, sample_rate: float, n_samples: int, *, t0: float = 0.0
            ) -> FloatArray:
        """The cumulative spike train of ``group``; see :func:`cumulative_spike_train`."""
        if group not in self.units:
            raise CarpusError(f"no discharges for group {group!r}; groups: {', '.join(self.units)}")
        return cumulative_spike_train(self.units[group], sample_rate, n_samples, t0=t0,
                                      label=group)


def cumulative_spike_train(units: Sequence[ArrayLike], sample_rate: float, n_samples: int, *,
                           t0: float = 0.0, label: str = "group") -> FloatArray:
    """Sum of the motor-unit impulse trains (counts per sample), shape ``(n_samples,)``.

    Parameters
    ----------
    units : sequence of (n_j,) arrays, discharge times (s) of each motor unit.
    sample_rate : Hz, the EMG rate (> 0).
    n_samples : number of samples; the trial spans ``[t0, t0 + n_samples / fs)``.
    t0 : s, time of the first sample.
    label : name used in error messages.

    Raises
    ------
    CarpusError
        A discharge outside the trial span (naming the unit and time), or bad rates.
    """
    fs = float(sample_rate)
    if not (math.isfinite(fs) and fs > 0):
        raise CarpusError(f"sample_rate must be finite and > 0 Hz; got {sample_rate!r}")
    if int(n_samples) != n_samples or n_samples < 1:
        raise CarpusError(f"n_samples must be a positive integer; got {n_samples!r}")
    n = int(n_samples)
    cst = np.zeros(n)
    end = t0 + n / fs
    for j, times in enumerate(units):
        t = np.asarray(times, dtype=np.float64).ravel()
        if t.size == 0:
            continue
        bad = ~np.isfinite(t) | (t < t0) | (t >= end)
        if np.any(bad):
            first = float(t[bad][0])
            raise CarpusError(
                f"{label} unit {j}: discharge at t = {first:.6g} s lies outside the trial "
                f"[{t0:.6g}, {end:.6g}) s ({int(bad.sum())} such discharge(s))")
        k = np.minimum(np.floor((t - t0) * fs + 1e-9).astype(np.int64), n - 1)
        np.add.at(cst, k, 1.0)
    return cst


def read_discharges(path: str | Path) -> MotorUnitDischarges:
    """Read a long-format discharge CSV (``group,unit,time_s``)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise FileFormatError(f"{p}: cannot read discharges ({exc.strerror or exc})") from None
    rows = list(csv.reader(line for line in text.splitlines() if not line.startswith("#")))
    if not rows or [c.strip() for c in rows[0]] != ["group", "unit", "time_s"]:
        raise FileFormatError(f"{p}: expected the header 'group,unit,time_s'")
    units: dict[str, dict[int, list[float]]] = {}
    for lineno, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        try:
            group, unit, time = row[0].strip(), int(row[1]), float(row[2])
        except (ValueError, IndexError):
            raise FileFormatError(f"{p}: line {lineno}: expected group,unit,time_s; "
                                  f"got {','.join(row)!r}") from None
        units.setdefault(group, {}).setdefault(unit, []).append(time)
    return MotorUnitDischarges(units={g: tuple(np.array(u[k]) for k in sorted(u))
                                      for g, u in units.items()})


def write_discharges(discharges: MotorUnitDischarges, path: str | Path) -> Path:
    """Write discharges as long-format CSV (atomic)."""
    rows = [(g, j, float(t)) for g, trains in discharges.units.items()
            for j, times in enumerate(trains) for t in times]
    return write_records_csv(path, ["group", "unit", "time_s"], rows)
