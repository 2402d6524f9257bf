"""``carpus convert`` and ``carpus scale``: write models as OpenSim ``.osim`` files."""

from __future__ import annotations

import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from carpus.cli.common import load_spec as _load_spec
from carpus.cli.parsing import MODEL_OPTION_HELP
from carpus.errors import CarpusError

__all__ = ["DEMO_FILES", "register", "parse_factors", "demo_part", "export_check"]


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


def _write(spec, output: Path, mjcf: bool = False, *, cylinders: str = "first",
           osim_wraps: str = "approximate") -> list[str]:
    """``output``: an OpenSim ``.osim`` file, or (``mjcf``) a MuJoCo ``.xml`` file with the
    two documented MJCF choices (:mod:`carpus.io.mjcf_write`), each named in a warning line
    when it changed something."""
    from carpus.io.mjcf_write import write_mjcf
    from carpus.io.osim_write import write_osim

    suffix = ".xml" if mjcf else ".osim"
    if output.suffix.lower() != suffix:
        raise CarpusError(f"--output {output}: expected an {suffix} file name")
    if str(output.parent) and not output.parent.is_dir():
        raise CarpusError(f"--output {output}: folder {output.parent} does not exist")
    notes: list[str] = []
    if mjcf:
        several = [m.name for m in spec.muscles
                   if any(len(w.cylinders) > 1 for w in getattr(m.path, "wraps", []))]
        if several:
            which = "the first listed" if cylinders == "first" else f"the one named *{cylinders}"
            notes.append(f"--mjcf: {len(several)} muscles ({', '.join(several)}) have several candidate "
                         f"cylinders on a path piece; kept {which} (--cylinders)")
        if spec.osim_wrap_objects and osim_wraps == "approximate":
            notes.append("--mjcf: OpenSim wrap cylinders and spheres written as MuJoCo wrap geoms, an "
                         "approximation of OpenSim's wrapping (--osim-wraps error refuses)")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if mjcf:
            write_mjcf(spec, output, cylinders=cylinders, osim_wraps=osim_wraps)  # type: ignore[arg-type]
        else:
            write_osim(spec, output)
    for note in notes:
        print(f"carpus: warning: {note}", file=sys.stderr)
    for w in caught:
        print(f"carpus: warning: {w.message}", file=sys.stderr)
    return [str(w.message) for w in caught]


def register(app: typer.Typer) -> None:
    """Add ``convert`` and ``scale`` to the carpus CLI ``app``."""

    @app.command("convert")
    def convert_command(
        model: Annotated[str, typer.Argument(help="Built-in model name or path to an .osim file.")],
        output: Annotated[Path, typer.Option("--output", "-o", help="The .osim file (or, with --mjcf, .xml) to write.")],
        option: Annotated[list[str] | None, typer.Option("--option", help=MODEL_OPTION_HELP)] = None,
        mjcf: Annotated[bool, typer.Option("--mjcf", help="Write a MuJoCo MJCF model instead (one cylinder per path piece, no couplers or conditional points).")] = False,
        cylinders: Annotated[str, typer.Option("--cylinders", help="With --mjcf: on a path piece with several candidate cylinders keep 'first' or the one whose name ends in this suffix (e.g. _ext).")] = "first",
        osim_wraps: Annotated[str, typer.Option("--osim-wraps", help="With --mjcf: OpenSim wrap objects 'approximate' (cylinders and spheres as MuJoCo wrap geoms, ellipsoids left out) or 'error'.")] = "approximate",
    ) -> None:
        """Write a model as an OpenSim 4 .osim file (or a MuJoCo MJCF file)."""
        if osim_wraps not in ("approximate", "error"):
            raise CarpusError(f"--osim-wraps {osim_wraps!r}: expected 'approximate' or 'error'")
        spec = _load_spec(model, option)
        _write(spec, output, mjcf, cylinders=cylinders, osim_wraps=osim_wraps)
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


