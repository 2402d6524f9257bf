"""Time-series tables: OpenSim ``.sto``/``.mot`` and CSV, read and written exactly.

Floats are written with :func:`repr` (shortest round-trip form), so
``read_table(write_table(t, p))`` gives bit-identical data and writing the result
again gives identical bytes.

OpenSim layout written::

    <name>
    version=1
    nRows=<n_rows>
    nColumns=<n_cols>
    inDegrees=yes|no        (only if ``in_degrees`` is not None)
    <key>=<value>           (``metadata``, in order)
    <comment>               (``comments``, in order)
    endheader
    time<TAB>label1<TAB>...
    <rows, tab separated>

CSV layout written: ``# name=<name>``, ``# inDegrees=yes|no``, ``# <key>=<value>``
and ``# <comment>`` lines, then the comma-separated labels and rows.

Reading refuses (one line naming the file, the line and the value; issue 17): text
that is not UTF-8, a column label given twice, two ``inDegrees`` lines that disagree,
and a file whose parsing would need more memory than the limit
(:func:`carpus.io.validate.memory_limit`; about 15 times the file's size, measured
on a 32-MB, 10^6-row ``.mot``). Checks that need a model (the angle unit, ranges, time
steps) are :func:`carpus.io.validate.checked_motion`.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, NoReturn

import numpy as np
from numpy.typing import ArrayLike

from carpus._types import FloatArray, StrPath
from carpus.errors import CarpusError, FileFormatError, unknown
from carpus.io.atomic import atomic_path

__all__ = ["Table", "read_table", "table_from_arrays", "write_table"]


_OPENSIM_SUFFIXES = (".sto", ".mot")
_CSV_SUFFIXES = (".csv",)
_KEY_VALUE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_.\-]*)\s*=\s*(.*?)\s*$")
_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
_REGENERATED = frozenset({"version", "nrows", "ncolumns", "indegrees"})


def _check_line(what: str, text: str) -> None:
    if "\n" in text or "\r" in text:
        raise FileFormatError(f"Table: {what} {text!r} must not contain a line break")


@dataclass(frozen=True, slots=True, kw_only=True)
class Table:
    """A time-series table: labelled float64 columns plus header information.

    Attributes
    ----------
    labels : tuple of str
        Column labels (n_cols,); the first is usually ``"time"``.
    data : numpy.ndarray
        Values (n_rows, n_cols), float64, read-only. Units are those of the file
        (OpenSim: seconds, metres, newtons; angles in degrees if ``in_degrees``).
    name : str
        First header line of an OpenSim file (e.g. ``"Coordinates"``).
    in_degrees : bool or None
        OpenSim ``inDegrees`` flag; None if the file has none.
    metadata : tuple of (str, str)
        Other ``key=value`` header lines in order (e.g. ``("DataRate", "100.000000")``).
    comments : tuple of str
        Free-text header lines in order.
    """

    labels: tuple[str, ...]
    data: FloatArray
    name: str = ""
    in_degrees: bool | None = None
    metadata: tuple[tuple[str, str], ...] = ()
    comments: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        labels = tuple(self.labels)
        if not labels:
            raise FileFormatError("Table: there must be at least one column label")
        for label in labels:
            if not isinstance(label, str) or not label or label != label.strip() or any(
                c in label for c in "\t\n\r"
            ):
                raise FileFormatError(
                    f"Table: column label {label!r} must be a non-empty string without "
                    "surrounding spaces, tabs or line breaks"
                )
        try:
            data = np.array(self.data, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise FileFormatError(f"Table: data must be numeric: {exc}") from exc
        if data.ndim != 2:
            raise FileFormatError(
                f"Table: data must be 2-D (n_rows, n_cols); got shape {data.shape}"
            )
        if data.shape[1] != len(labels):
            raise FileFormatError(
                f"Table: data has {data.shape[1]} columns but there are {len(labels)} labels"
            )
        data.setflags(write=False)
        metadata = tuple((str(k), str(v)) for k, v in self.metadata)
        for key, value in metadata:
            if not _KEY.match(key) or key.lower() in _REGENERATED:
                raise FileFormatError(
                    f"Table: metadata key {key!r} must be an identifier other than "
                    "version, nRows, nColumns, inDegrees"
                )
            _check_line(f"metadata value for {key!r}", value)
        comments = tuple(str(c) for c in self.comments)
        for comment in comments:
            _check_line("comment", comment)
        _check_line("name", self.name)
        if self.in_degrees is not None and not isinstance(self.in_degrees, bool):
            raise FileFormatError(
                f"Table: in_degrees must be True, False or None, not {self.in_degrees!r}"
            )
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "metadata", metadata)
        object.__setattr__(self, "comments", comments)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Table):
            return NotImplemented
        return (
            self.labels == other.labels
            and self.name == other.name
            and self.in_degrees == other.in_degrees
            and self.metadata == other.metadata
            and self.comments == other.comments
            and self.data.shape == other.data.shape
            and bool(np.array_equal(self.data, other.data, equal_nan=True))
        )

    def __hash__(self) -> int:
        return hash((self.labels, self.data.shape, self.name, self.in_degrees, self.metadata))

    @property
    def n_rows(self) -> int:
        """Number of rows (time samples)."""
        return int(self.data.shape[0])

    def column(self, label: str) -> FloatArray:
        """The column ``label`` (n_rows,), read-only view.

        Raises
        ------
        UnknownNameError
            If there is no such column; the message lists the labels.
        """
        try:
            index = self.labels.index(label)
        except ValueError:
            raise unknown("column", label, self.labels) from None
        return self.data[:, index]

    @property
    def time(self) -> FloatArray:
        """The ``"time"`` column (n_rows,), seconds."""
        return self.column("time")

    def with_columns(self, columns: Mapping[str, ArrayLike]) -> Table:
        """A copy with the given columns (n_rows,) replaced, or appended if new."""
        labels = list(self.labels)
        data = [self.data[:, i] for i in range(len(labels))]
        for label, values in columns.items():
            col = np.asarray(values, dtype=np.float64)
            if col.shape != (self.n_rows,):
                raise FileFormatError(
                    f"Table: column {label!r} has shape {col.shape}; expected ({self.n_rows},)"
                )
            if label in labels:
                data[labels.index(label)] = col
            else:
                labels.append(label)
                data.append(col)
        return Table(
            labels=tuple(labels),
            data=np.stack(data, axis=1),
            name=self.name,
            in_degrees=self.in_degrees,
            metadata=self.metadata,
            comments=self.comments,
        )


def table_from_arrays(
    time: ArrayLike,
    columns: Mapping[str, ArrayLike],
    *,
    name: str = "",
    in_degrees: bool | None = None,
) -> Table:
    """Build a :class:`Table` with labels ``("time", *columns)``.

    Parameters
    ----------
    time : array_like
        Times (n_rows,), seconds.
    columns : mapping of str to array_like
        Each column (n_rows,), in the order given.
    """
    t = np.asarray(time, dtype=np.float64)
    if t.ndim != 1:
        raise FileFormatError(f"table_from_arrays: time must be 1-D; got shape {t.shape}")
    cols = [t]
    for label, values in columns.items():
        if label == "time":
            raise FileFormatError("table_from_arrays: 'time' must not also be in columns")
        col = np.asarray(values, dtype=np.float64)
        if col.shape != t.shape:
            raise FileFormatError(
                f"table_from_arrays: column {label!r} has shape {col.shape}; "
                f"expected {t.shape} like time"
            )
        cols.append(col)
    return Table(
        labels=("time", *columns), data=np.stack(cols, axis=1), name=name, in_degrees=in_degrees
    )


# ----------------------------------------------------------------------------- reading


def _suffix(path: Path, action: str) -> str:
    suffix = path.suffix.lower()
    if suffix not in _OPENSIM_SUFFIXES + _CSV_SUFFIXES:
        raise FileFormatError(
            f"{path}: cannot {action} a table with suffix {path.suffix!r}; "
            "use .sto, .mot or .csv"
        )
    return suffix


def read_table(path: StrPath) -> Table:
    """Read an OpenSim ``.sto``/``.mot`` or a ``.csv`` table, chosen by suffix.

    Raises
    ------
    FileFormatError
        The message names the file, the line and the offending field or value.
    CarpusError
        If the file cannot be read.
    """
    from carpus.io.validate import check_memory, read_text

    p = Path(path)
    suffix = _suffix(p, "read")
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise CarpusError(f"cannot read {p}: {exc.strerror or exc}") from None
    # parsing holds the text, its lines and one Python float per cell (~ 15x the file, measured on a 32-MB .mot)
    check_memory(20.0 * size, f"reading {p} ({size} bytes)")
    lines = read_text(p, "table").splitlines()
    if suffix in _OPENSIM_SUFFIXES:
        return _parse_opensim(p, lines)
    return _parse_csv(p, lines)


class _Header:
    """Collects header lines: name, inDegrees, nRows/nColumns, metadata, comments."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.name = ""
        self.in_degrees: bool | None = None
        self.n_rows: tuple[int, int] | None = None  # (value, line number)
        self.n_cols: tuple[int, int] | None = None
        self.metadata: list[tuple[str, str]] = []
        self.comments: list[str] = []

    def add(self, lineno: int, line: str, *, name_key: bool) -> None:
        match = _KEY_VALUE.match(line)
        if match is None:
            self.comments.append(line.rstrip())
            return
        key, value = match.groups()
        low = key.lower()
        if name_key and low == "name":
            self.name = value
        elif low == "version":
            pass
        elif low in ("nrows", "ncolumns"):
            try:
                n = int(value)
            except ValueError:
                raise FileFormatError(
                    f"{self.path}: line {lineno}: header {key}={value!r} is not an integer"
                ) from None
            if low == "nrows":
                self.n_rows = (n, lineno)
            else:
                self.n_cols = (n, lineno)
        elif low == "indegrees":
            if value.lower() not in ("yes", "no"):
                raise FileFormatError(
                    f"{self.path}: line {lineno}: header {key}={value!r} must be 'yes' or 'no'"
                )
            flag = value.lower() == "yes"
            if self.in_degrees is not None and self.in_degrees != flag:
                raise FileFormatError(
                    f"{self.path}: line {lineno}: header {key}={value!r} contradicts an "
                    f"earlier inDegrees={'yes' if self.in_degrees else 'no'}"
                )
            self.in_degrees = flag
        else:
            self.metadata.append((key, value))

    def table(self, labels: list[str], rows: list[list[float]], label_line: int) -> Table:
        if self.n_cols is not None and self.n_cols[0] != len(labels):
            raise FileFormatError(
                f"{self.path}: header nColumns={self.n_cols[0]} (line {self.n_cols[1]}) but "
                f"the label line {label_line} has {len(labels)} columns"
            )
        if self.n_rows is not None and self.n_rows[0] != len(rows):
            raise FileFormatError(
                f"{self.path}: header nRows={self.n_rows[0]} but {len(rows)} data rows "
                "were found"
            )
        data = np.array(rows, dtype=np.float64).reshape(len(rows), len(labels))
        return Table(
            labels=tuple(labels),
            data=data,
            name=self.name,
            in_degrees=self.in_degrees,
            metadata=tuple(self.metadata),
            comments=tuple(self.comments),
        )


