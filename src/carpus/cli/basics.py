"""The ``carpus`` commands that read and sample a model: ``models``, ``inspect``,
``curves``, ``moment-arms`` and ``demo``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table as RichTable

from carpus.cli.common import console, load
from carpus.cli.parsing import MODEL_OPTION_HELP, STRICT_HELP
from carpus.errors import CarpusError

__all__ = ["inspection", "register"]


def inspection(m: Any) -> dict[str, Any]:
    """The ``carpus inspect --json`` record of model ``m``: segments, coordinates (in display
    units), coupled coordinates and muscles."""
    import numpy as np

    return {
        "name": m.name,
        "description": m.description,
        "segments": [
            {"name": n, "parent": None if p < 0 else m.segment_names[p], "mass_kg": float(mass),
             "com_m": [float(v) for v in com]}
            for n, p, mass, com in zip(m.segment_names, m.segment_parent, m.segment_mass,
                                       m.segment_com, strict=True)
        ],
        "coordinates": [
            {"name": n, "unit": m.display_unit(j),
             "range": [float(v) for v in m.to_display(np.asarray(m.coordinate_range).T)[:, j]],
             "default": float(m.to_display(m.coordinate_default)[j]),
             "locked": bool(lk)}
            for j, (n, d, lk) in enumerate(zip(m.coordinate_names, m.coordinate_default,
                                               m.coordinate_locked, strict=True))
        ],
        "coupled_coordinates": list(m.all_coordinate_names[m.n_dof:]),
        "muscles": [
            {"name": n, "max_isometric_force_N": float(f), "optimal_fiber_length_m": float(lo),
             "tendon_slack_length_m": float(lt), "pennation_deg": float(np.rad2deg(ph)),
             "curve_family": fam}
            for n, f, lo, lt, ph, fam in zip(m.muscle_names, m.max_isometric_force,
                                             m.optimal_fiber_length, m.tendon_slack_length,
                                             m.pennation_angle, m.curve_family, strict=True)
        ],
    }


def register(app: typer.Typer) -> None:
    """Add ``models``, ``inspect``, ``curves``, ``moment-arms`` and ``demo`` to ``app``."""

    @app.command("models")
    def models_command() -> None:
        """List the built-in models."""
        from carpus.models import available_models

        table = RichTable("model", "description", title="built-in models")
        for name, desc in available_models().items():
            table.add_row(name, desc)
        console.print(table)


    @app.command("inspect")
    def inspect_command(
        model: Annotated[str, typer.Argument(help="Built-in model name or path to an .osim file.")],
        as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
        option: Annotated[list[str] | None, typer.Option("--option", help=MODEL_OPTION_HELP)] = None,
    ) -> None:
        """Bodies, coordinates and muscles of a model with their parameters."""
        import json

        info = inspection(load(model, option))
        if as_json:
            print(json.dumps(info, indent=2))
            return
        console.print(f"[bold]{info['name']}[/bold]: {info['description']}")
        seg = RichTable("segment", "parent", "mass (kg)", title="segments")
        for s_ in info["segments"]:
            seg.add_row(s_["name"], str(s_["parent"]), f"{s_['mass_kg']:.4g}")
        coords = RichTable("coordinate", "unit", "range", "default", "locked", title="coordinates")
        for c in info["coordinates"]:
            coords.add_row(c["name"], c["unit"], f"{c['range'][0]:.4g} .. {c['range'][1]:.4g}",
                           f"{c['default']:.4g}", "yes" if c["locked"] else "")
        mus = RichTable("muscle", "F_max (N)", "l_opt (m)", "l_ts (m)", "pennation (deg)", "family",
                        title="muscles")
        for x in info["muscles"]:
            mus.add_row(x["name"], f"{x['max_isometric_force_N']:.1f}", f"{x['optimal_fiber_length_m']:.4f}",
                        f"{x['tendon_slack_length_m']:.4f}", f"{x['pennation_deg']:.1f}", x["curve_family"])
        for t in (seg, coords, mus):
            console.print(t)
        if info["coupled_coordinates"]:
            console.print("coupled (follow their independent coordinates): "
                          + ", ".join(info["coupled_coordinates"]))


    @app.command("curves")
    def curves_command(
        families: Annotated[list[str] | None, typer.Argument(help="Curve families (default: all).")] = None,
        output: Annotated[Path, typer.Option("--output", "-o", help="CSV of the sampled curves; a PNG goes next to it.")] = Path("curves.csv"),
    ) -> None:
        """Sample and plot the normalised muscle curves of the built-in families."""
        from carpus.io import ensure_writable_dir, save_figure, write_records_csv
        from carpus.io.atomic import output_files
        from carpus.muscles import CURVE_FAMILIES, curve_set
        from carpus.plot.curves import CurveDisplay, curve_samples

        names = families or list(CURVE_FAMILIES)
        sets = tuple(curve_set(n) for n in names)
        if output.suffix.lower() != ".csv":
            raise CarpusError(f"--output {output}: expected a .csv file name")
        ensure_writable_dir(output.parent if str(output.parent) else Path("."))
        rows = []
        for cs in sets:
            s = curve_samples(cs)
            for k in range(len(s["normalized_fiber_length"])):
                rows.append([cs.family, *(float(v[k]) for v in s.values())])
        header = ["family", *curve_samples(sets[0]).keys()]
        png = output.with_suffix(".png")
        with output_files(output, png) as (csv_stage, png_stage):  # one set: both or neither
            write_records_csv(csv_stage, header, rows)
            save_figure(CurveDisplay(sets).plot(), png_stage)
        console.print(f"wrote {output} and {png}")


    @app.command("moment-arms")
    def moment_arms_command(
        model: Annotated[str, typer.Argument(help="Built-in model name (see `carpus models`) or an .osim file.")],
        coordinate: Annotated[str | None, typer.Option("--coordinate", "-c", help="Swept coordinate; default: the first.")] = None,
        range_deg: Annotated[str, typer.Option("--range", help="START:STOP:STEP in degrees, STOP included.")] = "-70:70:5",
        set_: Annotated[list[str] | None, typer.Option("--set", help="Fix another coordinate, NAME=DEGREES (repeatable).")] = None,
        output: Annotated[Path, typer.Option("--output", "-o", help="CSV file to write; a PNG of the curves goes next to it.")] = Path("moment_arms.csv"),
        option: Annotated[list[str] | None, typer.Option("--option", help=MODEL_OPTION_HELP)] = None,
        strict: Annotated[bool, typer.Option("--strict", help=STRICT_HELP)] = False,
    ) -> None:
        """Muscle lengths and moment arms over a coordinate sweep (CSV + PNG)."""
        import numpy as np

        from carpus.cli.parsing import check_angles_in_range, parse_assignments_deg, parse_range_deg
        from carpus.geometry.sweep import sweep_coordinate
        from carpus.io import ensure_writable_dir, save_figure, write_sweep_csv
        from carpus.io.atomic import output_files
        from carpus.plot import MomentArmDisplay

        m = load(model, option)
        coord = coordinate or m.coordinate_names[0]
        m.coordinate(coord)
        values = parse_range_deg(range_deg, degrees=bool(m.coordinate_rotational[m.coordinate(coord)]))
        check_angles_in_range(m, np.asarray(values, dtype=float)[:, None], strict=strict,
                              source="--range", coordinates=[coord])
        fixed = parse_assignments_deg(m, set_ or [])
        if output.suffix.lower() != ".csv":
            raise CarpusError(f"--output {output}: expected a .csv file name")
        ensure_writable_dir(output.parent if str(output.parent) else Path("."))
        sweep = sweep_coordinate(m, coord, values, fixed)
        png = output.with_suffix(".png")
        with output_files(output, png) as (csv_stage, png_stage):  # one set: both or neither
            write_sweep_csv(sweep, csv_stage)
            save_figure(MomentArmDisplay(sweep).plot(), png_stage)
        console.print(f"wrote {output} ({m.n_muscles * len(values)} rows) and {png}")


    @app.command("demo")
    def demo_command(
        output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the demo results.")] = Path("carpus-demo"),
    ) -> None:
        """Run the built-in demonstration and write its figures and summary.json."""
        from carpus.cli.demo import run_demo
        from carpus.cli.progress import progress_reporter

        # plain lines (typer.echo does not wrap a piped stdout); progress on stderr
        with progress_reporter("demo", unit="parts") as bar:
            for line in run_demo(output, progress=bar):
                typer.echo(line)
