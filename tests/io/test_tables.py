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


# ----------------------------------------------------------------------------- issue 17


def test_encoding_duplicates_and_contradictory_flags(tmp_path: Path) -> None:
    bad = tmp_path / "latin.mot"
    bad.write_bytes(b"m\nversion=1\ninDegrees=yes\n# caf\xe9\nendheader\ntime\ta\n0\t1\n")
    with pytest.raises(FileFormatError, match=r"latin.mot: not UTF-8 text \(byte 0xe9 at offset 31\)"):
        read_table(bad)
    dup = tmp_path / "dup.csv"
    dup.write_text("# inDegrees=yes\ntime,flexion,flexion\n0,1,2\n")
    with pytest.raises(FileFormatError, match=r"line 2: column 'flexion' appears twice \(columns 2 and 3\)"):
        read_table(dup)
    two = tmp_path / "two.mot"
    two.write_text("m\ninDegrees=yes\ninDegrees=no\nendheader\ntime\ta\n0\t1\n")
    with pytest.raises(FileFormatError, match=r"line 3: header inDegrees='no' contradicts an earlier inDegrees=yes"):
        read_table(two)
    same = tmp_path / "same.mot"
    same.write_text("m\ninDegrees=yes\ninDegrees=yes\nendheader\ntime\ta\n0\t1\n")
    assert read_table(same).in_degrees is True


def test_size_is_checked_before_parsing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from carpus.io.validate import MemoryLimitError

    path = write_table(table_from_arrays(np.arange(100.0), {"a": np.zeros(100)}), tmp_path / "t.sto")
    monkeypatch.setenv("CARPUS_MAX_MEMORY", "1K")
    with pytest.raises(MemoryLimitError, match=r"reading .*t.sto \(\d+ bytes\) needs about .* KiB, "
                                                r"above the limit of 1.0 KiB \(CARPUS_MAX_MEMORY\)"):
        read_table(path)
    monkeypatch.delenv("CARPUS_MAX_MEMORY")
    assert read_table(path).n_rows == 100


def test_sizes_parse_and_print() -> None:
    from carpus.io.validate import format_bytes, memory_limit, parse_bytes

    assert parse_bytes("4G") == 4 * 2**30 and parse_bytes("512MiB") == 512 * 2**20
    assert parse_bytes("1e9") == 10**9 and parse_bytes("1.5k") == 1536
    for text in ("", "abc", "-1G", "0", "4X", "nan"):
        with pytest.raises(CarpusError, match="invalid --max-memory"):
            parse_bytes(text)
    assert format_bytes(37.3 * 2**30) == "37.3 GiB" and format_bytes(512) == "512 B"
    assert memory_limit("2M") == 2 * 2**20 and memory_limit() >= 2**20


def test_time_and_motion_checks(monsabert) -> None:
    from carpus.io.validate import check_time, checked_motion

    check_time(np.array([0.0, 1e-9, 2e-9]), "m")
    for t, msg in (([0, 1, 1], "does not increase at row 3"), ([0, 1e-12], "steps by 1e-12 s"),
                   ([0, np.nan], "row 2: nan is not finite")):
        with pytest.raises(FileFormatError, match=msg):
            check_time(np.array(t, dtype=float), "m")
    t = np.arange(3.0)

    def motion(flex, in_degrees):
        return table_from_arrays(t, {"flexion": np.full(3, flex), "deviation": np.zeros(3)},
                                 in_degrees=in_degrees)

    # range [-90, 90] deg plus the 45-deg margin: 134.9 passes, 135.1 does not
    assert checked_motion(motion(134.9, True), monsabert, source="m").in_degrees is True
    with pytest.raises(FileFormatError, match=r"135.1 deg is beyond the coordinate's range \[-90, 90\] deg"):
        checked_motion(motion(135.1, True), monsabert, source="m")
    with pytest.raises(FileFormatError, match="70 rad is beyond .*degrees read as radians"):
        checked_motion(motion(70.0, False), monsabert, source="m")
    with pytest.raises(FileFormatError, match="angle unit is not stated"):
        checked_motion(motion(10.0, None), monsabert, source="m")
    assert checked_motion(motion(10.0, None), monsabert, source="m", degrees=True).in_degrees
    with pytest.raises(FileFormatError, match="the file says inDegrees=no but --degrees"):
        checked_motion(motion(1.0, False), monsabert, source="m", degrees=True)
