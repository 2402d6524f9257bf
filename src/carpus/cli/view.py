"""``carpus view``: a model as one offline, interactive HTML page (and a PNG of the view).

``carpus view MODEL [--pose NAME=DEG,...] [--motion FILE.mot] [--results DIR] [--png FILE]
-o model.html`` draws the segments and their frames, the joint axes, every muscle's
path (via points, active conditional points, contact arcs) and the wrap surfaces with
:mod:`carpus.plot.viewer`, with a slider per coordinate, playback of ``--motion`` and
muscles coloured by length, moment arm or, from a static-optimisation or simulation
output folder (``--results``), force. User errors raise
:class:`carpus.errors.CarpusError` (one line, exit code 2).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from carpus.cli.parsing import MODEL_OPTION_HELP, STRICT_HELP
from carpus.errors import CarpusError

__all__ = ["bone_meshes", "parse_pose", "read_results", "register", "run_view"]


def parse_pose(model: Any, text: str | None, *, strict: bool = False) -> Any:
    """``"flexion=30,deviation=-5"`` (degrees; m for sliders) → pose (n_dof,) rad.

    Unnamed coordinates keep their defaults. Values outside a coordinate's range print
    one warning line to stderr, or with ``strict`` raise CarpusError
    (:func:`carpus.cli.parsing.check_angles_in_range`).
    """
    from carpus.cli.parsing import check_angles_in_range, parse_assignments_deg

    q = np.array(model.coordinate_default, dtype=float)
    if not text:
        return q
    items = [t.strip() for t in text.split(",") if t.strip()]
    given = parse_assignments_deg(model, items, option="--pose")
    check_angles_in_range(model, np.array(list(given.values())), strict=strict, source="--pose",
                          coordinates=list(given))
    for name, value in given.items():
        q[model.coordinate(name)] = value
    return q


def _forces_file(path: Path) -> Path:
    if path.is_file():
        return path
    if not path.is_dir():
        raise CarpusError(f"--results {path}: no such file or folder")
    found = sorted(path.glob("forces.sto")) or sorted(path.glob("*forces.sto"))
    if not found:
        raise CarpusError(f"--results {path}: no forces.sto (write one with `carpus static-opt` "
                          "or `carpus simulate`)")
    return found[0]


def read_results(model: Any, path: Path) -> tuple[tuple[Any, Any], Any]:
    """((t (n,) s, forces (n, n_mus) N), motion or None) from an output folder or forces file.

    Muscle columns are matched by name (muscles missing from the file are NaN, drawn
    uncoloured); a ``states.sto`` beside the forces (``carpus simulate``) gives the motion.
    """
    from carpus.dynamics.motion import motion_from_table
    from carpus.io import read_table

    f = _forces_file(path)
    table = read_table(f)
    if "time" not in table.labels:
        raise CarpusError(f"{f}: no 'time' column")
    found = [m for m in model.muscle_names if m in table.labels]
    if not found:
        raise CarpusError(f"{f}: no column named after a muscle of {model.name!r} "
                          f"({', '.join(model.muscle_names[:6])}, ...)")
    t = np.asarray(table.column("time"), float)
    forces = np.full((len(t), model.n_muscles), np.nan)
    for m in found:
        forces[:, model.muscle_index[m]] = table.column(m)
    motion = None
    states = f.parent / "states.sto"
    if states.is_file():
        motion = motion_from_table(model, read_table(states), source=str(states))
    return (t, forces), motion


def run_view(model_name: str, output: Path, *, pose: str | None = None, motion: Path | None = None,
             results: Path | None = None, png: Path | None = None, color_by: str = "length",
             coordinate: str | None = None, steps: int | None = None,
             options: list[str] | None = None, strict: bool = False,
             meshes: bool = True) -> list[Path]:
    """Write the HTML view (and the PNG); returns the files written.

    ``strict``: angles outside a coordinate's range (``pose``, the ``motion`` file) are an
    error instead of one warning line each. ``meshes``: draw the bone meshes an ``.osim``
    file names when they are found beside it (:func:`bone_meshes`).
    """
    from carpus.cli.common import load as _load
    from carpus.cli.parsing import check_angles_in_range
    from carpus.dynamics.motion import motion_from_table
    from carpus.io import ensure_writable_dir, read_table
    from carpus.io.atomic import output_files
    from carpus.plot.viewer import COLOR_BY, model_png, write_model_html

    if output.suffix.lower() not in (".html", ".htm"):
        raise CarpusError(f"-o {output}: expected an .html file name")
    if png is not None and png.suffix.lower() != ".png":
        raise CarpusError(f"--png {png}: expected a .png file name")
    if color_by not in COLOR_BY:
        raise CarpusError(f"invalid --color-by {color_by!r}: choose one of {', '.join(COLOR_BY)}")
    if steps is not None and steps < 2:
        raise CarpusError(f"invalid --steps {steps}: need at least 2")
    model = _load(model_name, options)
    if coordinate is not None:
        model.coordinate(coordinate)
    q = parse_pose(model, pose, strict=strict)
    mot = None
    if motion is not None:
        mot = motion_from_table(model, read_table(motion), source=str(motion))
        check_angles_in_range(model, mot.q, strict=strict, source=str(motion))
    force = None
    if results is not None:
        force, res_motion = read_results(model, results)
        mot = mot if mot is not None else res_motion
    if color_by == "force" and force is None:
        raise CarpusError("--color-by force needs --results DIR (a static-opt or simulate output)")
    bones = bone_meshes(Path(model_name), model) if meshes else ()
    ensure_writable_dir(output.parent if str(output.parent) else Path("."))
    written = [output]
    if png is not None:
        ensure_writable_dir(png.parent if str(png.parent) else Path("."))
        written.append(png)
    with output_files(*written) as staged:  # one set: the page and its PNG, or neither
        write_model_html(model, staged[0], q, color_by=color_by, coordinate=coordinate,
                         steps=steps, motion=None if mot is None else (mot.t, mot.q),
                         force=force, meshes=bones)
        if png is not None:
            peak = None
            if force is not None:
                f = np.abs(force[1])
                peak = np.where(np.isfinite(f).any(axis=0),
                                np.where(np.isfinite(f), f, 0.0).max(axis=0), np.nan)
            model_png(model, staged[1], q, color_by=color_by, coordinate=coordinate, force=peak,
                      meshes=bones)
    return written


def bone_meshes(path: Path, model: Any) -> tuple[Any, ...]:
    """The bone meshes of an ``.osim`` file found beside it (nothing for a built-in model);
    one line on stderr says how many were drawn, and what was missing or skipped."""
    import sys

    from carpus.plot.viewer import read_bone_meshes

    if path.suffix.lower() != ".osim" or not path.is_file():
        return ()
    found = read_bone_meshes(path, model)
    named = len(found.meshes) + len(found.missing) + len(found.skipped)
    if not named:
        return ()
    parts = [f"{len(found.meshes)} of {named} bone meshes drawn"]
    if found.missing:
        shown = ", ".join(found.missing[:3]) + (", ..." if len(found.missing) > 3 else "")
        parts.append(f"{len(found.missing)} not found beside {path.name} or in Geometry/ ({shown})")
    if found.skipped:
        parts.append(f"{len(found.skipped)} skipped ({found.skipped[0]}{', ...' if len(found.skipped) > 1 else ''})")
    print("carpus: note: " + "; ".join(parts), file=sys.stderr)
    return found.meshes


def register(app: typer.Typer) -> None:
    """Add the ``view`` command to ``app``."""

    @app.command("view")
    def view_command(
        model: Annotated[str, typer.Argument(help="Built-in model name or path to an .osim file.")],
        output: Annotated[Path, typer.Option("--output", "-o", help="HTML file to write (self-contained, offline).")] = Path("model.html"),
        pose: Annotated[str | None, typer.Option("--pose", help="Base pose, NAME=DEG,... (others at their defaults).")] = None,
        motion: Annotated[Path | None, typer.Option("--motion", help="Coordinates file (.mot/.sto/.csv) to play back.")] = None,
        results: Annotated[Path | None, typer.Option("--results", help="static-opt or simulate output folder (or a forces .sto): colour by force.")] = None,
        png: Annotated[Path | None, typer.Option("--png", help="Also draw the view as a PNG (matplotlib, no browser).")] = None,
        color_by: Annotated[str, typer.Option("--color-by", help="length, moment-arm, force or none.")] = "length",
        coordinate: Annotated[str | None, typer.Option("--coordinate", "-c", help="Coordinate of the moment-arm colours (default: the first).")] = None,
        steps: Annotated[int | None, typer.Option("--steps", help="Slider steps per coordinate.")] = None,
        option: Annotated[list[str] | None, typer.Option("--option", help=MODEL_OPTION_HELP)] = None,
        strict: Annotated[bool, typer.Option("--strict", help=STRICT_HELP)] = False,
        meshes: Annotated[bool, typer.Option("--meshes/--no-meshes", help="Draw the bone meshes an .osim file names (.vtp, or .stl/.obj with meshio, beside it or in Geometry/).")] = True,
    ) -> None:
        """Draw a model (paths, wraps, joint axes) as an interactive offline HTML page."""
        files = run_view(model, output, pose=pose, motion=motion, results=results, png=png,
                         color_by=color_by, coordinate=coordinate, steps=steps, options=option,
                         strict=strict, meshes=meshes)
        typer.echo("wrote " + " and ".join(str(f) for f in files))
