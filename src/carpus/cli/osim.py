"""``carpus convert`` and ``carpus scale``: write models as OpenSim ``.osim`` files."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Annotated

import typer

from carpus.cli.parsing import MODEL_OPTION_HELP
from carpus.errors import CarpusError

__all__ = ["register", "parse_factors"]


def _load_spec(model: str, options: list[str] | None = None):
    """The spec of a built-in model (with ``--option`` items) or an .osim file; warnings go
    to stderr, one line each."""
    from carpus.cli.parsing import parse_model_options
    from carpus.model import compile
    from carpus.models import model_spec

    kwargs = parse_model_options(options or [])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = model_spec(model, **kwargs)
        compile(spec)  # validate before writing anything
    for w in caught:
        print(f"carpus: warning: {w.message}", file=sys.stderr)
    return spec


def parse_factors(items: list[str]) -> dict[str, float | tuple[float, float, float]]:
    """``["hand=0.95", "radius=1,1.02,1"]`` → ``{"hand": 0.95, "radius": (1.0, 1.02, 1.0)}``.

    Raises
    ------
    CarpusError
        For an item without ``=``, a value that is not one or three numbers, or a
        segment given twice.
    """
    out: dict[str, float | tuple[float, float, float]] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise CarpusError(f"--factor {item!r}: expected SEGMENT=FACTOR or SEGMENT=SX,SY,SZ")
        try:
            numbers = [float(v) for v in value.split(",")]
        except ValueError:
            raise CarpusError(f"--factor {item!r}: factors must be numbers") from None
        if len(numbers) not in (1, 3):
            raise CarpusError(f"--factor {item!r}: give one factor or three (SX,SY,SZ); got {len(numbers)}")
        if name in out:
            raise CarpusError(f"--factor: segment {name!r} is given twice")
        out[name] = numbers[0] if len(numbers) == 1 else (numbers[0], numbers[1], numbers[2])
    return out


def _write(spec, output: Path) -> list[str]:
    from carpus.io.osim_write import write_osim

    if output.suffix.lower() != ".osim":
        raise CarpusError(f"--output {output}: expected an .osim file name")
    if str(output.parent) and not output.parent.is_dir():
        raise CarpusError(f"--output {output}: folder {output.parent} does not exist")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        write_osim(spec, output)
    for w in caught:
        print(f"carpus: warning: {w.message}", file=sys.stderr)
    return [str(w.message) for w in caught]


def register(app: typer.Typer) -> None:
    """Add ``convert`` and ``scale`` to the carpus CLI ``app``."""

    @app.command("convert")
    def convert_command(
        model: Annotated[str, typer.Argument(help="Built-in model name or path to an .osim file.")],
        output: Annotated[Path, typer.Option("--output", "-o", help="The .osim file to write.")],
        option: Annotated[list[str] | None, typer.Option("--option", help=MODEL_OPTION_HELP)] = None,
    ) -> None:
        """Write a model as an OpenSim 4 .osim file."""
        spec = _load_spec(model, option)
        _write(spec, output)
        print(f"wrote {output} ({len(spec.segments)} segments, {len(spec.muscles)} muscles)")

    @app.command("scale")
    def scale_command(
        model: Annotated[str, typer.Argument(help="Built-in model name or path to an .osim file.")],
        factor: Annotated[list[str], typer.Option(
            "--factor", "-f", help="SEGMENT=FACTOR or SEGMENT=SX,SY,SZ (repeatable).")],
        output: Annotated[Path, typer.Option("--output", "-o", help="The scaled .osim file to write.")],
        preserve_mass: Annotated[bool, typer.Option(
            "--preserve-mass-distribution", help="Keep the segment masses (OpenSim's option).")] = False,
        total_mass: Annotated[float | None, typer.Option(
            "--total-mass", help="Rescale the masses to this total (kg).")] = None,
        option: Annotated[list[str] | None, typer.Option("--option", help=MODEL_OPTION_HELP)] = None,
    ) -> None:
        """Scale a model by segment factors (as OpenSim's ScaleTool) and write it as .osim."""
        from carpus.models.scaling import scale

        factors = parse_factors(factor)
        spec = _load_spec(model, option)
        scaled = scale(spec, factors, preserve_mass_distribution=preserve_mass, total_mass=total_mass)
        _write(scaled, output)
        print(f"wrote {output} (scaled {', '.join(sorted(factors))})")