def _check_labels(path: Path, lineno: int, labels: list[str]) -> None:
    seen: dict[str, int] = {}
    for j, label in enumerate(labels, 1):
        if not label:
            raise FileFormatError(f"{path}: line {lineno}: column label {j} is empty")
        if label in seen:
            raise FileFormatError(
                f"{path}: line {lineno}: column {label!r} appears twice (columns {seen[label]} "
                f"and {j})"
            )
        seen[label] = j


def _split_tabs_or_spaces(line: str) -> list[str]:
    return line.split("\t") if "\t" in line else line.split()


def _split_commas(line: str) -> list[str]:
    return line.split(",")


def _parse_rows(
    path: Path,
    lines: Sequence[str],
    start: int,
    labels: Sequence[str],
    split: Callable[[str], list[str]],
) -> list[list[float]]:
    """Parse ``lines[start:]`` into rows; ``start`` is 0-based, messages are 1-based."""
    n_cols = len(labels)
    rows: list[list[float]] = []
    for lineno in range(start + 1, len(lines) + 1):
        line = lines[lineno - 1].strip()
        if not line:
            continue
        cells = split(line)
        if len(cells) != n_cols:
            raise FileFormatError(
                f"{path}: line {lineno}: expected {n_cols} values (one per label) but "
                f"found {len(cells)}"
            )
        try:
            if "_" in line:  # float() accepts "1_000"; a table must not
                raise ValueError
            rows.append([float(c) for c in cells])
        except ValueError:
            _raise_bad_cell(path, lineno, labels, cells)
    return rows


