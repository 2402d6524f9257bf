"""``carpus report DIR -o report.html``: one HTML page for any workflow's output folder.

The page (:mod:`carpus.plot.report`) embeds the folder's figures, tabulates the numbers
of its summary files, sets the papers' values beside carpus's where the papers give
them, links the model view and every file, and lists the settings and versions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from carpus.errors import CarpusError

__all__ = ["register", "run_report"]


def run_report(folder: Path, output: Path | None = None, *, title: str | None = None) -> Path:
    """Write the report of ``folder`` (default: ``folder/report.html``); returns its path."""
    from carpus.io import ensure_writable_dir
    from carpus.plot.report import write_report

    if not folder.is_dir():
        raise CarpusError(f"{folder}: no such folder (give a workflow's output folder)")
    out = output if output is not None else folder / "report.html"
    if out.suffix.lower() not in (".html", ".htm"):
        raise CarpusError(f"-o {out}: expected an .html file name")
    ensure_writable_dir(out.parent if str(out.parent) else Path("."))
    return write_report(folder, out, title=title)


def register(app: typer.Typer) -> None:
    """Add the ``report`` command to ``app``."""

    @app.command("report")
    def report_command(
        folder: Annotated[Path, typer.Argument(help="A workflow's output folder (static-opt, tremor, simulate, emg predict, demo, ...).")],
        output: Annotated[Path | None, typer.Option("--output", "-o", help="HTML file to write (default: DIR/report.html).")] = None,
        title: Annotated[str | None, typer.Option("--title", help="Page title.")] = None,
    ) -> None:
        """One HTML page of a run: figures with their numbers, the paper's values, versions."""
        typer.echo(f"wrote {run_report(folder, output, title=title)}")
