"""OpenSim .sto/.mot and CSV tables: parsing, exact round trip, errors, atomic writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import carpus.io.tables as tables_module
from carpus.errors import CarpusError, FileFormatError, UnknownNameError
from carpus.io import (
    Table,
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    ensure_writable_dir,
    read_table,
    table_from_arrays,
    write_table,
)

MOT = """\
Coordinates
version=1
nRows=3
nColumns=3
inDegrees=yes
DataRate=100.000000

Units are S.I. units (second, meters, Newtons, ...)
If the header above contains a line with 'inDegrees', this indicates whether rotational values are in degrees (yes) or radians (no).

endheader
time\tflexion\tdeviation
      0.00000000\t     30.00000000\t     -5.50000000
      0.01000000\t     31.25000000\t     -5.25000000
      0.02000000\t     32.50000000\t     -5.00000000
"""

GOOD_HEADER = "walk\nversion=1\nnRows={n}\nnColumns=2\ninDegrees=no\nendheader\ntime\tq\n"


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _awkward_table() -> Table:
    rng = np.random.default_rng(7)
    data = rng.standard_normal((20, 4)) * 10.0 ** rng.integers(-300, 300, size=(20, 4))
    data[0] = [1e-300, -0.0, 1.0 / 3.0, 1.7976931348623157e308]
    data[1] = [5e-324, 0.1, -2.0 / 3.0, 123456789012345678.0]
    return Table(
        labels=("time", "a", "b c", "d"),
        data=data,
        name="awkward",
        in_degrees=False,
        metadata=(("DataRate", "100.000000"), ("OpenSimVersion", "4.5")),
        comments=("Units are S.I. units (second, meters, Newtons, ...)", "", "free text"),
    )


def test_parses_opensim4_mot(tmp_path: Path) -> None:
    t = read_table(_write(tmp_path, "walk.mot", MOT))
    assert t.labels == ("time", "flexion", "deviation")
    assert t.name == "Coordinates"
    assert t.in_degrees is True
    assert t.metadata == (("DataRate", "100.000000"),)
    assert t.comments[1].startswith("Units are S.I. units")
    assert len(t.comments) == 4  # two blank lines preserved
    np.testing.assert_array_equal(t.time, [0.0, 0.01, 0.02])
    np.testing.assert_array_equal(t.column("deviation"), [-5.5, -5.25, -5.0])
    assert t.data.shape == (3, 3) and not t.data.flags.writeable
    with pytest.raises(UnknownNameError, match="unknown column 'nope'.*deviation, flexion"):
        t.column("nope")


def test_parses_whitespace_separated_and_no_counts(tmp_path: Path) -> None:
    text = "version=1\nendheader\ntime  q1  q2\n0 1 2\n\n0.5 3 4\n\n"
    t = read_table(_write(tmp_path, "old.sto", text))
    assert t.name == "" and t.in_degrees is None and t.labels == ("time", "q1", "q2")
    np.testing.assert_array_equal(t.data, [[0, 1, 2], [0.5, 3, 4]])


def test_csv_with_comments(tmp_path: Path) -> None:
    text = "# name=trial\n# recorded today\ntime, a\n0,1.5\n1,-2\n"
    t = read_table(_write(tmp_path, "t.csv", text))
    assert t.name == "trial" and t.comments == ("recorded today",)
    assert t.labels == ("time", "a")
    np.testing.assert_array_equal(t.data, [[0, 1.5], [1, -2]])


@pytest.mark.parametrize("suffix", [".sto", ".mot", ".csv"])
def test_round_trip_is_exact(tmp_path: Path, suffix: str) -> None:
    table = _awkward_table()
    first = write_table(table, tmp_path / f"a{suffix}")
    back = read_table(first)
    assert back.data.tobytes() == table.data.tobytes()  # bit-identical, incl. -0.0
    assert back == table
    second = write_table(back, tmp_path / f"b{suffix}")
    assert first.read_bytes() == second.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"a{suffix}", f"b{suffix}"]


def test_table_from_arrays_and_with_columns() -> None:
    t = table_from_arrays([0.0, 0.1], {"q": [1.0, 2.0]}, name="x", in_degrees=True)
    assert t.labels == ("time", "q") and t.in_degrees is True
    t2 = t.with_columns({"q": [3.0, 4.0], "r": [5.0, 6.0]})
    assert t2.labels == ("time", "q", "r")
    np.testing.assert_array_equal(t2.data, [[0.0, 3.0, 5.0], [0.1, 4.0, 6.0]])
    with pytest.raises(FileFormatError, match="'q'"):
        table_from_arrays([0.0, 0.1], {"q": [1.0]})
    with pytest.raises(FileFormatError, match="3 labels"):
        Table(labels=("time", "a", "b"), data=np.zeros((2, 2)))
    with pytest.raises(FileFormatError, match="2-D"):
        Table(labels=("time",), data=np.zeros(3))


@pytest.mark.parametrize(
    ("name", "text", "pieces"),
    [
        ("walk.mot", GOOD_HEADER.format(n=3) + "0\t1\n1\t2\n", ["nRows=3", "2 data rows"]),
        ("walk.mot", GOOD_HEADER.format(n=2) + "0\t1\n1\tabc\n", ["line 9", "'q'", "'abc'"]),
        ("walk.mot", "walk\nendheader\ntime\tq\tr\n0\t\t1\n", ["line 4", "'q'", "empty"]),
        ("walk.mot", GOOD_HEADER.format(n=2) + "0\t1\n1\t2\t3\n", ["line 9", "found 3"]),
        ("walk.mot", GOOD_HEADER.format(n=2).replace("nColumns=2", "nColumns=5") + "0\t1\n1\t2\n",
         ["walk.mot", "nColumns=5", "2 columns"]),
        ("walk.mot", "walk\nnRows=1\ntime\tq\n0\t1\n", ["walk.mot", "endheader"]),
        ("walk.mot", GOOD_HEADER.format(n="ten") + "0\t1\n", ["walk.mot", "nRows='ten'", "line 3"]),
        ("walk.mot", GOOD_HEADER.format(n=1).replace("=no", "=maybe") + "0\t1\n",
         ["walk.mot", "inDegrees='maybe'"]),
        ("walk.sto", GOOD_HEADER.format(n=1) + "0\t1_0\n", ["walk.sto", "'1_0'"]),
        ("walk.csv", "time,q\n0,1\n1,x\n", ["walk.csv", "line 3", "'q'", "'x'"]),
        ("walk.csv", "time,q\n0,1\n1\n", ["walk.csv", "line 3", "found 1"]),
        ("walk.txt", "time q\n0 1\n", ["walk.txt", "'.txt'"]),
    ],
)
def test_bad_input_names_file_and_field(
    tmp_path: Path, name: str, text: str, pieces: list[str]
) -> None:
    path = _write(tmp_path, name, text)
    with pytest.raises(FileFormatError) as info:
        read_table(path)
    for piece in [name, *pieces]:
        assert piece in str(info.value)


def test_missing_file_and_unknown_write_suffix(tmp_path: Path) -> None:
    with pytest.raises(CarpusError, match="nothere.sto"):
        read_table(tmp_path / "nothere.sto")
    with pytest.raises(FileFormatError, match=r"out\.xlsx.*'\.xlsx'"):
        write_table(_awkward_table(), tmp_path / "out.xlsx")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("existing", [False, True])
def test_failed_write_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, existing: bool
) -> None:
    dest = tmp_path / "out.sto"
    if existing:
        dest.write_text("old")
    calls = 0

    def failing_repr(x: float) -> str:
        nonlocal calls
        calls += 1
        if calls > 30:  # header and several rows are already written
            raise RuntimeError("boom")
        return float.__repr__(x)

    monkeypatch.setattr(tables_module, "repr", failing_repr, raising=False)
    with pytest.raises(RuntimeError, match="boom"):
        write_table(_awkward_table(), dest)
    assert calls > 30
    assert sorted(p.name for p in tmp_path.iterdir()) == (["out.sto"] if existing else [])
    if existing:
        assert dest.read_text() == "old"


def test_atomic_helpers(tmp_path: Path) -> None:
    assert atomic_write_text(tmp_path / "a.txt", "héllo\n").read_bytes() == "héllo\n".encode()
    assert atomic_write_bytes(tmp_path / "b.bin", b"\x00\x01").read_bytes() == b"\x00\x01"
    with pytest.raises(ZeroDivisionError):
        with atomic_path(tmp_path / "c.txt") as tmp:
            assert tmp.parent == tmp_path and tmp.name.startswith(".c.txt.")
            assert tmp.name.endswith(".tmp")
            tmp.write_text("partial")
            1 / 0  # noqa: B018
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.bin"]
    with pytest.raises(CarpusError, match="missing"):
        atomic_write_text(tmp_path / "missing" / "x.txt", "x")
    (tmp_path / "adir").mkdir()
    with pytest.raises(CarpusError, match="adir"):
        atomic_write_text(tmp_path / "adir", "x")  # destination is a folder
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "adir", "b.bin"]


def test_ensure_writable_dir(tmp_path: Path) -> None:
    made = ensure_writable_dir(tmp_path / "x" / "y")
    assert made.is_dir() and list(made.iterdir()) == []
    blocker = tmp_path / "file.txt"
    blocker.write_text("")
    for bad in (blocker / "sub", blocker):
        with pytest.raises(CarpusError, match=f"cannot write to folder {bad}"):
            ensure_writable_dir(bad)
