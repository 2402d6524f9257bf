"""``carpus tremor``: the Yao 2012 FES tremor simulation from the command line.

``register(app)`` adds the command to a typer app; ``demo_part(output)`` runs the
default protocol for ``carpus demo``. Pulse widths are in microseconds and angles
in degrees here only; the library works in seconds and radians.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from carpus.cli.parsing import split_assignment
from carpus.errors import CarpusError

__all__ = ["OUTPUT_FILES", "PAPER_FIGURES", "check_options", "demo_part", "parse_overrides", "parse_pw",
           "register", "run_tremor"]

#: Ranges read off Yao 2012 (axis limits of the figures; spec 4.1).
PAPER_FIGURES = {
    "fig3_simulated_angle_axis_deg": [-20.0, 50.0],
    "fig4_simulated_acceleration_axis_deg_s2": [-300.0, 400.0],
    "fig6_measured_angle_axis_deg": [-10.0, 30.0],
    "fig7_measured_acceleration_axis_g": [0.01, 0.09],
}
_MODELS = ("yao2012",)
_MOMENT_ARMS = ("constant", "monsabert2018")
_LONG_RUN_S = 10.0
#: The output set, written as a whole (:func:`carpus.io.atomic.output_folder`): an
#: existing ``-o`` folder is replaced; other files in it are kept.
OUTPUT_FILES = ("tremor.sto", "summary.json", "angles.png", "acceleration.png")


def parse_pw(text: str, muscles: Sequence[str]) -> dict[str, float]:
    """``"ECRB=300,FCU=400"`` (us) → ``{"ECRB": 3e-4, "FCU": 4e-4}`` (s), checked."""
    out: dict[str, float] = {}
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        name, value = split_assignment(item, "--pw", "MUSCLE=MICROSECONDS, e.g. ECRB=300")
        if name not in muscles:
            raise CarpusError(f"invalid --pw {item!r}: unknown muscle {name!r}; available: "
                              f"{', '.join(muscles)}")
        try:
            us = float(value)
        except ValueError:
            raise CarpusError(f"invalid --pw {item!r}: {value!r} is not a number of us") from None
        if not (math.isfinite(us) and 0.0 <= us <= 1000.0):
            raise CarpusError(f"invalid --pw {item!r}: pulse width must be in [0, 1000] us")
        if name in out:
            raise CarpusError(f"invalid --pw: muscle {name!r} given twice")
        out[name] = us * 1e-6
    if not out:
        raise CarpusError("invalid --pw: give at least one MUSCLE=MICROSECONDS")
    return out


def parse_overrides(items: Sequence[str]) -> dict[str, float]:
    """``["B_FE=1", ...]`` → ``{"B_FE": 1.0}``; names are Yao2012Parameters fields (SI)."""
    from carpus.models.yao2012 import parameter_names

    names = parameter_names()
    out: dict[str, float] = {}
    for item in items:
        name, value = split_assignment(item, "--set", "NAME=VALUE, e.g. B_FE=1.0")
        if name not in names:
            raise CarpusError(f"invalid --set {item!r}: unknown parameter {name!r}; valid names: "
                              f"{', '.join(names)}")
        try:
            out[name] = float(value)
        except ValueError:
            raise CarpusError(f"invalid --set {item!r}: {value!r} is not a number") from None
    return out


def _protocol(pw: dict[str, float], muscles: Sequence[str], *, burst_frequency: float,
              pulse_frequency: float, duration: float, pw_file: Path | None) -> Any:
    from carpus.activation import SampledTrain, SquareBurstTrain, StimulationProtocol

    trains: dict[str, Any] = {}
    for name, width in pw.items():
        # Extensors burst in the first half of each period, flexors in the second
        # (Yao: ECRB and FCU in anti-phase; spec 1.6 [DEFAULT]).
        phase = 0.0 if name.startswith("E") else math.pi
        trains[name] = SquareBurstTrain(pulse_width=width, burst_frequency=burst_frequency,
                                        duty_cycle=0.5, phase=phase)
    if pw_file is not None:
        from carpus.io import read_table

        table = read_table(pw_file)
        if "time" not in table.labels:
            raise CarpusError(f"--pw-file {pw_file}: needs a 'time' column")
        t = table.data[:, table.labels.index("time")]
        for j, label in enumerate(table.labels):
            if label == "time":
                continue
            if label not in muscles:
                raise CarpusError(f"--pw-file {pw_file}: unknown muscle column {label!r}; "
                                  f"available: {', '.join(muscles)}")
            us = table.data[:, j]
            if np.any(~np.isfinite(us) | (us < 0) | (us > 1000)):
                raise CarpusError(f"--pw-file {pw_file}: column {label!r} must be in [0, 1000] us")
            trains[label] = SampledTrain(times=tuple(t), pulse_widths=tuple(us * 1e-6))
    names = tuple(m for m in muscles if m in trains)
    return StimulationProtocol(muscle_names=names, trains=tuple(trains[m] for m in names),
                               frequency=(pulse_frequency,) * len(names), duration=duration)


#: Plausibility bounds of the FES options [DEFAULT]: a burst or pulse period shorter
#: than the 1-ms output step cannot be resolved (tremor is 3-12 Hz, FES pulses 20-50 Hz).
MAX_FREQUENCY_HZ = 1000.0
#: Tolerances below this are below what float64 arithmetic can deliver.
MIN_RTOL = 1e-13
#: Smaller absolute tolerances make the error norm overflow on states at rest (zero).
MIN_ATOL = 1e-15


def check_options(*, duration: float, burst_frequency: float, pulse_frequency: float,
                  rtol: float, atol: float, n_muscles: int = 4,
                  max_memory: str | None = None) -> None:
    """Refuse implausible or too large runs before anything is allocated.

    The memory estimate counts the burst switching times of every muscle (the
    integrator restarts at each), held several times over, and the 1-kHz output
    table (about 80 columns).

    Raises
    ------
    CarpusError
        Naming the option and its value; :class:`~carpus.io.validate.MemoryLimitError`
        with the estimate.
    """
    from carpus.io.validate import check_memory, memory_limit

    if max_memory is not None:
        memory_limit(max_memory)
    for name, v in (("--duration", duration), ("--burst-frequency", burst_frequency)):
        if not (math.isfinite(v) and v > 0):
            raise CarpusError(f"{name} must be a positive number; got {v:g}")
    if not (math.isfinite(pulse_frequency) and pulse_frequency >= 0):
        raise CarpusError(f"--pulse-frequency must be >= 0 Hz; got {pulse_frequency:g}")
    if duration > 3600:
        raise CarpusError(f"--duration {duration:g} s is too long (limit 3600 s)")
    switches = 2.0 * duration * burst_frequency * max(n_muscles, 1)
    check_memory(8.0 * 16 * switches + 8.0 * 80 * (duration * 1000 + 1),
                 f"tremor: {duration:g} s with {burst_frequency:g}-Hz bursts", limit=max_memory,
                 hint="lower --duration or --burst-frequency")
    for name, v in (("--burst-frequency", burst_frequency), ("--pulse-frequency", pulse_frequency)):
        if v > MAX_FREQUENCY_HZ:
            raise CarpusError(f"{name} {v:g} Hz is above {MAX_FREQUENCY_HZ:g} Hz: its period is "
                              "shorter than the 1-ms output step (tremor bursts are 3-12 Hz)")
    if not (math.isfinite(rtol) and MIN_RTOL <= rtol < 1):
        raise CarpusError(f"--rtol {rtol:g}: " + ("below machine precision; use at least "
                                                  f"{MIN_RTOL:g}" if rtol < MIN_RTOL
                                                  else "must be a number in [1e-13, 1)"))
    if not (math.isfinite(atol) and MIN_ATOL <= atol < 1):
        raise CarpusError(f"--atol {atol:g}: must be a number in [{MIN_ATOL:g}, 1)")


#: Simulated seconds of the warm-up run that loads (or, on a cold cache, compiles) the
#: numba kernels before the timed run [DEFAULT].
WARMUP_S = 0.01


def _timed(run: Any, duration: float) -> tuple[Any, float, float]:
    """``(run(duration), wall s of that call, wall s of the warm-up)``.

    A short warm-up call ``run(min(WARMUP_S, duration))`` comes first, so that the
    timed call excludes the one-off loading or compiling of the numba kernels; a
    warm-up that lasts over :data:`carpus.cli.progress.COMPILE_NOTICE_S` (3 s) says, on
    stderr, that it is compiling."""
    from carpus.cli.progress import compile_notice

    t0 = time.perf_counter()
    with compile_notice():
        run(min(WARMUP_S, duration))
    warmup = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = run(duration)
    return out, time.perf_counter() - t0, warmup


def _method(integrator: str) -> str:
    """The method that ``--integrator integrator`` runs: "dopri5", "dop853", "radau5" or
    "semi_implicit"."""
    from carpus.dynamics.integrators import settings_for

    return settings_for(integrator).method


def _timing(duration: float, wall: float, warmup: float) -> dict[str, Any]:
    return {"wall_time_s": wall, "real_time_factor": duration / wall if wall > 0 else None,
            "warmup_s": warmup,
            "timing": ("wall_time_s and real_time_factor: the simulation call alone, after a "
                       f"{WARMUP_S:g}-s warm-up run (warmup_s) that loads or compiles the numba "
                       "kernels; neither includes the analysis or the files")}


def run_tremor(
    output: Path,
    *,
    model: str = "yao2012",
    moment_arms: str = "constant",
    duration: float = 5.0,
    burst_frequency: float = 5.0,
    pulse_frequency: float = 20.0,
    pw: str = "ECRB=300,FCU=400",
    pw_file: Path | None = None,
    overrides: Sequence[str] = (),
    rtol: float = 1e-6,
    atol: float = 1e-6,
    progress: bool = False,
    max_memory: str | None = None,
    integrator: str = "explicit",
) -> Iterator[Path]:
    """Validate, simulate, then write ``tremor.sto``, ``summary.json``, ``angles.png``,
    ``acceleration.png`` into ``output`` (``acceleration.png`` on yao2012 only); yields
    the paths.

    Options are checked by :func:`check_options` first, and the output folder by
    :func:`carpus.io.atomic.check_output_folder`. The four files are written as one set
    (:func:`carpus.io.atomic.output_folder`): into a staging folder beside ``output``
    that replaces it at the end, so a reader never sees files of two runs and a killed
    run leaves the previous complete folder (or none). The paths are yielded once the
    set is in place. ``summary.json``'s ``run.wall_time_s`` and
    ``run.real_time_factor`` time the simulation alone, after a short warm-up run
    (``run.warmup_s``) that loads or compiles the numba kernels. On either model,
    ``settings.integrator`` is the ``--integrator`` option name ("implicit") and
    ``settings.method`` the method it ran ("radau5").
    """
    from carpus.io.atomic import check_output_folder

    check_options(duration=duration, burst_frequency=burst_frequency,
                  pulse_frequency=pulse_frequency, rtol=rtol, atol=atol, max_memory=max_memory)
    from carpus.dynamics.integrators import INTEGRATOR_NAMES

    if integrator not in INTEGRATOR_NAMES:
        raise CarpusError(f"--integrator {integrator!r}: use {', '.join(INTEGRATOR_NAMES)}")
    check_output_folder(output, OUTPUT_FILES)
    from carpus.dynamics.tremor import tremor_metrics
    from carpus.io import save_figure, table_from_arrays, write_json, write_table
    from carpus.io.atomic import output_folder
    from carpus.models.yao2012 import MUSCLES, Yao2012Parameters, with_overrides
    from carpus.models.yao2012_tremor import simulate_yao2012
    from carpus.plot.tremor import TremorDisplay

    if model not in _MODELS:
        if overrides or moment_arms != "constant":
            raise CarpusError(f"--model {model}: --set and --moment-arms apply to the yao2012 "
                              "model only")
        yield from _run_tremor_core(output, model=model, duration=duration,
                                    burst_frequency=burst_frequency,
                                    pulse_frequency=pulse_frequency, pw=pw, pw_file=pw_file,
                                    rtol=rtol, atol=atol, integrator=integrator)
        return
    if moment_arms not in _MOMENT_ARMS and not moment_arms.lower().endswith(".osim"):
        raise CarpusError(f"--moment-arms {moment_arms!r}: use one of {', '.join(_MOMENT_ARMS)}")
    params = with_overrides(Yao2012Parameters(), parse_overrides(list(overrides)))
    prot = _protocol(parse_pw(pw, MUSCLES), MUSCLES, burst_frequency=burst_frequency,
                     pulse_frequency=pulse_frequency, duration=duration, pw_file=pw_file)
    # Yao's model as a configuration of the forward-dynamics core (equal to the dedicated
    # right-hand side it replaced to 1.3e-7 of the angles: tests/models/test_yao2012_core.py)
    def run(t1: float) -> Any:
        return simulate_yao2012(params, prot, (0.0, t1), rtol=rtol, atol=atol,
                                moment_arms=moment_arms, integrator=integrator)

    traj, wall, warmup = _timed(run, duration)
    metrics = tremor_metrics(traj, start=min(0.5, 0.2 * duration), hand_point=params.d,
                             gravity=params.g if params.g > 0 else 9.81)

    cols: dict[str, Any] = {}
    for j, c in enumerate(traj.coordinate_names):
        cols[c] = np.rad2deg(traj.angles[:, j])
    for j, c in enumerate(traj.coordinate_names):
        cols[f"{c}_speed"] = np.rad2deg(traj.velocities[:, j])
    for j, c in enumerate(traj.coordinate_names):
        cols[f"{c}_acceleration"] = np.rad2deg(traj.accelerations[:, j])
    for i, m in enumerate(traj.muscle_names):
        cols[f"{m}_activation"] = traj.activations[:, i]
        cols[f"{m}_fitness"] = traj.fatigue[:, i]
        cols[f"{m}_force"] = traj.forces[:, i]
        cols[f"{m}_pulse_width_us"] = np.round(traj.pulse_width[:, i] * 1e6, 9)
    table = table_from_arrays(traj.time, cols, name="tremor", in_degrees=True)
    deg = np.rad2deg(traj.angles)
    summary: dict[str, Any] = metrics.summary()
    for j, c in enumerate(traj.coordinate_names):
        summary[c]["range_deg"] = [float(deg[:, j].min()), float(deg[:, j].max())]
        summary[c]["max_abs_acc_deg_s2"] = float(np.abs(np.rad2deg(traj.accelerations[:, j])).max())
    summary["settings"] = {
        "model": model, "moment_arms": moment_arms, "duration_s": duration,
        "burst_frequency_hz": burst_frequency, "pulse_frequency_hz": pulse_frequency,
        "pulse_width_us": {m: round(w * 1e6, 9) for m, w in parse_pw(pw, MUSCLES).items()},
        "pw_file": None if pw_file is None else str(pw_file),
        "overrides": parse_overrides(list(overrides)), "rtol": rtol, "atol": atol,
        "integrator": integrator, "method": _method(integrator),
        "analysis": {"band_hz": list(metrics.band), "start_s": metrics.start,
                     "hand_point_m": metrics.hand_point},
    }
    summary["run"] = {"steps": int(traj.n_steps), "rejected_steps": int(traj.n_rejected),
                      "rhs_evaluations": int(traj.n_rhs), **_timing(duration, wall, warmup)}
    summary["paper"] = PAPER_FIGURES
    with output_folder(output, OUTPUT_FILES) as stage:
        write_table(table, stage / "tremor.sto")
        write_json(summary, stage / "summary.json")
        display = TremorDisplay(traj)
        save_figure(display.plot_angles(), stage / "angles.png")
        save_figure(display.plot_acceleration(), stage / "acceleration.png")
    for name in OUTPUT_FILES:
        yield output / name


class _CoreTrajectory:
    """The view of one :class:`carpus.SimulationResult` member that ``tremor_metrics`` reads."""

    def __init__(self, sim: Any, columns: list[int]) -> None:
        self.time = sim.t
        self.angles = sim.q[0][:, columns]
        self.accelerations = sim.qddot[0][:, columns]
        self.coordinate_names = tuple(sim.coordinate_names[j] for j in columns)


def _run_tremor_core(output: Path, *, model: str, duration: float, burst_frequency: float,
                     pulse_frequency: float, pw: str, pw_file: Path | None, rtol: float,
                     atol: float, integrator: str = "explicit") -> Iterator[Path]:
    """Yao's FES protocol on any model (an .osim file with a hand mass, say), through the
    forward-dynamics core: the file's own muscles and activation dynamics, excitations
    ``u = a_r(PW) a_f(f)`` from Yao's FES model; no fatigue."""
    from carpus.cli.common import load as _load
    from carpus.dynamics import integrators as I
    from carpus.dynamics.controls import FESControls
    from carpus.dynamics.forward import simulate
    from carpus.dynamics.tremor import tremor_metrics
    from carpus.io import save_figure, table_from_arrays, write_json, write_table
    from carpus.io.atomic import output_folder
    from carpus.plot.forward import SimulationDisplay

    m = _load(model)
    prot = _protocol(parse_pw(pw, m.muscle_names), m.muscle_names,
                     burst_frequency=burst_frequency, pulse_frequency=pulse_frequency,
                     duration=duration, pw_file=pw_file)
    settings = I.settings_for(integrator, rtol=rtol, atol=atol)

    def run(t1: float) -> Any:
        return simulate(m, FESControls(protocol=prot), (0.0, t1), settings=settings)

    sim, wall, warmup = _timed(run, duration)
    if not sim.ok:
        raise CarpusError(f"tremor simulation on {model} failed: {sim.message[0]}")
    free = [j for j in range(m.n_dof) if not m.coordinate_locked[j]]
    traj = _CoreTrajectory(sim, free)
    metrics = tremor_metrics(traj, start=min(0.5, 0.2 * duration))
    cols: dict[str, Any] = {}
    for key, arr in (("", sim.q[0]), ("_speed", sim.qdot[0]), ("_acceleration", sim.qddot[0])):
        disp = m.to_display(arr)
        for j in free:
            cols[f"{m.coordinate_names[j]}{key}"] = disp[:, j]
    pws = prot.pulse_width(sim.t)
    for i, name in enumerate(m.muscle_names):
        cols[f"{name}_activation"] = sim.activation[0, :, i]
        cols[f"{name}_force"] = sim.tendon_force[0, :, i]
        if name in prot.muscle_names:
            cols[f"{name}_pulse_width_us"] = np.round(pws[:, prot.muscle(name)] * 1e6, 9)
    summary: dict[str, Any] = metrics.summary()
    for j in free:
        c = m.coordinate_names[j]
        summary[c]["range_deg"] = [float(np.min(cols[c])), float(np.max(cols[c]))]
    summary["settings"] = {"model": model, "duration_s": duration,
                           "burst_frequency_hz": burst_frequency,
                           "pulse_frequency_hz": pulse_frequency,
                           "pulse_width_us": {k: round(v * 1e6, 9) for k, v in
                                              parse_pw(pw, m.muscle_names).items()},
                           "pw_file": None if pw_file is None else str(pw_file),
                           "rtol": rtol, "atol": atol, "integrator": integrator,
                           "method": sim.method,
                           "fatigue": False,
                           "muscles": "the model's own (class, curves, activation dynamics)"}
    summary["run"] = {"steps": int(sim.n_steps[0]), "rejected_steps": int(sim.n_rejected[0]),
                      "rhs_evaluations": int(sim.n_rhs[0]), **_timing(duration, wall, warmup)}
    with output_folder(output, OUTPUT_FILES) as stage:
        write_table(table_from_arrays(sim.t, cols, name="tremor", in_degrees=True),
                    stage / "tremor.sto")
        write_json(summary, stage / "summary.json")
        save_figure(SimulationDisplay(sim, m.coordinate_rotational).plot_angles(),
                    stage / "angles.png")
    for name in OUTPUT_FILES[:3]:
        yield output / name


