"""Validation at the edges: text encoding, declared JSON schemas, sizes and motion checks.

Every reader of a user file goes through one of these helpers, so that a bad file
gives **one line** naming the file, the field and the value, as a
:class:`~carpus.errors.CarpusError` subclass (the CLI prints ``carpus: error: ...``
and exits with code 2):

* :func:`read_text` — UTF-8 (an optional BOM) or ``FileFormatError`` naming the
  first invalid byte and its offset;
* :func:`load_json` — JSON in UTF-8 without duplicate keys; the ``NaN``/``Infinity``
  literals (which RFC 8259 does not allow) are decoded as floats so that the schema
  names the field holding them (every schema here refuses non-finite floats);
* :func:`validated` — a ``pydantic`` schema applied to a decoded document; the first
  error becomes ``"<file>: field <a.b[2]>: <reason>; got <value>"``;
* :func:`memory_limit`, :func:`check_memory` — a run's memory is estimated before
  anything is allocated and refused above a limit (default: half of the machine's
  RAM, or of the cgroup limit when that is smaller; ``--max-memory`` on the CLI);
* :func:`checked_motion` — a motion table against a model: stated unit, finite,
  strictly increasing time with steps of at least 1e-9 s, no duplicate columns, and
  angles within each coordinate's range plus a margin (which catches degrees read as
  radians).

The schemas of the formats that several modules read (HD-EMG sidecar, decomposition
summary, EMG parameters) are declared here; ``subject.json``'s is in
:mod:`carpus.emg.subject`.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from carpus._types import StrPath
from carpus.errors import CarpusError, FileFormatError

__all__ = [
    "MIN_TIME_STEP_S",
    "RANGE_MARGIN_RAD",
    "DecompositionInfo",
    "HDEMGSidecar",
    "MemoryLimitError",
    "ParametersDocument",
    "StrictSchema",
    "check_memory",
    "check_numeric_array",
    "check_range",
    "check_time",
    "checked_motion",
    "format_bytes",
    "load_json",
    "memory_limit",
    "parse_bytes",
    "read_moment_arm_csv",
    "read_parameters_document",
    "read_pcsa_csv",
    "read_text",
    "short",
    "validated",
]

S = TypeVar("S", bound=BaseModel)

#: Smallest time step accepted in a motion or signal file (s), issue 17.
MIN_TIME_STEP_S = 1e-9
#: How far (rad) a rotational coordinate of a motion file may go beyond the model's
#: range before the file is refused [DEFAULT]: 45°, well above what a lab's marker
#: noise gives, well below what degrees read as radians give (70° → 4011°).
RANGE_MARGIN_RAD = math.radians(45.0)
#: The same for sliding coordinates (m) [DEFAULT].
RANGE_MARGIN_M = 0.05


class MemoryLimitError(CarpusError):
    """A run would need more memory than the limit; the message gives the estimate."""


# ----------------------------------------------------------------------------- text


def short(value: object, limit: int = 60) -> str:
    """``repr(value)`` on one line, cut to ``limit`` characters."""
    text = repr(value).replace("\n", "\\n").replace("\r", "\\r")
    return text if len(text) <= limit else text[: limit - 3] + "..."


def read_text(path: StrPath, what: str = "file") -> str:
    """The text of ``path``, decoded as UTF-8 (a leading BOM is dropped).

    Raises
    ------
    FileFormatError
        ``"<path>: not UTF-8 text (byte 0xff at offset 12)"``, or a NUL byte (binary).
    CarpusError
        The file cannot be read.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except IsADirectoryError:
        raise CarpusError(f"{p}: is a folder, expected a {what}") from None
    except FileNotFoundError:
        raise CarpusError(f"{p}: no such {what}") from None
    except OSError as exc:
        raise CarpusError(f"cannot read {p}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FileFormatError(
            f"{p}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); "
            f"save the {what} as UTF-8"
        ) from None
    nul = text.find("\x00")
    if nul >= 0:
        raise FileFormatError(f"{p}: binary data (a NUL byte at offset {nul}); expected a "
                              f"text {what}")
    return text


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"key {k!r} appears twice in one object")
        out[k] = v
    return out


def load_json(path: StrPath, what: str = "JSON file") -> Any:
    """JSON from ``path`` (see the module docstring); validate it with :func:`validated`.

    Raises
    ------
    FileFormatError
        Encoding, syntax (with its line and column) or a duplicate key.
    """
    p = Path(path)
    text = read_text(p, what)
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"{p}: not valid JSON ({exc.msg}, line {exc.lineno} column "
                              f"{exc.colno})") from None
    except RecursionError:
        raise FileFormatError(f"{p}: JSON nested too deeply") from None
    except ValueError as exc:
        raise FileFormatError(f"{p}: invalid JSON: {exc}") from None


