"""File input and output: OpenSim/CSV time-series tables, result files, atomic writes.

Nothing else in carpus writes files; the CLI calls these."""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._lazy import lazy_exports

#: The public names are imported on first use (PEP 562), from the modules that the
#: ``if TYPE_CHECKING:`` imports below name.
__getattr__, __dir__ = lazy_exports(__name__, globals())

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