def _raise_bad_cell(
    path: Path, lineno: int, labels: Sequence[str], cells: Iterable[str]
) -> NoReturn:
    for label, cell in zip(labels, cells):
        if not cell.strip():
            raise FileFormatError(f"{path}: line {lineno} column {label!r}: empty cell")
        try:
            if "_" in cell:
                raise ValueError
            float(cell)
        except ValueError:
            raise FileFormatError(
                f"{path}: line {lineno} column {label!r}: cannot parse {cell.strip()!r} "
                "as a number"
            ) from None
    raise AssertionError("unreachable")  # pragma: no cover


def _parse_opensim(path: Path, lines: list[str]) -> Table:
    end = next((i for i, line in enumerate(lines) if line.strip() == "endheader"), None)
    if end is None:
        raise FileFormatError(
            f"{path}: no 'endheader' line found; an OpenSim .sto/.mot header must end "
            "with a line 'endheader'"
        )
    header = _Header(path)
    first = 0
    if end > 0 and "=" not in lines[0]:
        header.name = lines[0].strip()
        first = 1
    for i in range(first, end):
        header.add(i + 1, lines[i], name_key=False)
    label_index = next((i for i in range(end + 1, len(lines)) if lines[i].strip()), None)
    if label_index is None:
        raise FileFormatError(f"{path}: no column labels after 'endheader' (line {end + 1})")
    label_line = lines[label_index].strip()
    labels = [s.strip() for s in _split_tabs_or_spaces(label_line)]
    _check_labels(path, label_index + 1, labels)
    rows = _parse_rows(path, lines, label_index + 1, labels, _split_tabs_or_spaces)
    return header.table(labels, rows, label_index + 1)