class StrictSchema(BaseModel):
    """Base of the declared file schemas: strict types (no ``"1"`` for 1, no ``true``
    for 1.0), finite floats only, unknown keys ignored, frozen."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False, extra="ignore", frozen=True)


def _loc(loc: Sequence[int | str]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(document)"


def validated(schema: type[S], data: Any, path: StrPath, prefix: str = "") -> S:
    """``schema.model_validate(data)`` with its first error as one line.

    Parameters
    ----------
    schema : a :class:`pydantic.BaseModel` subclass (usually a :class:`StrictSchema`).
    data : the decoded document.
    path : the file, for the message.
    prefix : prepended to the field path (e.g. ``"grids"``).

    Raises
    ------
    FileFormatError
        ``"<path>: field <loc>: <reason>; got <value> (and N more problems)"``.
    """
    try:
        return schema.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        first = errors[0]
        loc = _loc(first.get("loc", ()))
        if prefix:
            loc = prefix if loc == "(document)" else f"{prefix}.{loc}"
        msg = str(first.get("msg", "invalid")).removeprefix("Value error, ")
        more = f" (and {len(errors) - 1} more problem{'s' * (len(errors) > 2)})" \
            if len(errors) > 1 else ""
        got = "" if first.get("type") == "missing" else f"; got {short(first.get('input'))}"
        raise FileFormatError(f"{path}: field {loc}: {msg}{got}{more}") from None


# ----------------------------------------------------------------------------- memory

_UNITS = {"": 1, "b": 1, "k": 1 << 10, "kb": 1 << 10, "kib": 1 << 10, "m": 1 << 20,
          "mb": 1 << 20, "mib": 1 << 20, "g": 1 << 30, "gb": 1 << 30, "gib": 1 << 30,
          "t": 1 << 40, "tb": 1 << 40, "tib": 1 << 40}
_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*$")


def format_bytes(n: float) -> str:
    """``1.5e9`` → ``"1.4 GiB"``."""
    if not math.isfinite(n):
        return "an unbounded amount"
    for unit, size in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} B"


def parse_bytes(text: str, option: str = "--max-memory") -> int:
    """``"4G"``, ``"512MiB"``, ``"1e9"`` → bytes (binary multiples).

    Raises
    ------
    CarpusError
        Not a positive size.
    """
    m = _SIZE.match(str(text))
    unit = m.group(2).lower() if m else ""
    if m is None or unit not in _UNITS:
        raise CarpusError(f"invalid {option} {text!r}: expected a size such as 4G, 512M or "
                          "1e9 (bytes)")
    value = float(m.group(1)) * _UNITS[unit]
    if not (math.isfinite(value) and value >= 1):
        raise CarpusError(f"invalid {option} {text!r}: must be at least 1 byte")
    return int(value)


def _machine_memory() -> int:
    """Physical RAM (bytes), capped by a cgroup v2/v1 limit when one is set."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        total = 8 << 30
    for f in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(f).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and 0 < int(text) < total:
            total = int(text)
    return int(total)


def memory_limit(max_memory: str | int | None = None) -> int:
    """The memory limit (bytes): ``max_memory`` (a size, see :func:`parse_bytes`), else
    the ``CARPUS_MAX_MEMORY`` environment variable, else half the machine's RAM."""
    if isinstance(max_memory, int):
        if max_memory < 1:
            raise CarpusError(f"invalid --max-memory {max_memory}: must be at least 1 byte")
        return max_memory
    if max_memory is not None:
        return parse_bytes(max_memory)
    env = os.environ.get("CARPUS_MAX_MEMORY")
    if env:
        return parse_bytes(env, "CARPUS_MAX_MEMORY")
    return _machine_memory() // 2


