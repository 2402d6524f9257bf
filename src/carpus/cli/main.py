"""``carpus`` commands. Every user error prints one line and exits with code 2."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table as RichTable

from carpus.errors import CarpusError

__all__ = ["app", "main", "run"]

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="carpus: musculoskeletal modelling of the human wrist.",
)
console = Console(stderr=False)


def _load(model: str):
    from carpus.models import load_model

    return load_model(model)


@app.command("models")
def models_command() -> None:
    """List the built-in models."""
    from carpus.models import available_models

    table = RichTable("model", "description", title="built-in models")
    for name, desc in available_models().items():
        table.add_row(name, desc)
    console.print(table)


@app.command("moment-arms")
def moment_arms_command(
    model: Annotated[str, typer.Argument(help="Built-in model name (see `carpus models`).")],
    coordinate: Annotated[str | None, typer.Option("--coordinate", "-c", help="Swept coordinate; default: the first.")] = None,
    range_deg: Annotated[str, typer.Option("--range", help="START:STOP:STEP in degrees, STOP included.")] = "-70:70:5",
    set_: Annotated[list[str] | None, typer.Option("--set", help="Fix another coordinate, NAME=DEGREES (repeatable).")] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="CSV file to write; a PNG of the curves goes next to it.")] = Path("moment_arms.csv"),
) -> None:
    """Muscle lengths and moment arms over a coordinate sweep (CSV + PNG)."""
    from carpus.cli.parsing import parse_assignments_deg, parse_range_deg
    from carpus.geometry.sweep import sweep_coordinate
    from carpus.io import ensure_writable_dir, save_figure, write_sweep_csv
    from carpus.plot import MomentArmDisplay

    m = _load(model)
    coord = coordinate or m.coordinate_names[0]
    m.coordinate(coord)
    values = parse_range_deg(range_deg)
    fixed = parse_assignments_deg(m, set_ or [])
    if output.suffix.lower() != ".csv":
        raise CarpusError(f"--output {output}: expected a .csv file name")
    ensure_writable_dir(output.parent if str(output.parent) else Path("."))
    sweep = sweep_coordinate(m, coord, values, fixed)
    write_sweep_csv(sweep, output)
    png = save_figure(MomentArmDisplay(sweep).plot(), output.with_suffix(".png"))
    console.print(f"wrote {output} ({m.n_muscles * len(values)} rows) and {png}")


@app.command("demo")
def demo_command(
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the demo results.")] = Path("carpus-demo"),
) -> None:
    """Run the built-in demonstration and write its figures and summary.json."""
    from carpus.cli.demo import run_demo

    for line in run_demo(output):
        console.print(line)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI on ``argv`` and return the exit code (2 for any user error)."""
    try:
        result = app(args=argv, prog_name="carpus", standalone_mode=False)
    except CarpusError as exc:
        print(f"carpus: error: {exc}", file=sys.stderr)
        return 2
    except typer.Exit as exc:
        return int(exc.exit_code)
    except typer.Abort:
        print("carpus: aborted", file=sys.stderr)
        return 1
    except Exception as exc:  # usage errors of typer (or click, in older typer)
        show, code = getattr(exc, "show", None), getattr(exc, "exit_code", None)
        if callable(show) and isinstance(code, int):
            show()
            return code
        raise
    return int(result) if isinstance(result, int) else 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())