def _parse_csv(path: Path, lines: list[str]) -> Table:
    header = _Header(path)
    label_index = None
    for i, line in enumerate(lines):
        if line.startswith("#"):
            body = line[1:]
            header.add(i + 1, body.removeprefix(" "), name_key=True)
        elif line.strip():
            label_index = i
            break
    if label_index is None:
        raise FileFormatError(f"{path}: no label line found (expected e.g. 'time,a,b')")
    labels = [s.strip() for s in next(csv.reader([lines[label_index]]))]
    _check_labels(path, label_index + 1, labels)
    rows = _parse_rows(path, lines, label_index + 1, labels, _split_commas)
    return header.table(labels, rows, label_index + 1)


# ----------------------------------------------------------------------------- writing


def _header_lines(table: Table, path: Path, *, csv_style: bool) -> list[str]:
    """Header lines (without ``#`` or ``endheader``); check they will read back the same."""
    for comment in table.comments:
        if _KEY_VALUE.match(comment) or comment.strip() == "endheader":
            raise CarpusError(
                f"cannot write {path}: comment {comment!r} would be read back as a "
                "key=value or endheader line"
            )
    lines: list[str] = []
    if csv_style:
        for key, _ in table.metadata:
            if key.lower() == "name":
                raise CarpusError(f"cannot write {path}: metadata key {key!r} is reserved in CSV")
        if table.name.strip():
            lines.append(f"name={table.name.strip()}")
    else:
        if "=" in table.name:
            raise CarpusError(f"cannot write {path}: table name {table.name!r} contains '='")
        lines += [
            table.name.strip() or "carpus",
            "version=1",
            f"nRows={table.n_rows}",
            f"nColumns={len(table.labels)}",
        ]
    if table.in_degrees is not None:
        lines.append(f"inDegrees={'yes' if table.in_degrees else 'no'}")
    lines += [f"{key}={value.strip()}" for key, value in table.metadata]
    lines += [comment.rstrip() for comment in table.comments]
    return lines


def _csv_label(label: str) -> str:
    if any(c in label for c in ',"#'):
        return '"' + label.replace('"', '""') + '"'
    return label


def _write_rows(fh: IO[str], data: FloatArray, sep: str) -> None:
    for row in data:
        fh.write(sep.join(map(repr, row.tolist())) + "\n")


def write_table(table: Table, path: StrPath) -> Path:
    """Write ``table`` atomically as OpenSim ``.sto``/``.mot`` or ``.csv`` (by suffix).

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    FileFormatError
        Unknown suffix.
    CarpusError
        The file cannot be written, or the header would not read back the same.
    """
    p = Path(path)
    suffix = _suffix(p, "write")
    is_csv = suffix in _CSV_SUFFIXES
    header = _header_lines(table, p, csv_style=is_csv)
    with atomic_path(p) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        if is_csv:
            fh.writelines(f"# {line}\n" if line else "#\n" for line in header)
            fh.write(",".join(map(_csv_label, table.labels)) + "\n")
            _write_rows(fh, table.data, ",")
        else:
            fh.writelines(f"{line}\n" for line in header)
            fh.write("endheader\n" + "\t".join(table.labels) + "\n")
            _write_rows(fh, table.data, "\t")
    return p