def check_memory(estimate: float, what: str, *, limit: str | int | None = None,
                 hint: str = "") -> None:
    """Refuse a run whose estimated memory exceeds the limit.

    Parameters
    ----------
    estimate : bytes the run would allocate (an upper estimate).
    what : the run, e.g. ``"static-opt: 1000000001 frames"``.
    limit : see :func:`memory_limit`.
    hint : appended to the message (e.g. which option to lower).

    Raises
    ------
    MemoryLimitError
        ``"<what> needs about 37.3 GiB, above the limit of 11.0 GiB (half the RAM;
        --max-memory); <hint>"``.
    """
    cap = memory_limit(limit)
    if not (estimate <= cap):  # also refuses NaN
        src = "--max-memory" if limit is not None else (
            "CARPUS_MAX_MEMORY" if os.environ.get("CARPUS_MAX_MEMORY") else
            "half the RAM; raise it with --max-memory")
        raise MemoryLimitError(f"{what} needs about {format_bytes(estimate)}, above the limit of "
                               f"{format_bytes(cap)} ({src})" + (f"; {hint}" if hint else ""))


# ----------------------------------------------------------------------------- arrays and time


def check_numeric_array(a: np.ndarray, path: StrPath, what: str = "data") -> np.ndarray:
    """A real, finite float64 copy of ``a`` (strings, objects, structured, complex refused).

    Raises
    ------
    FileFormatError
        Naming the file, the dtype or the first non-finite element.
    """
    arr = np.asarray(a)
    if arr.dtype.names is not None:
        raise FileFormatError(f"{path}: {what}: structured array (fields "
                              f"{', '.join(arr.dtype.names)}); expected plain numbers")
    if np.iscomplexobj(arr):
        raise FileFormatError(f"{path}: {what}: complex values (dtype {arr.dtype}); expected "
                              "real numbers")
    if arr.dtype.kind not in "biuf":
        raise FileFormatError(f"{path}: {what}: dtype {arr.dtype} is not numeric; expected "
                              "real numbers")
    out = np.asarray(arr, dtype=np.float64)
    if out.size and not np.all(np.isfinite(out)):
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(out))[0])
        raise FileFormatError(f"{path}: {what}{list(idx)}: {float(out[idx])!r} is not finite")
    return out


