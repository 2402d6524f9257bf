""":func:`carpus.io.atomic.output_files`: a set of files moved into place together, or
none of them (issue 17). The truth is the previous files' bytes."""

from __future__ import annotations

import pytest

from carpus.errors import CarpusError
from carpus.io.atomic import output_files


def _state(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_all_files_replaced_together_with_their_names_staged(tmp_path):
    a, b = tmp_path / "x.csv", tmp_path / "x.png"
    a.write_bytes(b"old csv")
    b.write_bytes(b"old png")
    with output_files(a, b) as (sa, sb):
        assert (sa.name, sb.name) == ("x.csv", "x.png") and sa.parent != tmp_path
        sa.write_bytes(b"new csv")
        sb.write_bytes(b"new png")
        assert a.read_bytes() == b"old csv" and b.read_bytes() == b"old png"  # nothing moved yet
    assert _state(tmp_path) == {"x.csv": b"new csv", "x.png": b"new png"}


@pytest.mark.parametrize("how", ["raises", "second file missing"])
def test_a_failed_set_leaves_the_previous_files(tmp_path, how):
    a, b = tmp_path / "x.csv", tmp_path / "x.png"
    a.write_bytes(b"old csv")
    b.write_bytes(b"old png")
    with pytest.raises((CarpusError, RuntimeError)) as info, output_files(a, b) as (sa, sb):
        sa.write_bytes(b"new csv")
        if how == "raises":
            sb.write_bytes(b"half")
            raise RuntimeError("writer failed")
    if how == "second file missing":
        assert str(info.value) == f"cannot write {b}: it was not written"
    assert _state(tmp_path) == {"x.csv": b"old csv", "x.png": b"old png"}


def test_a_destination_that_is_a_folder_is_one_error_naming_it(tmp_path):
    a, b = tmp_path / "x.csv", tmp_path / "x.png"
    b.mkdir()
    with pytest.raises(CarpusError, match=r"^cannot write .*x\.png: it is a folder$"), \
            output_files(a, b):
        pytest.fail("the body must not run")
    assert [p.name for p in tmp_path.iterdir()] == ["x.png"]
