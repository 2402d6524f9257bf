"""Analog channels of C3D files (bipolar EMG, force or torque, goniometers) via ``ezc3d``.

A C3D file (Motion Lab Systems, "The C3D File Format User Guide") stores marker points
at the point rate and analog channels at an integer multiple of it. Only the analog
part is read here: the ``ANALOG`` group's ``LABELS``, ``UNITS`` and ``RATE``, and the
samples as ``ezc3d`` returns them, which are already in physical units (the C3D rule
``(stored value - OFFSET) × SCALE × GEN_SCALE`` applied by ezc3d). Time runs from 0 s
at the first analog sample; the header's first-frame number is not added.

``ezc3d`` (pyomeca, a required dependency of carpus) is imported on first use, so the
rest of :mod:`carpus.emg` works without it; its absence gives one
:class:`~carpus.errors.CarpusError` saying how to install it.
"""

from __future__ import annotations

import math
import os
import secrets
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from carpus._readonly import frozen
from carpus.errors import CarpusError, FileFormatError

__all__ = ["AnalogRecord", "read_c3d_analogs", "write_c3d_analogs"]

FloatArray = NDArray[np.float64]


def _ezc3d() -> Any:
    try:
        import ezc3d
    except ImportError:  # pragma: no cover - ezc3d is a dependency
        raise CarpusError("reading C3D files needs the ezc3d package: pip install 'ezc3d>=1.5'"
                          ) from None
    return ezc3d


@dataclass(frozen=True, slots=True, kw_only=True)
class AnalogRecord:
    """The analog channels of one C3D file.

    Attributes
    ----------
    path : the file read (for messages).
    rate : Hz, the analog sample rate (``ANALOG:RATE``).
    labels : channel labels (``ANALOG:LABELS``, surrounding spaces removed).
    units : channel units (``ANALOG:UNITS``; "" where the file gives none).
    data : (n_t, n_channels) samples in physical units.
    """

    path: Path
    rate: float
    labels: tuple[str, ...]
    units: tuple[str, ...]
    data: FloatArray

    def __post_init__(self) -> None:
        d = frozen(np.asarray(self.data, dtype=np.float64))
        if d.ndim != 2 or d.shape[1] != len(self.labels):
            raise CarpusError(f"{self.path}: analog data of shape {d.shape} for "
                              f"{len(self.labels)} labels")
        if len(self.units) != len(self.labels):
            raise CarpusError(f"{self.path}: {len(self.units)} units for {len(self.labels)} "
                              "analog labels")
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise FileFormatError(f"{self.path}: ANALOG:RATE must be > 0 Hz; got {self.rate!r}")
        object.__setattr__(self, "data", d)
        object.__setattr__(self, "labels", tuple(self.labels))
        object.__setattr__(self, "units", tuple(self.units))

    @property
    def time(self) -> FloatArray:
        """(n_t,) s from 0 at the first analog sample."""
        return np.arange(self.data.shape[0]) / self.rate

    def channel(self, label: str, what: str = "channel") -> FloatArray:
        """(n_t,) samples of the channel called ``label``; finite, or a named error."""
        if label not in self.labels:
            raise FileFormatError(f"{self.path}: no analog {what} {label!r}; channels: "
                                  f"{', '.join(self.labels) or '(none)'}")
        if self.labels.count(label) > 1:
            raise FileFormatError(f"{self.path}: analog label {label!r} appears "
                                  f"{self.labels.count(label)} times")
        x = self.data[:, self.labels.index(label)]
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise FileFormatError(f"{self.path}: analog {what} {label!r} sample {bad[0]}: "
                                  f"{float(x[bad[0]])!r} is not finite")
        return x


