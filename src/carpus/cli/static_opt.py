"""``carpus static-opt`` and ``carpus compare-datasets`` (Monsabert 2018 workflow)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from carpus.cli.parsing import MODEL_OPTION_HELP, STRICT_HELP
from carpus.errors import CarpusError

__all__ = ["COMPARISON_FILES", "STATIC_OPT_FILES", "demo_part", "register", "run_comparison", "run_static_opt"]


def _task_coordinate(model: Any, coordinate: str | None) -> str:
    """The coordinate of the sine task: as given, else ``flexion`` when the model has one,
    else its first coordinate."""
    if coordinate is not None:
        model.coordinate(coordinate)  # unknown names list the available ones
        return coordinate
    return "flexion" if "flexion" in model.coordinate_index else model.coordinate_names[0]


#: Working memory of the batched QP per frame and per (muscle + coordinate), bytes: an
#: upper estimate; measured 21 KB per frame on monsabert2018 (7 muscles, 2 coordinates,
#: 14 cylinders: peak RSS 263 MB at 1001 frames, 327 MB at 4001), i.e. 2.3 KB per unit.
_WORK_BYTES = 4096
#: Most frames solved at once; longer motions are solved in chunks of this many frames.
CHUNK_FRAMES = 20_000
#: The output sets (:func:`carpus.io.atomic.output_folder`): an existing ``-o`` folder
#: is replaced whole; the files matching these are the previous run's, others are kept.
STATIC_OPT_FILES = ("forces.sto", "jrf.sto", "summary.json", "forces.png")
COMPARISON_FILES = ("base_*", "variant*_*", "comparison.json")


def _kept_bytes(n_frames: int, model: Any) -> float:
    """Bytes held for the whole run: the motion, the result and the tables written."""
    return 8.0 * n_frames * (6 * model.n_muscles + 10 * model.n_dof + 24)


def _work_bytes(n_frames: int, model: Any) -> float:
    return float(_WORK_BYTES * min(n_frames, CHUNK_FRAMES) * (model.n_muscles + model.n_dof))


def _check_size(n_frames: int, model: Any, max_memory: str | None, hint: str) -> None:
    """Refuse a run whose memory estimate exceeds the limit, before allocating it."""
    from carpus.io.validate import check_memory

    check_memory(_kept_bytes(n_frames, model) + _work_bytes(n_frames, model),
                 f"static-opt: {n_frames} frames", limit=max_memory, hint=hint)


def _motion(model: Any, motion_file: Path | None, sine: float, rate: float, coordinate: str | None = None,
            degrees: bool | None = None, max_memory: str | None = None, strict: bool = False):
    """The motion of the run: a file (its unit stated, its angles within the coordinates'
    ranges plus a margin) or the 1-s sine task; sizes are checked before allocating.
    Angles outside a coordinate's range (:func:`carpus.cli.parsing.check_angles_in_range`)
    are one warning line on stderr, or with ``strict`` an error."""
    motion = _motion_unchecked(model, motion_file, sine, rate, coordinate, degrees, max_memory)
    from carpus.cli.parsing import check_angles_in_range

    source = str(motion_file) if motion_file is not None else f"--sine {sine:g}"
    check_angles_in_range(model, motion.q, strict=strict, source=source)
    return motion


def _motion_unchecked(model: Any, motion_file: Path | None, sine: float, rate: float,
                      coordinate: str | None, degrees: bool | None, max_memory: str | None):
    import math

    from carpus.dynamics.motion import motion_from_table, sine_motion
    from carpus.io import read_table
    from carpus.io.validate import check_range, checked_motion

    if motion_file is not None:
        if not math.isfinite(rate) or rate <= 0:
            raise CarpusError(f"--rate must be a positive number of Hz; got {rate!r}")
        table = read_table(motion_file)
        _check_size(table.n_rows, model, max_memory, "use a shorter motion file")
        table = checked_motion(table, model, source=str(motion_file), degrees=degrees)
        return motion_from_table(model, table, str(motion_file))
    if degrees is not None:
        raise CarpusError("--degrees/--radians apply to a --motion file; the --sine amplitude "
                          "is in degrees")
    if not np.isfinite(sine):
        raise CarpusError(f"--sine must be a number of degrees; got {sine!r}")
    if math.isfinite(rate) and 0 < rate < 1:
        raise CarpusError(f"--rate {rate:g} Hz gives fewer than 2 frames over the 1-s task; use "
                          "at least 1 Hz")
    if math.isfinite(rate) and rate > 0:
        _check_size(int(min(round(rate), 2**62)) + 1, model, max_memory, "lower --rate")
    name = _task_coordinate(model, coordinate)
    check_range(model, np.array([[sine], [-sine]]), [model.coordinate(name)],
                source=f"--sine {sine:g}", degrees=True, rows=False)
    return sine_motion(model, name, amplitude=np.deg2rad(sine), rate=rate)


def _solve(problem: Any, qp: Any, progress: bool = False) -> Any:
    """:func:`static_optimization` in chunks of :data:`CHUNK_FRAMES` frames (frames are
    independent QPs, so the result equals one batch); ``progress``: frames done, on
    stderr (:mod:`carpus.cli.progress`)."""
    import dataclasses

    from carpus.cli.progress import progress_reporter
    from carpus.dynamics.motion import Motion
    from carpus.optimization import static_optimization

    mo = problem.motion
    n = len(mo.t)
    if n <= CHUNK_FRAMES:
        return static_optimization(problem, qp)
    parts = []
    with progress_reporter("static-opt", unit="frames", enabled=progress) as bar:
        for a in range(0, n, CHUNK_FRAMES):
            sl = slice(a, min(n, a + CHUNK_FRAMES))
            chunk = Motion(t=mo.t[sl], q=mo.q[sl], qdot=mo.qdot[sl], qddot=mo.qddot[sl])
            parts.append(static_optimization(dataclasses.replace(problem, motion=chunk), qp))
            bar(sl.stop, n, {"infeasible": int(sum(int((~p.solved).sum()) for p in parts))})
    first = parts[0]
    joined = {}
    for f in dataclasses.fields(first):
        v = getattr(first, f.name)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == len(first.t):
            joined[f.name] = np.concatenate([getattr(p, f.name) for p in parts], axis=0)
    return dataclasses.replace(first, **joined)


def _infeasible(result: Any, model: Any, motion: Any, problem: Any) -> str | None:
    """The reason static optimisation failed where it did, or None when every frame
    is solved. Raises when nothing useful came out (every frame infeasible, or a
    coordinate that the muscles can move one way only)."""
    from carpus.geometry.paths import moment_arms

    bad = ~result.solved
    n_bad, n = int(bad.sum()), len(result.t)
    if n_bad == 0:
        return None
    where = f"static-opt: {n_bad}/{n} frames infeasible"
    if problem.reserve_weight is None:
        q = motion.q[bad][:1000]
        arms = np.asarray(moment_arms(model, q))  # (k, n_mus, n_dof) m
        for name in result.coordinate_names:
            r = arms[:, :, model.coordinate(name)]
            sign = ">= 0" if np.all(r >= -1e-12) else ("<= 0" if np.all(r <= 1e-12) else None)
            if sign is not None:
                others = [c for c in result.coordinate_names if c != name]
                fix = (f"balance the others only with --coordinates {','.join(others)}, or "
                       if others else "")
                raise CarpusError(
                    f"{where}: every muscle's moment arm about {name!r} is {sign}, so the "
                    f"muscles of {model.name} cannot produce the opposite moment that the task "
                    f"needs there; {fix}add reserve actuators with --reserves WEIGHT")
    if n_bad == n:
        raise CarpusError(f"{where}: nothing to write (every QP failed; try --no-jrf, "
                          "--reserves WEIGHT or a smaller motion)")
    return f"{where}; their forces are NaN, flagged by the status column of jrf.sto"


def _angle_range(text: str | None, option: str) -> dict[str, tuple[float, float]]:
    """``"MIN,MAX"`` in degrees → ``{name: (min, max)}`` in radians (empty for None)."""
    if text is None:
        return {}
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise CarpusError(f"invalid {option} {text!r}: expected MIN,MAX in degrees, e.g. -30,60") from None
    return {option.removeprefix("--jrf-"): (float(np.deg2rad(lo)), float(np.deg2rad(hi)))}


def _limits(model: Any, jrf: bool | None, segment: str | None, frame: str | None,
            alpha: str | None = None, beta: str | None = None):
    """JRF direction limits: the paper's on a model with a ``radius`` frame and a ``hand``
    segment (``monsabert2018`` and its renamed or scaled copies); on other models, the
    paper's angles (or ``alpha``, ``beta``: "MIN,MAX" degrees) about the axes of ``frame``
    (a named frame of the model, or a segment; its y the compression axis) on the subtree
    of ``segment``, which must then both be given.
    ``jrf=None``: on where they are known."""
    from carpus.optimization import JointReactionLimits

    angles = {**_angle_range(alpha, "--jrf-alpha"), **_angle_range(beta, "--jrf-beta")}
    given = [o for o, v in (("--jrf-segment", segment), ("--jrf-frame", frame), ("--jrf-alpha", alpha),
                            ("--jrf-beta", beta)) if v is not None]
    if jrf is False:
        if given:
            raise CarpusError(f"--no-jrf drops the joint-reaction limits; {', '.join(given)} would be unused")
        return None
    if segment is not None or frame is not None:
        if segment is None or frame is None:
            raise CarpusError("give both --jrf-segment (the distal subtree) and --jrf-frame (the segment "
                              "whose x, y (compression), z axes the angles refer to)")
        model.segment(segment)
        if frame in model.frame_index:  # a named frame of the model
            return JointReactionLimits(segment=segment, frame=frame, **angles)
        model.segment(frame)
        return JointReactionLimits(segment=segment, frame_segment=frame,  # type: ignore[arg-type]
                                   axes=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), **angles)
    if "radius" in model.frame_index and "hand" in model.segment_index:
        # the paper's limits, about the model's own radius frame (not its name)
        return JointReactionLimits.monsabert2018(**angles)
    if jrf or angles:
        raise CarpusError(f"model {model.name!r}: the joint-reaction limits need --jrf-segment and "
                          "--jrf-frame (or use --no-jrf)")
    return None


def _objective(model: Any, objective: str) -> str:
    """``auto``: the paper's stress objective when every muscle has a PCSA, else OpenSim's
    activation objective."""
    if objective == "auto":
        return "stress" if np.all(np.isfinite(model.pcsa)) else "activation"
    if objective not in ("stress", "activation"):
        raise CarpusError(f"--objective must be auto, stress or activation; got {objective!r}")
    return objective


def _problem(model: Any, motion: Any, posture: str, jrf: bool | None, *, jrf_segment: str | None = None,
             jrf_frame: str | None = None, jrf_alpha: str | None = None, jrf_beta: str | None = None,
             objective: str = "auto", **kw: Any):
    from carpus.dynamics.gravity import gravity_vector
    from carpus.optimization import StaticOptimizationProblem

    return StaticOptimizationProblem(model=model, motion=motion, gravity=gravity_vector(model, posture),
                                     jrf=_limits(model, jrf, jrf_segment, jrf_frame, jrf_alpha, jrf_beta),
                                     objective=_objective(model, objective), **kw)  # type: ignore[arg-type]


def _write_result(result: Any, motion: Any, model: Any, out: Path, stem: str = "",
                  coordinate: str | None = None, problem: Any = None, posture: str = "") -> list[Path]:
    from carpus.io import save_figure, table_from_arrays, write_json, write_table
    from carpus.plot.static_opt import StaticOptimizationDisplay

    forces = table_from_arrays(result.t, dict(zip(result.muscle_names, result.forces.T, strict=True)),
                               name="static_optimization_forces")
    jrf_cols = {"jrf_x_N": result.jrf[:, 0], "jrf_y_N": result.jrf[:, 1], "jrf_z_N": result.jrf[:, 2],
                "alpha_deg": np.rad2deg(result.jrf_angles[:, 0]),
                "beta_deg": np.rad2deg(result.jrf_angles[:, 1]),
                "status": result.status.astype(float)}
    jrf = table_from_arrays(result.t, jrf_cols, name="joint_reaction_force")
    paths = [write_table(forces, out / f"{stem}forces.sto"), write_table(jrf, out / f"{stem}jrf.sto")]
    summary = result.summary()
    summary["balance"] = result.balance
    if problem is not None:
        summary["objective"] = problem.objective
        summary["jrf_limits"] = None if problem.jrf is None else {
            "segment": problem.jrf.segment, "frame_segment": problem.jrf.frame_segment,
            "alpha_deg": [float(np.rad2deg(v)) for v in problem.jrf.alpha],
            "beta_deg": [float(np.rad2deg(v)) for v in problem.jrf.beta]}
    summary["max_equality_residual_Nm"] = float(np.nanmax(np.abs(result.equality_residual), initial=0.0))
    paths.append(write_json(summary, out / f"{stem}summary.json"))
    task = _task_coordinate(model, coordinate)
    angle = np.rad2deg(motion.q[:, model.coordinate(task)])
    title = ", ".join(x for x in (posture, None if problem is None else
                                  f"JRF limits {'on' if problem.jrf is not None else 'off'}") if x)
    paths.append(save_figure(StaticOptimizationDisplay(
        result, angle, angle_label=f"{task} (deg)", title=title,
        jrf_limits=None if problem is None else problem.jrf).plot(), out / f"{stem}forces.png"))
    return paths


def run_static_opt(model_name: str, posture: str, motion_file: Path | None, sine: float, rate: float,
                   jrf: bool | None, solver: str, output: Path, *, coordinate: str | None = None,
                   objective: str = "auto", jrf_segment: str | None = None, jrf_frame: str | None = None,
                   jrf_alpha: str | None = None, jrf_beta: str | None = None,
                   options: list[str] | None = None, degrees: bool | None = None,
                   coordinates: str | None = None, reserves: float | None = None,
                   max_memory: str | None = None, progress: bool = False,
                   strict: bool = False) -> list[Path]:
    """Static optimisation to ``output``: forces.sto, jrf.sto, summary.json, forces.png.

    ``jrf=None`` applies the joint-reaction limits where they are known (``monsabert2018``,
    or ``jrf_segment`` and ``jrf_frame`` given); ``objective="auto"`` is the paper's stress
    objective when every muscle has a PCSA, else OpenSim's activation objective.
    ``degrees``: the unit of a motion file without ``inDegrees`` (``--degrees``/
    ``--radians``); ``coordinates``: comma list of the coordinates to balance (default all
    unlocked ones); ``reserves``: weight (per (N m)²) of one reserve actuator per balanced
    coordinate; ``max_memory``: size limit (default half the RAM); ``strict``: angles of
    the motion outside a coordinate's range are an error (else one warning line). Motions
    longer than
    :data:`CHUNK_FRAMES` frames are solved in chunks (``progress``: a progress display on
    stderr, per chunk). Frames that stay infeasible are reported on stderr; the run is
    refused when nothing useful came out. The four files are one set
    (:func:`carpus.io.atomic.output_folder`): a staging folder beside ``output``
    replaces it at the end, so a reader never mixes two runs; an existing folder that
    holds sub-folders is refused before the run.
    """
    import math
    import sys

    from carpus.cli.common import load as _load
    from carpus.io.atomic import check_output_folder, output_folder
    from carpus.io.validate import memory_limit
    from carpus.optimization import solver_by_name

    if max_memory is not None:
        memory_limit(max_memory)  # a bad size is refused before the model is loaded
    if reserves is not None and not (math.isfinite(reserves) and reserves > 0):
        raise CarpusError(f"--reserves must be a positive weight per (N m)^2; got {reserves!r}")
    model = _load(model_name, options)
    names = None
    if coordinates is not None:
        names = [c.strip() for c in coordinates.split(",") if c.strip()]
        if not names or len(set(names)) != len(names):
            raise CarpusError(f"invalid --coordinates {coordinates!r}: give distinct names, "
                              "e.g. flexion,deviation")
        for c in names:
            model.coordinate(c)
    motion = _motion(model, motion_file, sine, rate, coordinate, degrees, max_memory, strict)
    qp = solver_by_name(solver)
    problem = _problem(model, motion, posture, jrf, jrf_segment=jrf_segment, jrf_frame=jrf_frame,
                       jrf_alpha=jrf_alpha, jrf_beta=jrf_beta, objective=objective,
                       coordinates=names, reserve_weight=reserves)
    problem.cost_weights()  # validate before creating the folder
    check_output_folder(output, STATIC_OPT_FILES)
    result = _solve(problem, qp, progress=progress)
    note = _infeasible(result, model, motion, problem)
    with output_folder(output, STATIC_OPT_FILES) as stage:
        paths = _write_result(result, motion, model, stage, coordinate=coordinate,
                              problem=problem, posture=posture)
    if note:
        print(f"carpus: warning: {note}", file=sys.stderr)
    return [output / p.name for p in paths]


#: One stderr line whenever the built-in moment-arm regression is used (issue 16).
REGRESSION_WARNING = ("carpus: warning: moment-arms=regression is an UNVERIFIED placeholder "
                      "(spec 3.10's FE polynomials, not checked against Lemay & Crago 1996; FCU's "
                      "FE and every RUD polynomial fitted to carpus's own paths): its force "
                      "differences are an illustration, not a literature comparison")


def _variant(base_spec: Any, base: Any, text: str):
    from carpus.models import variants

    kind, sep, value = text.partition("=")
    if not sep:
        raise CarpusError(f"invalid --variant {text!r}: expected pcsa=FILE or moment-arms=regression|FILE")
    if kind == "pcsa":
        if value == "literature":
            raise CarpusError("--variant pcsa=literature: the literature PCSAs (Chao et al. 1989) are not "
                              "in the paper's text; give a CSV with columns muscle,pcsa_cm2")
        from carpus.io.validate import read_pcsa_csv

        # UTF-8, unique known muscles, finite positive cm² (carpus.io.validate)
        return f"pcsa={Path(value).name}", variants.with_pcsa(base, read_pcsa_csv(value, base.muscle_names))
    if kind == "moment-arms":
        from carpus.io.validate import read_moment_arm_csv

        coefs = variants.lemay_crago_placeholder() if value == "regression" else \
            read_moment_arm_csv(value, base.muscle_names, base.coordinate_names)
        if value == "regression":
            import sys

            print(REGRESSION_WARNING, file=sys.stderr)
        label = "moment-arms=regression (UNVERIFIED placeholder)" if value == "regression" else \
            f"moment-arms={Path(value).name}"
        return label, variants.with_moment_arm_polynomials(base_spec, coefs)
    raise CarpusError(f"invalid --variant {text!r}: kind must be pcsa or moment-arms")


def run_comparison(model_name: str, posture: str, variant_texts: list[str], rate: float,
                   output: Path) -> list[Path]:
    """Base model vs each variant: per-variant result files, comparison.json and figures,
    written as one set (:func:`carpus.io.atomic.output_folder`)."""
    from carpus.compiler import compile
    from carpus.io.atomic import check_output_folder, output_folder
    from carpus.models import model_spec

    if not variant_texts:
        raise CarpusError("give at least one --variant (pcsa=FILE, moment-arms=regression|FILE)")
    spec = model_spec(model_name)
    base = compile(spec)
    variants = [_variant(spec, base, t) for t in variant_texts]
    motion = _motion(base, None, 70.0, rate)
    base_problem = _problem(base, motion, posture, True)
    base_problem.cost_weights()
    check_output_folder(output, COMPARISON_FILES)
    with output_folder(output, COMPARISON_FILES) as stage:
        paths = _comparison(base, motion, posture, variants, base_problem, stage)
    return [output / p.name for p in paths]


def _comparison(base: Any, motion: Any, posture: str, variants: list[tuple[str, Any]],
                base_problem: Any, output: Path) -> list[Path]:
    """The files of :func:`run_comparison`, written into the folder ``output``."""
    from carpus.io import save_figure, write_json, write_records_csv
    from carpus.optimization import static_optimization
    from carpus.optimization.compare import compare_forces
    from carpus.plot.static_opt import StaticOptimizationDisplay

    base_res = static_optimization(base_problem)
    paths = _write_result(base_res, motion, base, output, "base_", problem=base_problem, posture=posture)
    report: dict[str, Any] = {"posture": posture, "base_infeasible_frames": int((~base_res.solved).sum()),
                              "variants": {}}
    for k, (label, model) in enumerate(variants):
        variant_problem = _problem(model, motion, posture, True, geometry=base)
        res = static_optimization(variant_problem)
        cmp = compare_forces(base_res, res)
        stem = f"variant{k + 1}_"
        paths += _write_result(res, motion, model, output, stem, problem=variant_problem, posture=posture)
        rows = cmp.table()
        paths.append(write_records_csv(output / f"{stem}comparison.csv", list(rows[0]),
                                       [list(r.values()) for r in rows]))
        angle = np.rad2deg(motion.q[:, base.coordinate("flexion")])
        paths.append(save_figure(StaticOptimizationDisplay(
            base_res, angle, others=((label, res),), title=f"{posture}, JRF limits on",
            jrf_limits=base_problem.jrf).plot(),
                                 output / f"{stem}comparison.png"))
        muscle, t, diff, pct = cmp.largest
        report["variants"][label] = {
            "infeasible_frames": int((~res.solved).sum()),
            "largest_difference": {"muscle": muscle, "time_s": t, "N": diff, "percent_of_base_peak": pct},
            "muscles": rows,
        }
    paths.append(write_json(report, output / "comparison.json"))
    return paths


def register(app: typer.Typer) -> None:
    """Add ``static-opt`` and ``compare-datasets`` to the CLI."""
    from carpus.cli.common import console

    @app.command("static-opt")
    def static_opt_command(
        model: Annotated[str, typer.Option("--model", help="Built-in model or .osim file.")] = "monsabert2018",
        posture: Annotated[str, typer.Option("--posture", help="palm-down or thumb-up.")] = "palm-down",
        motion: Annotated[Path | None, typer.Option("--motion", help="Coordinates file (.mot/.sto/.csv).")] = None,
        sine: Annotated[float, typer.Option("--sine", help="Amplitude (deg) of the 1-s sine task.")] = 70.0,
        coordinate: Annotated[str | None, typer.Option("--coordinate", "-c", help="Coordinate of the sine task; default flexion, else the model's first.")] = None,
        rate: Annotated[float, typer.Option("--rate", help="Sampling rate of the sine task (Hz).")] = 100.0,
        jrf: Annotated[bool | None, typer.Option("--jrf/--no-jrf", help="Joint-reaction direction limits; default: on where known (monsabert2018, or --jrf-segment and --jrf-frame given).")] = None,
        jrf_segment: Annotated[str | None, typer.Option("--jrf-segment", help="Distal subtree the joint reaction acts on (other models).")] = None,
        jrf_frame: Annotated[str | None, typer.Option("--jrf-frame", help="Segment whose x, y (compression), z axes the JRF angles refer to.")] = None,
        jrf_alpha: Annotated[str | None, typer.Option("--jrf-alpha", help="MIN,MAX degrees of the JRF angle in the frame's x-y plane (default -30,60).")] = None,
        jrf_beta: Annotated[str | None, typer.Option("--jrf-beta", help="MIN,MAX degrees of the JRF angle in the frame's z-y plane (default -85,30).")] = None,
        objective: Annotated[str, typer.Option("--objective", help="auto (stress with PCSAs, else activation), stress or activation.")] = "auto",
        solver: Annotated[str, typer.Option("--solver", help="proxsuite, clarabel or osqp.")] = "proxsuite",
        option: Annotated[list[str] | None, typer.Option("--option", help=MODEL_OPTION_HELP)] = None,
        degrees: Annotated[bool | None, typer.Option("--degrees/--radians", help="Angle unit of a --motion file that does not state inDegrees.")] = None,
        coordinates: Annotated[str | None, typer.Option("--coordinates", help="Coordinates to balance, comma list (default: all unlocked).")] = None,
        reserves: Annotated[float | None, typer.Option("--reserves", help="Add a reserve actuator per coordinate with this cost weight per (N m)^2.")] = None,
        max_memory: Annotated[str | None, typer.Option("--max-memory", help="Refuse runs estimated above this size, e.g. 4G (default: half the RAM).")] = None,
        strict: Annotated[bool, typer.Option("--strict", help=STRICT_HELP)] = False,
        output: Annotated[Path, typer.Option("--output", "-o", help="Output folder.")] = Path("static-opt"),
    ) -> None:
        """Muscle forces by static optimisation with JRF direction limits (Monsabert 2018)."""
        for p in run_static_opt(model, posture, motion, sine, rate, jrf, solver, output, coordinate=coordinate,
                                objective=objective, jrf_segment=jrf_segment, jrf_frame=jrf_frame,
                                jrf_alpha=jrf_alpha, jrf_beta=jrf_beta, options=option, degrees=degrees,
                                coordinates=coordinates, reserves=reserves, max_memory=max_memory,
                                progress=True, strict=strict):
            console.print(f"wrote {p}")

    @app.command("compare-datasets")
    def compare_command(
        variant: Annotated[list[str], typer.Option("--variant", help="pcsa=FILE or moment-arms=regression|FILE (repeatable).")],
        model: Annotated[str, typer.Option("--model", help="Built-in model.")] = "monsabert2018",
        posture: Annotated[str, typer.Option("--posture", help="palm-down or thumb-up.")] = "palm-down",
        rate: Annotated[float, typer.Option("--rate", help="Sampling rate (Hz).")] = 100.0,
        output: Annotated[Path, typer.Option("--output", "-o", help="Output folder.")] = Path("compare-datasets"),
    ) -> None:
        """Static optimisation with one data source swapped, and the force differences."""
        for p in run_comparison(model, posture, variant, rate, output):
            console.print(f"wrote {p}")


def demo_part(output: Path):
    """Both postures and the moment-arm regression comparison, into ``output/static_opt``."""
    for posture in ("palm-down", "thumb-up"):
        for p in run_static_opt("monsabert2018", posture, None, 70.0, 100.0, True, "proxsuite",
                                output / "static_opt" / posture):
            yield f"wrote {p}"
    for p in run_comparison("monsabert2018", "palm-down", ["moment-arms=regression"], 100.0,
                            output / "static_opt" / "compare_datasets"):
        yield f"wrote {p}"