def _opensim_geometry(path: Path, model: Any, poses: Any) -> tuple[Any, Any] | None:
    """OpenSim 4's lengths and moment arms over ``poses`` (carpus muscle order), or None."""
    import numpy as np

    try:
        import opensim as osim
    except ImportError:
        return None
    osim.Logger.removeFileSink()  # no opensim.log in the user's working folder
    osim.Logger.setLevelString("Warn")
    om = osim.Model(str(path))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    order = [model.muscle(ms.get(i).getName()) for i in range(ms.getSize())]
    lengths = np.empty((len(poses), model.n_muscles))
    arms = np.empty((len(poses), model.n_muscles, model.n_dof))
    for k, q in enumerate(poses):
        for name, v in zip(model.coordinate_names, q, strict=True):
            cs.get(name).setValue(state, float(v), False)
        om.assemble(state)
        om.realizePosition(state)
        for i, m in enumerate(order):
            mus = ms.get(i)
            lengths[k, m] = mus.getLength(state)
            arms[k, m] = [mus.computeMomentArm(state, cs.get(c)) for c in model.coordinate_names]
    return lengths, arms


def export_check(path: Path, *, with_opensim: bool = True) -> dict[str, Any]:
    """Export ``monsabert2018`` to ``path`` and measure what the file computes.

    Parameters
    ----------
    path : pathlib.Path
        The ``.osim`` file to write (atomically).
    with_opensim : bool
        Also load the file in OpenSim 4 when the ``opensim`` package is installed.

    Returns
    -------
    dict
        Largest length and moment-arm differences (m) over FE -70..70 x RUD -20..20
        degrees (10 degree steps): ``file_vs_wrap_rule_opensim`` (the file read back by
        carpus vs ``wrap_rule="opensim"``, ~0), ``file_vs_paper_wrap_rule`` (the price
        of OpenSim's wrap rules) and ``opensim_vs_carpus`` (None without OpenSim).
    """
    import numpy as np

    from carpus.compiler import compile
    from carpus.geometry.paths import path_geometry
    from carpus.io.osim import read_osim
    from carpus.io.osim_write import write_osim
    from carpus.models import load_model, model_spec

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        write_osim(model_spec("monsabert2018"), path)
        back = compile(read_osim(path))
    rule = load_model("monsabert2018", wrap_rule="opensim")
    paper = load_model("monsabert2018")
    fe, dev = np.meshgrid(np.deg2rad(np.arange(-70, 71, 10)), np.deg2rad(np.arange(-20, 21, 10)))
    poses = np.stack([fe.ravel(), dev.ravel()], axis=-1)
    g_back, g_rule, g_paper = (path_geometry(m, poses) for m in (back, rule, paper))

    def gap(a_len, a_arm, b_len, b_arm) -> dict[str, float]:
        return {"length_m": float(np.max(np.abs(a_len - b_len))),
                "moment_arm_m": float(np.max(np.abs(a_arm - b_arm)))}

    out: dict[str, Any] = {
        "file": path.name,
        "poses": len(poses),
        "file_vs_wrap_rule_opensim": gap(g_back.length, g_back.moment_arms, g_rule.length, g_rule.moment_arms),
        "file_vs_paper_wrap_rule": gap(g_back.length, g_back.moment_arms, g_paper.length, g_paper.moment_arms),
        "opensim_vs_carpus": None,
    }
    theirs = _opensim_geometry(path, back, poses) if with_opensim else None
    if theirs is not None:
        out["opensim_vs_carpus"] = gap(theirs[0], theirs[1], g_back.length, g_back.moment_arms)
    return out


#: The files of the ``osim`` demo part's folder (:func:`carpus.io.atomic.output_folder`).
DEMO_FILES = ("*.osim", "*.xml", "summary.json")


def demo_part(output: Path) -> Iterator[str]:
    """Export monsabert2018 as .osim into ``output / "osim"`` and check what the file computes.

    The folder is one output set (:func:`carpus.io.atomic.output_folder`): written in a
    staging folder that replaces ``output / "osim"`` at the end, so a failure leaves
    the previous folder as it was.
    """
    from carpus.io import write_json
    from carpus.io.atomic import output_folder

    folder = Path(output) / "osim"
    with output_folder(folder, DEMO_FILES) as stage:
        summary = export_check(stage / "monsabert2018.osim")
        write_json(summary, stage / "summary.json")
    yield f"osim: wrote {folder / 'monsabert2018.osim'}"
    yield f"osim: wrote {folder / 'summary.json'}"