def read_c3d_analogs(path: str | Path) -> AnalogRecord:
    """The analog channels of a C3D file (see the module docstring).

    Raises
    ------
    CarpusError
        No such file, or ``ezc3d`` missing.
    FileFormatError
        ezc3d cannot parse the file, or it has no analog channels.
    """
    p = Path(path)
    if not p.is_file():
        raise CarpusError(f"{p}: no such C3D file")
    ezc3d = _ezc3d()
    try:
        c = ezc3d.c3d(str(p))
    except Exception as exc:  # noqa: BLE001 - ezc3d raises RuntimeError, IndexError, ... on a bad file
        raise FileFormatError(f"{p}: not a readable C3D file ({type(exc).__name__}: "
                              f"{str(exc).strip() or 'no detail'})") from None
    analog = c["parameters"].get("ANALOG", {})
    labels = [str(x).strip() for x in analog.get("LABELS", {}).get("value", [])]
    data = np.asarray(c["data"]["analogs"], dtype=np.float64)
    if not labels or data.size == 0:
        raise FileFormatError(f"{p}: the C3D file has no analog channels")
    rate = analog.get("RATE", {}).get("value", [])
    if len(rate) < 1:
        raise FileFormatError(f"{p}: the C3D file has no ANALOG:RATE")
    units = [str(x).strip() for x in analog.get("UNITS", {}).get("value", [])]
    units = (units + [""] * len(labels))[: len(labels)]
    # ezc3d: (1, n_channels, n_samples)
    samples = data.reshape(data.shape[-2], data.shape[-1]).T
    if samples.shape[1] != len(labels):
        raise FileFormatError(f"{p}: {samples.shape[1]} analog channels but {len(labels)} "
                              "labels")
    return AnalogRecord(path=p, rate=float(rate[0]), labels=tuple(labels), units=tuple(units),
                        data=samples)


def write_c3d_analogs(path: str | Path, rate: float, channels: Mapping[str, ArrayLike], *,
                      units: Sequence[str] | None = None, point_rate: float | None = None
                      ) -> Path:
    """Write analog channels (no markers) to a C3D file, atomically.

    Parameters
    ----------
    path : destination ``.c3d``.
    rate : Hz, the analog rate; an integer multiple of ``point_rate``.
    channels : label → (n_t,) samples, equal lengths, finite (stored as 32-bit floats,
        so about 7 significant digits).
    units : one per channel (default "").
    point_rate : Hz, default the largest divisor of ``rate`` not above 100 Hz that
        divides ``n_t`` samples into whole frames (the file's frame rate).
    """
    ezc3d = _ezc3d()
    labels = tuple(channels)
    if not labels:
        raise CarpusError(f"{path}: no channels to write")
    data = np.stack([np.asarray(channels[k], dtype=np.float64) for k in labels])
    if data.ndim != 2 or not np.all(np.isfinite(data)):
        raise CarpusError(f"{path}: channels must be finite 1-D arrays of equal length")
    n = data.shape[1]
    fs = float(rate)
    if point_rate is None:
        ratio = next((r for r in range(max(1, math.ceil(fs / 100.0)), n + 1)
                      if abs(fs / r - round(fs / r)) < 1e-9 and n % r == 0), n)
    else:
        ratio = fs / float(point_rate)
        if abs(ratio - round(ratio)) > 1e-9 or n % round(ratio):
            raise CarpusError(f"{path}: analog rate {fs:g} Hz must be a whole multiple of the "
                              f"point rate {point_rate:g} Hz and {n} samples whole frames")
    ratio = int(round(ratio))
    u = tuple(units) if units is not None else ("",) * len(labels)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [fs / ratio]
    c["parameters"]["POINT"]["LABELS"]["value"] = ()
    c["parameters"]["ANALOG"]["RATE"]["value"] = [fs]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = labels
    c["parameters"]["ANALOG"]["UNITS"]["value"] = u
    c["data"]["points"] = np.zeros((4, 0, n // ratio))
    c["data"]["analogs"] = data[None]
    target = Path(path)
    # ezc3d appends ".c3d" to a name without it, so the temporary file keeps the suffix
    tmp = target.with_name(f".{target.stem}.{secrets.token_hex(6)}.tmp.c3d")
    try:
        c.write(str(tmp))
        os.replace(tmp, target)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, (OSError, RuntimeError)):
            raise CarpusError(f"cannot write {target}: {exc}") from None
        raise
    return target
