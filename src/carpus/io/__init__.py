"""File input and output: OpenSim/CSV time-series tables, result files, atomic writes.

Nothing else in carpus writes files; the CLI calls these."""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._lazy import lazy_exports

#: Module -> the public names it defines, imported on first use (PEP 562).
_EXPORTS: dict[str, tuple[str, ...]] = {
    "carpus.io.atomic": ("atomic_path", "atomic_write_bytes", "atomic_write_text",
                         "ensure_writable_dir"),
    "carpus.io.outputs": ("save_figure", "write_json", "write_records_csv", "write_sweep_csv"),
    "carpus.io.tables": ("Table", "read_table", "table_from_arrays", "write_table"),
}

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

if TYPE_CHECKING:
    from carpus.io.atomic import (
        atomic_path,
        atomic_write_bytes,
        atomic_write_text,
        ensure_writable_dir,
    )
    from carpus.io.outputs import save_figure, write_json, write_records_csv, write_sweep_csv
    from carpus.io.tables import Table, read_table, table_from_arrays, write_table

__all__ = [
    "Table",
    "read_table",
    "write_table",
    "table_from_arrays",
    "atomic_path",
    "atomic_write_text",
    "atomic_write_bytes",
    "ensure_writable_dir",
    "save_figure",
    "write_json",
    "write_records_csv",
    "write_sweep_csv",
]