def check_time(t: np.ndarray, source: str, column: str = "time") -> None:
    """Finite, strictly increasing times with steps of at least :data:`MIN_TIME_STEP_S`.

    Raises
    ------
    FileFormatError
        Naming the source, the row and the values.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise FileFormatError(f"{source}: column {column!r} is empty")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise FileFormatError(f"{source}: column {column!r} row {bad[0] + 1}: {float(t[bad[0]])!r} "
                              "is not finite")
    if t.size > 1:
        step = np.diff(t)
        k = np.flatnonzero(~(step >= MIN_TIME_STEP_S))
        if k.size:
            i = int(k[0])
            kind = "does not increase" if step[i] <= 0 else \
                f"steps by {step[i]:.3g} s, below {MIN_TIME_STEP_S:g} s"
            raise FileFormatError(f"{source}: column {column!r} {kind} at row {i + 2} "
                                  f"({float(t[i])!r} then {float(t[i + 1])!r})")


def check_range(model: Any, values: np.ndarray, coordinates: Sequence[int], *, source: str,
                degrees: bool = False, margin: float = RANGE_MARGIN_RAD,
                margin_m: float = RANGE_MARGIN_M, rows: bool = True) -> None:
    """Refuse coordinate values beyond the model's range by more than a margin.

    Parameters
    ----------
    model : the compiled model (``coordinate_range`` (n_dof, 2) rad or m).
    values : (n, len(coordinates)) the values, degrees for rotational coordinates when
        ``degrees`` else rad; m for sliders.
    coordinates : the model index of each column.
    source : named in the message (a file, or ``"--sine 1e+06"``).
    rows : name the row (1-based) in the message.

    Raises
    ------
    FileFormatError
        ``"<source>: column 'flexion' row 3: 4011 rad is beyond the coordinate's range
        [-90, 90] deg by more than 45 deg; degrees read as radians?"``.
    """
    values = np.asarray(values, dtype=np.float64).reshape(-1, len(coordinates))
    rng = np.asarray(model.coordinate_range, dtype=np.float64)
    for k, j in enumerate(coordinates):
        col = values[:, k]
        rot = bool(model.coordinate_rotational[j])
        value = np.deg2rad(col) if (rot and degrees) else col
        lo, hi = float(rng[j, 0]), float(rng[j, 1])
        pad = margin if rot else margin_m
        out = np.flatnonzero(~((value >= lo - pad) & (value <= hi + pad)))
        if not out.size:
            continue
        i = int(out[0])
        name = model.coordinate_names[j]
        if rot:
            shown = f"{col[i]:.6g} {'deg' if degrees else 'rad'}"
            span = f"[{math.degrees(lo):.6g}, {math.degrees(hi):.6g}] deg"
            tip = "; degrees read as radians?" if not degrees and abs(col[i]) > 2 * math.pi \
                else ""
            tol = f"{math.degrees(pad):g} deg"
        else:
            shown, span, tip, tol = f"{col[i]:.6g} m", f"[{lo:.6g}, {hi:.6g}] m", "", f"{pad:g} m"
        at = f"column {name!r} row {i + 1}" if rows else f"coordinate {name!r}"
        raise FileFormatError(f"{source}: {at}: {shown} is beyond the coordinate's range "
                              f"{span} by more than {tol}{tip}")


def checked_motion(table: Any, model: Any, *, source: str, degrees: bool | None = None,
                   margin: float = RANGE_MARGIN_RAD, margin_m: float = RANGE_MARGIN_M) -> Any:
    """``table`` (a :class:`carpus.io.Table`) checked as a motion of ``model``.

    Parameters
    ----------
    table : the motion; ``time`` (s) and coordinate columns.
    model : the compiled model; its ``coordinate_range`` (n_dof, 2) rad (m for sliders).
    source : the file, for the messages.
    degrees : the unit given on the command line (``--degrees``: True, ``--radians``:
        False, None: the file's ``inDegrees``).
    margin, margin_m : how far beyond the range a rotational (rad) or sliding (m)
        coordinate may go (:data:`RANGE_MARGIN_RAD`, :data:`RANGE_MARGIN_M`).

    Returns
    -------
    Table
        ``table`` with ``in_degrees`` set to the unit used.

    Raises
    ------
    FileFormatError
        Duplicate columns, no stated unit (with rotational columns), a unit contradicting
        the file's, bad time, a non-finite angle, or an angle beyond range + margin.
    """
    import dataclasses

    labels = tuple(table.labels)
    seen: set[str] = set()
    for label in labels:
        if label in seen:
            raise FileFormatError(f"{source}: column {label!r} appears twice")
        seen.add(label)
    if "time" not in labels:
        raise FileFormatError(f"{source}: no 'time' column (columns: {', '.join(labels)})")
    check_time(table.column("time"), source)
    used = [(j, c) for j, c in enumerate(model.coordinate_names) if c in labels]
    rotational = [c for j, c in used if model.coordinate_rotational[j]]
    file_unit = table.in_degrees
    if degrees is not None and file_unit is not None and degrees != file_unit:
        raise FileFormatError(
            f"{source}: the file says inDegrees={'yes' if file_unit else 'no'} but "
            f"{'--degrees' if degrees else '--radians'} was given")
    unit = degrees if degrees is not None else file_unit
    if unit is None and rotational:
        raise FileFormatError(
            f"{source}: the angle unit is not stated (columns {', '.join(rotational)}); add "
            "'inDegrees=yes' (or no) to the header, or pass --degrees or --radians")
    q = np.zeros((table.n_rows, len(used)))
    for k, (_, c) in enumerate(used):
        col = np.asarray(table.column(c), dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            raise FileFormatError(f"{source}: column {c!r} row {bad[0] + 1}: {float(col[bad[0]])!r} is "
                                  "not finite")
        q[:, k] = col
    check_range(model, q, [j for j, _ in used], source=source, degrees=bool(unit),
                margin=margin, margin_m=margin_m)
    if unit is not table.in_degrees and unit is not None:
        table = dataclasses.replace(table, in_degrees=unit)
    return table


# ----------------------------------------------------------------------------- schemas


class _GridEntry(StrictSchema):
    name: str | None = Field(default=None, min_length=1, max_length=200)
    layout: str | dict[str, Any] = Field(description="a known layout name or a full description")


class HDEMGSidecar(StrictSchema):
    """The JSON sidecar of an HD-EMG array file (:mod:`carpus.emg.hdemg.formats`).

    ``sample_rate_hz`` in [100, 1e6] Hz [DEFAULT: plausible amplifier rates], ``t0_s``
    finite, ``units`` V/mV/uV, ``grids`` a non-empty list with unique names.
    """

    format: str | None = None
    sample_rate_hz: float = Field(ge=100.0, le=1e6)
    units: str = "V"
    t0_s: float = Field(default=0.0, ge=-1e7, le=1e7)
    orientation: Literal["samples_by_channels", "channels_by_samples"] | None = None
    variable: str | None = Field(default=None, min_length=1)
    grids: list[_GridEntry] = Field(min_length=1, max_length=64)

    @field_validator("units")
    @classmethod
    def _units(cls, v: str) -> str:
        if v.lower() not in ("v", "mv", "uv", "µv"):
            raise ValueError("must be V, mV or uV")
        return v

    @field_validator("grids")
    @classmethod
    def _unique(cls, v: list[_GridEntry]) -> list[_GridEntry]:
        names = [g.name for g in v if g.name is not None]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"grid name {dup[0]!r} appears twice")
        return v


class DecompositionInfo(StrictSchema):
    """The ``decomposition.json`` that ``carpus hdemg decompose`` writes (fields read back)."""

    sample_rate_hz: float = Field(ge=100.0, le=1e6)
    n_samples: int | None = Field(default=None, ge=1)
    grids: list[str] | None = None
    #: SHA-256 of the ``discharges.csv`` written with it (absent in older folders)
    discharges_sha256: str | None = Field(default=None, pattern=r"^[0-9a-f]{64}$")


class _MuscleParameters(StrictSchema):
    name: str = Field(min_length=1, max_length=200)
    max_isometric_force_N: float = Field(gt=0.0, le=1e5)
    optimal_fiber_length_m: float = Field(gt=0.0, le=2.0)
    tendon_slack_length_m: float = Field(ge=0.0, le=5.0)
    pennation_angle_rad: float = Field(ge=0.0, lt=math.pi / 2)
    max_contraction_velocity_lopt_per_s: float = Field(gt=0.0, le=100.0)
    strength: float = Field(gt=0.0, le=100.0)
    gamma: float = Field(ge=0.0, le=10.0)
    damping: float = Field(ge=0.0, le=100.0)
    c1: float = Field(gt=-1.0, lt=1.0)
    c2: float = Field(gt=-1.0, lt=1.0)
    shape: float = Field(gt=-3.0, lt=0.0)


class ParametersDocument(StrictSchema):
    """A ``carpus.emg.SubjectParameters/1`` document (``emg calibrate -o p.json``).

    Ranges are physical (positive forces and lengths, pennation below 90°) and the
    CEINMS activation bounds (−1 < C1, C2 < 1, −3 < A < 0; Lloyd & Besier 2003).
    Muscle names are unique.
    """

    format: str | None = None
    curve_family: str = "ceinms"
    delay_s: float = Field(ge=0.0, le=1.0)
    muscles: list[_MuscleParameters] = Field(min_length=1, max_length=1000)

    @model_validator(mode="after")
    def _unique(self) -> ParametersDocument:
        names = [m.name for m in self.muscles]
        for n in names:
            if names.count(n) > 1:
                raise ValueError(f"muscle {n!r} appears twice")
        return self


def read_parameters_document(path: StrPath) -> dict[str, Any]:
    """A parameters JSON, validated against :class:`ParametersDocument`; the decoded dict.

    Raises
    ------
    FileFormatError
        One line naming the file, the field and the value.
    """
    d = load_json(path, "parameters file")
    validated(ParametersDocument, d, path)
    return d


def _csv_rows(p: Path, what: str) -> list[list[str]]:
    """The non-blank, non-comment rows of the UTF-8 CSV file ``p``."""
    import csv
    import io

    text = read_text(p, "CSV file")
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise FileFormatError(f"{p}: empty; expected columns {what}")
    return rows


def _csv_table(p: Path, what: str, required: Sequence[str]
               ) -> tuple[list[str], Iterator[tuple[int, list[str]]]]:
    """The header of CSV ``p`` (each ``required`` column once) and its body rows.

    Returns
    -------
    header : list of str
        The stripped column names.
    body : iterator of (line number, row)
        Lazily, so that a row's field count is checked when the caller reaches it.
    """
    rows = _csv_rows(p, what)
    header = [c.strip() for c in rows[0]]
    for col in required:
        if header.count(col) != 1:
            raise FileFormatError(f"{p}: line 1: expected one column {col!r}; got columns "
                                  f"{short(', '.join(header))}")

    def body() -> Iterator[tuple[int, list[str]]]:
        for k, r in enumerate(rows[1:], start=2):
            if len(r) != len(header):
                raise FileFormatError(f"{p}: line {k}: {len(r)} fields, the header has "
                                      f"{len(header)}")
            yield k, r

    return header, body()


def _csv_known(p: Path, line: int, field: str, value: str, known: Sequence[str]) -> None:
    """Refuse ``value`` of column ``field`` unless it is one of ``known`` (names)."""
    if value not in known:
        raise FileFormatError(f"{p}: line {line}: field {field!r}: unknown {field} "
                              f"{short(value)}; available: {', '.join(known)}")


def _csv_number(p: Path, line: int, field: str, cell: str) -> float:
    """``cell`` of column ``field`` as a float (not yet checked finite)."""
    try:
        return float(cell)
    except ValueError:
        raise FileFormatError(f"{p}: line {line}: field {field!r}: {short(cell)} is not a "
                              "number") from None


def read_pcsa_csv(path: StrPath, muscle_names: Sequence[str]) -> dict[str, float]:
    """PCSAs (m²) from a CSV with columns ``muscle, pcsa_cm2`` (cm²).

    The one reader of this format: ``carpus compare-datasets --variant pcsa=FILE`` and
    the studies' ``dataset.pcsa`` choices use it; the variant itself is built from
    the returned mapping by :func:`carpus.models.variants.with_pcsa`.

    Checks: UTF-8, the two columns (once each), known and unique muscles, finite values
    in (0, 1000] cm² [DEFAULT: above any human muscle's PCSA].

    Raises
    ------
    FileFormatError
        One line naming the file, the line, the field and the value.
    """
    p = Path(path)
    header, body = _csv_table(p, "'muscle' and 'pcsa_cm2'", ("muscle", "pcsa_cm2"))
    im, iv = header.index("muscle"), header.index("pcsa_cm2")
    out: dict[str, float] = {}
    for k, r in body:
        name, cell = r[im].strip(), r[iv].strip()
        _csv_known(p, k, "muscle", name, muscle_names)
        if name in out:
            raise FileFormatError(f"{p}: line {k}: field 'muscle': {name!r} appears twice")
        v = _csv_number(p, k, "pcsa_cm2", cell)
        if not (math.isfinite(v) and 0.0 < v <= 1000.0):
            raise FileFormatError(f"{p}: line {k}: field 'pcsa_cm2': {short(cell)} must be a "
                                  "finite number in (0, 1000] cm²")
        out[name] = v * 1e-4
    if not out:
        raise FileFormatError(f"{p}: no muscle rows after the header")
    return out


def read_moment_arm_csv(path: StrPath, muscle_names: Sequence[str],
                        coordinate_names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Moment-arm regressions from a CSV with columns ``muscle, coordinate, c0, c1, ...``.

    Row ``(muscle, coordinate, c0..cK)`` is ``r(q) = sum_k c_k q^k`` in m with ``q``
    in rad, OpenSim's sign (r = -dL/dq); an empty coefficient cell is 0. Checks:
    UTF-8, the columns (``muscle`` and ``coordinate`` once each, ``c<k>`` at least
    one), known muscles and coordinates, a (muscle, coordinate) pair once, finite
    numbers. The variant is built from the result by
    :func:`carpus.models.variants.with_moment_arm_polynomials`.

    Returns
    -------
    dict
        ``{muscle: {coordinate: (K + 1,) float64 coefficients (m / rad^k)}}``.

    Raises
    ------
    FileFormatError
        One line naming the file, the line, the field and the value.
    """
    import numpy as np

    p = Path(path)
    header, body = _csv_table(p, "'muscle', 'coordinate', 'c0', 'c1', ...",
                              ("muscle", "coordinate"))
    coef = sorted((c for c in header if c.startswith("c") and c[1:].isdigit()),
                  key=lambda c: int(c[1:]))
    if not coef:
        raise FileFormatError(f"{p}: line 1: expected coefficient columns 'c0', 'c1', ...; "
                              f"got columns {short(', '.join(header))}")
    if len(set(coef)) != len(coef):
        raise FileFormatError(f"{p}: line 1: a coefficient column appears twice")
    im, ic = header.index("muscle"), header.index("coordinate")
    out: dict[str, dict[str, Any]] = {}
    for k, r in body:
        name, coord = r[im].strip(), r[ic].strip()
        _csv_known(p, k, "muscle", name, muscle_names)
        _csv_known(p, k, "coordinate", coord, coordinate_names)
        if coord in out.get(name, {}):
            raise FileFormatError(f"{p}: line {k}: muscle {name!r} and coordinate {coord!r} "
                                  "appear twice")
        values = []
        for c in coef:
            cell = r[header.index(c)].strip() or "0"
            v = _csv_number(p, k, c, cell)
            if not math.isfinite(v):
                raise FileFormatError(f"{p}: line {k}: field {c!r}: {short(cell)} is not finite")
            values.append(v)
        out.setdefault(name, {})[coord] = np.array(values, dtype=np.float64)
    if not out:
        raise FileFormatError(f"{p}: no rows after the header")
    return out
