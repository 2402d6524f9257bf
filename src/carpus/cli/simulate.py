"""``carpus simulate``: forward dynamics of any model under constant or tabulated excitations."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from carpus.cli.parsing import MODEL_OPTION_HELP, STRICT_HELP
from carpus.errors import CarpusError

__all__ = ["OUTPUT_FILES", "parse_excitations", "register", "run_simulate"]

_LONG_RUN_S = 5.0
#: Output intervals of the warm-up run before the timed one [DEFAULT].
WARMUP_INTERVALS = 10
#: The output set, written as a whole (:func:`carpus.io.atomic.output_folder`): an
#: existing ``-o`` folder is replaced; other files in it are kept.
OUTPUT_FILES = ("states.sto", "forces.sto", "summary.json", "angles.png")
#: ``--integrator`` values: DP5(4), DOP853, Radau IIA 5, semi-implicit Euler.
INTEGRATORS = ("explicit", "explicit8", "implicit", "semi-implicit")  # = integrators.INTEGRATOR_NAMES


def parse_excitations(items: Sequence[str]) -> dict[str, float]:
    """``["ECRB=0.2,FCU=0.2", "PL=0.1"]`` → ``{"ECRB": 0.2, "FCU": 0.2, "PL": 0.1}``."""
    out: dict[str, float] = {}
    for item in items:
        for part in item.split(","):
            name, sep, value = part.partition("=")
            name = name.strip()
            if not sep or not name:
                raise CarpusError(f"invalid --excitation {part!r}: expected MUSCLE=VALUE, "
                                  "e.g. ECRB=0.2")
            try:
                v = float(value)
            except ValueError:
                raise CarpusError(f"invalid --excitation {part!r}: {value!r} is not a number") \
                    from None
            if not math.isfinite(v):
                raise CarpusError(f"invalid --excitation {part!r}: the value must be finite")
            if name in out:
                raise CarpusError(f"invalid --excitation: {name!r} is given twice")
            out[name] = v
    return out


def _controls_from_file(path: Path, model: Any) -> Any:
    from carpus.dynamics.controls import TableControls
    from carpus.io import read_table

    table = read_table(path)
    if "time" not in table.labels:
        raise CarpusError(f"--controls {path}: no 'time' column")
    names, cols = [], []
    for j, label in enumerate(table.labels):
        if label == "time":
            continue
        # OpenSim writes actuator paths or names (e.g. /forceset/ECRB)
        names.append(label.rstrip("/").split("/")[-1])
        cols.append(j)
    return TableControls(time=table.data[:, table.labels.index("time")],
                         values=table.data[:, cols], names=tuple(names), source=f"--controls {path}")


def _controls_from_emg(folder: Path, trial: str, default: float, model: Any) -> Any:
    """A participant's trial (``subject.json`` folder) as EMG-driven excitations of
    ``model``'s muscles: each MTU by its own name, else ``subject.json``'s
    ``model_muscles``, else the Monsabert substitute (PL for FDSR)."""
    from carpus.emg import excitation_controls
    from carpus.emg.mtu_kinematics import MONSABERT_SUBSTITUTES
    from carpus.emg.subject import load_subject

    subject = load_subject(folder, [trial])
    given = subject.info.get("model_muscles") or {}
    rename = {}
    for muscles in subject.mapping.groups.values():
        for mtu in muscles:
            for candidate in (mtu, given.get(mtu), MONSABERT_SUBSTITUTES.get(mtu)):
                if candidate in model.muscle_index:
                    rename[mtu] = candidate
                    break
            else:
                raise CarpusError(f"--emg {folder}: model {model.name!r} has no muscle for MTU "
                                  f"{mtu!r}; map it with model_muscles in subject.json")
    return excitation_controls(subject.trial(trial), subject.mapping, model_muscles=rename,
                               default=default)


def run_simulate(
    model_name: str,
    output: Path,
    *,
    excitations: Sequence[str] = (),
    default_excitation: float = 0.0,
    controls: Path | None = None,
    duration: float = 1.0,
    integrator: str = "explicit",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    tendon: str = "model",
    curves: str | None = None,
    report_interval: float = 0.001,
    options: Sequence[str] = (),
    initial: Sequence[str] = (),
    progress: bool = False,
    max_memory: str | None = None,
    emg: Path | None = None,
    trial: str | None = None,
    strict: bool = False,
) -> Iterator[Path]:
    """Simulate, then write ``states.sto``, ``forces.sto``, ``summary.json``, ``angles.png``.

    Nothing is written before the simulation has succeeded. The output's size
    (``duration / report_interval`` rows) is checked against the memory limit
    (``max_memory``, default half the RAM) before the run. The four files are one set
    (:func:`carpus.io.atomic.output_folder`): a staging folder beside ``output``
    replaces it at the end, so a reader never mixes two runs; the paths are yielded
    once the set is in place. Timing (``summary.json``): ``wall_time_s`` is the
    ``simulate`` call, ``integration_time_s`` and ``real_time_factor`` its integration
    alone, both measured after a warm-up run of :data:`WARMUP_INTERVALS` output
    intervals (``warmup_s``: loading or compiling the numba kernels); a warm-up over
    3 s prints that it is compiling. ``progress``: a progress display on stderr for
    runs longer than 5 s. ``initial`` angles outside a coordinate's range are one
    warning line on stderr, or with ``strict`` an error.
    """
    import warnings

    from carpus.cli.common import load as _load
    from carpus.cli.parsing import check_angles_in_range, parse_assignments_deg
    from carpus.cli.progress import compile_notice, progress_reporter
    from carpus.dynamics import integrators as I
    from carpus.dynamics.controls import ConstantControls
    from carpus.dynamics.forward import ControlClampWarning, simulate
    from carpus.io import save_figure, table_from_arrays, write_json, write_table
    from carpus.io.atomic import check_output_folder, output_folder
    from carpus.plot.forward import SimulationDisplay
    from carpus.state import State

    sources = [name for name, given in (("--excitation", bool(excitations)),
                                        ("--controls", controls is not None),
                                        ("--emg", emg is not None)) if given]
    if len(sources) > 1:
        raise CarpusError(f"give one of --excitation, --controls and --emg; got {' and '.join(sources)}")
    if (emg is None) != (trial is None):
        raise CarpusError("--emg SUBJECT_DIR and --trial NAME go together")
    if not (math.isfinite(duration) and 0 < duration <= 3600):
        raise CarpusError(f"--duration must be in (0, 3600] s; got {duration:g}")
    if integrator not in INTEGRATORS:
        raise CarpusError(f"--integrator {integrator!r}: use {', '.join(INTEGRATORS)}")
    if not (math.isfinite(report_interval) and 0 < report_interval <= duration):
        raise CarpusError(f"--report-interval must be in (0, --duration] s; got {report_interval:g}")
    if not math.isfinite(default_excitation):
        raise CarpusError(f"--default-excitation must be a finite number; got {default_excitation!r}")
    if not (math.isfinite(rtol) and rtol > 0 and math.isfinite(atol) and atol > 0):
        raise CarpusError(f"--rtol/--atol must be positive finite numbers; got {rtol:g}, {atol:g}")
    if rtol < 1e-13:
        raise CarpusError(f"--rtol {rtol:g}: below machine precision; use at least 1e-13")
    if atol < 1e-15:
        raise CarpusError(f"--atol {atol:g}: too small (the error norm overflows on states at "
                          "rest); use at least 1e-15")
    from carpus.io.validate import check_memory, memory_limit

    if max_memory is not None:
        memory_limit(max_memory)
    model = _load(model_name, list(options))
    rows = duration / report_interval + 1
    # every output column (n, per muscle and coordinate) about 4 times: the run, the tables,
    # their text and the figure
    check_memory(8.0 * 4 * rows * (6 * model.n_muscles + 4 * model.n_dof + 1),
                 f"simulate: {rows:.0f} output rows", limit=max_memory,
                 hint="raise --report-interval or lower --duration")
    if emg is not None:
        ctl = _controls_from_emg(emg, str(trial), default_excitation, model)
    elif controls is not None:
        ctl = _controls_from_file(controls, model)
    else:
        ctl = ConstantControls(values=parse_excitations(excitations), default=default_excitation)
    try:
        settings = I.settings_for(integrator, rtol=rtol, atol=atol)
    except CarpusError as exc:
        raise CarpusError(f"--rtol/--atol: {exc}") from None
    x0 = None
    if initial:
        q = np.array(model.coordinate_default, dtype=np.float64)
        given = parse_assignments_deg(model, list(initial), "--initial")
        check_angles_in_range(model, np.array(list(given.values())), strict=strict,
                              source="--initial", coordinates=list(given))
        for name, value in given.items():
            q[model.coordinate(name)] = value
        x0 = State(q=q, qdot=np.zeros(model.n_dof))
    check_output_folder(output, OUTPUT_FILES)

    def run(t1: float, bar: Any = None) -> Any:
        return simulate(model, ctl, (0.0, t1), x0, settings=settings,
                        report_interval=min(report_interval, t1), tendon=tendon,
                        curves=curves, progress=bar)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ControlClampWarning)
        # a short warm-up run first loads (or compiles) the numba kernels, so that the
        # timed run below excludes that one-off cost
        t0 = time.perf_counter()
        with compile_notice():
            run(min(duration, WARMUP_INTERVALS * report_interval))
        warmup = time.perf_counter() - t0
        with progress_reporter("simulate", unit="periods",
                               enabled=progress and duration > _LONG_RUN_S) as bar:
            t0 = time.perf_counter()
            sim = run(duration, bar)
            wall = time.perf_counter() - t0
    import sys

    seen: set[str] = set()  # the warm-up and the run warn alike: once each
    for w in caught:
        if str(w.message) not in seen:
            seen.add(str(w.message))
            print(f"carpus: warning: {w.message}", file=sys.stderr)
    if not sim.ok:
        raise CarpusError(f"simulation failed: {sim.message[0]}")

    free = [j for j in range(model.n_dof) if not model.coordinate_locked[j]]
    states: dict[str, Any] = {}
    q_disp = model.to_display(sim.q[0])
    qd_disp = model.to_display(sim.qdot[0])
    for j in free:
        states[model.coordinate_names[j]] = q_disp[:, j]
    for j in free:
        states[f"{model.coordinate_names[j]}_speed"] = qd_disp[:, j]
    for i, m in enumerate(model.muscle_names):
        states[f"{m}_activation"] = sim.activation[0, :, i]
    for i, m in enumerate(model.muscle_names):
        states[f"{m}_fiber_length"] = sim.fiber_length[0, :, i]
    forces: dict[str, Any] = {}
    for i, m in enumerate(model.muscle_names):
        forces[m] = sim.tendon_force[0, :, i]
    for i, m in enumerate(model.muscle_names):
        forces[f"{m}_excitation"] = sim.excitation[0, :, i]
    for i, m in enumerate(model.muscle_names):
        forces[f"{m}_mtu_length"] = sim.mtu_length[0, :, i]
    final = {model.coordinate_names[j]: float(states[model.coordinate_names[j]][-1]) for j in free}
    summary = {
        "model": model.name,
        "source": model_name,
        "final_deg": final,
        "range_deg": {model.coordinate_names[j]: [float(np.min(states[model.coordinate_names[j]])),
                                                  float(np.max(states[model.coordinate_names[j]]))]
                      for j in free},
        "status": "ok",
        "message": sim.message[0],
        "steps": int(sim.n_steps[0]),
        "rejected_steps": int(sim.n_rejected[0]),
        "rhs_evaluations": int(sim.n_rhs[0]),
        "integrator": integrator,
        "method": sim.method,
        "wall_time_s": wall,
        "integration_time_s": sim.wall_time,
        "real_time_factor": duration / sim.wall_time if sim.wall_time > 0 else None,
        "warmup_s": warmup,
        "timing": ("wall_time_s: the simulate() call (packing the controls, initial "
                   "equilibrium, integration, output arrays); integration_time_s and "
                   "real_time_factor: the integration alone; both after a warm-up run "
                   "(warmup_s) that loads or compiles the numba kernels; none includes "
                   "loading the model or writing the files"),
        "settings": {"duration_s": duration, "rtol": rtol, "atol": atol, "tendon": tendon,
                     "curves": curves, "report_interval_s": report_interval,
                     "controls": str(controls) if controls is not None else None,
                     "emg": None if emg is None else {"subject": str(emg), "trial": trial},
                     "excitations": parse_excitations(excitations),
                     "default_excitation": default_excitation,
                     "initial_deg": list(initial)},
        "units": {"coordinates": "deg (m for sliders)", "forces": "N", "lengths": "m"},
    }
    display = SimulationDisplay(sim, model.coordinate_rotational)
    with output_folder(output, OUTPUT_FILES) as stage:
        write_table(table_from_arrays(sim.t, states, name="states", in_degrees=True),
                    stage / "states.sto")
        write_table(table_from_arrays(sim.t, forces, name="forces", in_degrees=False),
                    stage / "forces.sto")
        write_json(summary, stage / "summary.json")
        save_figure(display.plot_angles(), stage / "angles.png")
    for name in OUTPUT_FILES:
        yield output / name


def register(app: typer.Typer) -> None:
    """Add the ``simulate`` command to ``app``."""

    @app.command("simulate")
    def simulate_command(
        model: Annotated[str, typer.Argument(help="Built-in model name or path to an .osim file.")],
        output: Annotated[Path, typer.Option("--output", "-o", help="Folder for states.sto, forces.sto, summary.json, angles.png.")],
        excitation: Annotated[list[str] | None, typer.Option("--excitation", "-e", help="Constant excitations, MUSCLE=VALUE[,MUSCLE=VALUE...] (repeatable).")] = None,
        default_excitation: Annotated[float, typer.Option("--default-excitation", help="Excitation of the muscles not named.")] = 0.0,
        controls: Annotated[Path | None, typer.Option("--controls", help="OpenSim controls table (.sto/.mot/.csv): time and one column per muscle, interpolated linearly.")] = None,
        duration: Annotated[float, typer.Option("--duration", help="Simulated time (s).")] = 1.0,
        integrator: Annotated[str, typer.Option("--integrator", help="explicit (Dormand-Prince 5(4)), explicit8 (DOP853, fewer steps at tight tolerances on smooth problems), implicit (Radau IIA 5, for stiff tendons and large damping) or semi-implicit (MuJoCo's fixed-step Euler, 2-ms steps, no tolerances).")] = "explicit",
        rtol: Annotated[float, typer.Option("--rtol", help="Relative tolerance.")] = 1e-8,
        atol: Annotated[float, typer.Option("--atol", help="Absolute tolerance.")] = 1e-10,
        tendon: Annotated[str, typer.Option("--tendon", help="model (each muscle as its class defines), rigid or equilibrium.")] = "model",
        curves: Annotated[str | None, typer.Option("--curves", help="Force curves for muscles without their own (thelen2003, millard2012, degroote2016, ceinms, yao2012).")] = None,
        report_interval: Annotated[float, typer.Option("--report-interval", help="Output step (s).")] = 0.001,
        initial: Annotated[list[str] | None, typer.Option("--initial", help="Initial coordinate, NAME=DEGREES (repeatable); at rest.")] = None,
        option: Annotated[list[str] | None, typer.Option("--option", help=MODEL_OPTION_HELP)] = None,
        max_memory: Annotated[str | None, typer.Option("--max-memory", help="Refuse runs estimated above this size, e.g. 4G (default: half the RAM).")] = None,
        emg: Annotated[Path | None, typer.Option("--emg", help="Participant folder (subject.json): drive the muscles with a trial's EMG excitations.")] = None,
        trial: Annotated[str | None, typer.Option("--trial", help="The trial of --emg.")] = None,
        strict: Annotated[bool, typer.Option("--strict", help=STRICT_HELP)] = False,
    ) -> None:
        """Forward dynamics of MODEL under constant or tabulated muscle excitations."""
        from rich.console import Console

        written = list(run_simulate(model, output, excitations=excitation or [],
                                    default_excitation=default_excitation, controls=controls,
                                    duration=duration, integrator=integrator, rtol=rtol,
                                    atol=atol, tendon=tendon, curves=curves,
                                    report_interval=report_interval, options=option or [],
                                    initial=initial or [], progress=True,
                                    max_memory=max_memory, emg=emg, trial=trial,
                                    strict=strict))
        Console().print("wrote " + ", ".join(str(p) for p in written))


def demo_part(output: Path) -> Iterator[str]:
    """The forward-dynamics job on the built-in Monsabert wrist into ``output / "simulate"``.

    ECRB and FCU at 0.2, the other muscles at 0.01, 1 s from rest at neutral, palm down
    (the model's gravity), Thelen 2003 curves on rigid tendons (the paper gives no
    tendon model).
    """
    for path in run_simulate("monsabert2018", Path(output) / "simulate",
                             excitations=["ECRB=0.2,FCU=0.2"], default_excitation=0.01,
                             duration=1.0, curves="thelen2003"):
        yield f"simulate: wrote {path}"