def register(app: typer.Typer) -> None:
    """Add the ``tremor`` command to ``app``."""

    @app.command("tremor")
    def tremor_command(
        output: Annotated[Path, typer.Option("--output", "-o", help="Folder for tremor.sto, summary.json, angles.png, acceleration.png.")],
        model: Annotated[str, typer.Option("--model", help="yao2012 (Yao's 3-DoF model with fatigue), or any model with mass (an .osim path, e.g. wrist_hand_wrist6.osim) run by the forward-dynamics core with its own muscles.")] = "yao2012",
        moment_arms: Annotated[str, typer.Option("--moment-arms", help="constant (Yao), monsabert2018 (posture-dependent FE/RUD) or a path to wrist.osim.")] = "constant",
        duration: Annotated[float, typer.Option("--duration", help="Simulated time (s).")] = 5.0,
        burst_frequency: Annotated[float, typer.Option("--burst-frequency", help="Tremor burst frequency (Hz).")] = 5.0,
        pulse_frequency: Annotated[float, typer.Option("--pulse-frequency", help="FES pulse frequency (Hz).")] = 20.0,
        pw: Annotated[str, typer.Option("--pw", help="Burst pulse widths, MUSCLE=US,... (extensors and flexors in anti-phase).")] = "ECRB=300,FCU=400",
        pw_file: Annotated[Path | None, typer.Option("--pw-file", help="Table (.sto/.csv) of time (s) and PW (us) per muscle column; replaces bursts for those muscles.")] = None,
        set_: Annotated[list[str] | None, typer.Option("--set", help="Override a model parameter, NAME=VALUE in SI units (repeatable).")] = None,
        rtol: Annotated[float, typer.Option("--rtol", help="Relative tolerance.")] = 1e-6,
        atol: Annotated[float, typer.Option("--atol", help="Absolute tolerance.")] = 1e-6,
        integrator: Annotated[str, typer.Option("--integrator", help="explicit (Dormand-Prince 5(4)), explicit8 (DOP853) or implicit (Radau IIA 5: for large joint damping, --set B_FE=3 say, which makes the light rotors stiff).")] = "explicit",
        max_memory: Annotated[str | None, typer.Option("--max-memory", help="Refuse runs estimated above this size, e.g. 4G (default: half the RAM).")] = None,
    ) -> None:
        """FES-driven 3-DoF wrist tremor (Yao 2012): simulate and analyse."""
        from rich.console import Console

        console = Console()
        written = list(run_tremor(output, model=model, moment_arms=moment_arms, duration=duration,
                                  burst_frequency=burst_frequency, pulse_frequency=pulse_frequency,
                                  pw=pw, pw_file=pw_file, overrides=set_ or [], rtol=rtol,
                                  atol=atol, progress=True, max_memory=max_memory,
                                  integrator=integrator))
        console.print("wrote " + ", ".join(str(p) for p in written))


def demo_part(output: Path) -> Iterator[str]:
    """Run the paper's default protocol into ``output / "tremor"``; one line per file."""
    for path in run_tremor(Path(output) / "tremor"):
        yield f"tremor: wrote {path}"
