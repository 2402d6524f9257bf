"""``carpus emg``: synthetic participant, calibration and open-loop prediction.

A participant folder may hold HD-EMG discharge times, excitations, or raw bipolar EMG in
C3D files (``subject.json``'s ``"c3d"`` section, :mod:`carpus.emg.subject`); the same
``calibrate`` and ``predict`` commands read all of them (``emg synth --c3d`` writes one).

``register(app)`` adds the sub-app; ``demo_part(output)`` runs synth → calibrate →
predict for ``carpus demo``. User errors raise :class:`carpus.errors.CarpusError`.

``calibrate`` records the calibration trials in the parameters file
(``calibration.trials``); ``predict`` scores every trial but averages only the
held-out ones (``--include-calibration`` to average all), reports a trial without a
complete cycle as excluded with its reason (one warning line on stderr, no cycle
figure), and writes strict JSON (``null`` plus a ``*_status`` reason, never ``NaN``).
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from carpus.errors import CarpusError
from carpus.io.atomic import output_folder
from carpus.status import ProgressCallback

#: The output sets, written as a whole (:func:`carpus.io.atomic.output_folder`): an
#: existing ``-o`` folder is replaced; other files in it are kept. ``emg synth`` owns
#: its whole folder (a participant carpus made).
PREDICT_FILES = ("*_estimation.sto", "*_cycles.png", "*_pipeline.png", "*_stiffness.png",
                 "summary.json")
SYNTH_FILES = ("*",)

__all__ = ["calibrate", "demo_part", "emg_app", "predict", "register", "synth"]

emg_app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                      help="EMG-driven torque estimation (CEINMS pipeline, 6 MTUs, wrist FE).")


def register(app: typer.Typer) -> None:
    """Add the ``emg`` sub-app to ``app``."""
    app.add_typer(emg_app, name="emg")


def _parse_trials(text: str) -> list[str]:
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise CarpusError(f"invalid --trials {text!r}: expected e.g. 4,5")
    return items


def synth(output: Path, *, n_trials: int = 6, n_cycles: int = 4, seed: int = 7,
          c3d: bool = False, mvc: bool = False) -> list[Path]:
    """Generate and write a synthetic participant; returns the files written.

    ``c3d``: raw bipolar EMG, torque and angle in one C3D file per trial
    (:func:`carpus.emg.synthetic.write_bipolar_subject`; ``mvc`` adds ``mvc.c3d`` and
    normalises to it) instead of discharge times and ``.sto``/``.mot`` files.
    """
    from carpus.emg.synthetic import (
        SyntheticSettings,
        synthetic_subject,
        write_bipolar_subject,
        write_subject,
    )

    if n_trials < 2 or n_cycles < 2:
        raise CarpusError("--n-trials and --cycles must be at least 2")
    if mvc and not c3d:
        raise CarpusError("--mvc needs --c3d (MVC trials are bipolar C3D recordings)")
    sub = synthetic_subject(SyntheticSettings(n_trials=n_trials, n_cycles=n_cycles, seed=seed))
    with output_folder(output, SYNTH_FILES) as stage:
        if c3d:
            written = write_bipolar_subject(sub, stage, seed=seed, mvc=mvc)
        else:
            written = write_subject(sub, stage)
    return [output / Path(p).relative_to(stage) for p in written]


def _resolve(subject, names: list[str]) -> list:
    return [subject.trial(n) for n in names]


def _initial_parameters(path: Path | None, mapping: Any) -> Any:
    """``--initial``: a parameters file (validated); its MTUs must include the mapping's."""
    from carpus.emg.forward import default_parameters, load_parameters

    if path is None:
        return default_parameters()
    p = load_parameters(path)
    mapped = [m for ms in mapping.groups.values() for m in ms]
    missing = [m for m in mapped if m not in p.names]
    if missing:
        raise CarpusError(f"--initial {path}: no parameters for MTU(s) {', '.join(missing)} of "
                          f"the participant's groups; it has {', '.join(p.names)}")
    return p


def calibrate(folder: Path, trials: list[str], output: Path, *, optimizer: str = "fast",
              tendon: str = "elastic", max_evaluations: int | None = None,
              progress: ProgressCallback | None = None, initial: Path | None = None,
              bounds: Path | None = None,
              strength_scale: str = "torque") -> Any:
    """Calibrate on ``trials`` of the participant in ``folder``; writes ``output`` (JSON).

    ``initial``: starting parameters (a ``p.json`` as ``calibrate`` writes, default
    :func:`~carpus.emg.forward.default_parameters`); ``bounds``: a TOML bounds file
    (:func:`~carpus.emg.calibration.read_bounds`); ``optimizer="annealing"`` uses
    :data:`~carpus.emg.calibration.BUDGET_ANNEALING` (``max_evaluations`` replaces its
    budget).
    """
    from carpus.emg.calibration import BUDGET_ANNEALING, Bounds, EMGDrivenModel, read_bounds
    from carpus.emg.subject import load_subject
    from carpus.io import ensure_writable_dir

    if optimizer not in ("fast", "annealing"):
        raise CarpusError(f"invalid --optimizer {optimizer!r}: choose fast or annealing")
    if tendon not in ("elastic", "rigid"):
        raise CarpusError(f"invalid --tendon {tendon!r}: choose elastic or rigid")
    if strength_scale not in ("torque", "initial"):
        raise CarpusError(f"invalid --strength-scale {strength_scale!r}: choose torque or initial")
    if output.suffix.lower() != ".json":
        raise CarpusError(f"-o {output}: expected a .json file name")
    if max_evaluations is not None and not 1 <= max_evaluations <= 10**8:
        raise CarpusError(f"--max-evaluations must be in 1..1e8; got {max_evaluations}")
    ensure_writable_dir(output.parent if str(output.parent) else Path("."))
    box = read_bounds(bounds) if bounds is not None else Bounds()
    subject = load_subject(folder)
    start = _initial_parameters(initial, subject.mapping)
    cal = _resolve(subject, trials)
    kwargs: dict[str, Any] = {}
    if optimizer == "annealing":
        settings = BUDGET_ANNEALING
        if max_evaluations is not None:
            import dataclasses

            settings = dataclasses.replace(settings, max_evaluations=max_evaluations)
        kwargs["annealing"] = settings
    elif max_evaluations is not None:
        kwargs["max_evaluations"] = max_evaluations
    model = EMGDrivenModel(parameters=start, mapping=subject.mapping, bounds=box,
                           optimizer=optimizer, tendon=tendon, progress=progress,
                           strength_scale=strength_scale, **kwargs)  # type: ignore[arg-type]
    model.fit(cal)
    model.save(output)
    _record_trials(output, [tr.name for tr in cal],
                   {"initial": None if initial is None else str(initial),
                    "bounds": None if bounds is None else str(bounds)})
    return model


def _record_trials(path: Path, names: list[str], extra: dict[str, Any] | None = None) -> None:
    """Add ``calibration.trials`` (and ``extra`` entries) to a parameters file written by
    ``EMGDrivenModel.save``."""
    import json

    from carpus.io import write_json

    d = json.loads(path.read_text(encoding="utf-8"))
    d.setdefault("calibration", {})["trials"] = names
    d["calibration"].update(extra or {})
    write_json(d, path)


def _calibration_trials(params: Path) -> list[str]:
    """The calibration trials recorded in ``params`` ([] for files without the record)."""
    import json

    try:
        d = json.loads(Path(params).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []  # load_parameters reports the unreadable file
    trials = d.get("calibration", {}).get("trials", []) if isinstance(d, dict) else []
    return [str(t) for t in trials] if isinstance(trials, list) else []


def predict(folder: Path, params: Path, output: Path, *, tendon: str = "elastic",
            figures: bool = True, include_calibration: bool = False,
            warn: Any = None) -> list[Path]:
    """Open-loop prediction on every trial; per-trial .sto, summary.json and figures.

    The participant average uses the held-out trials (those not named in the
    parameters file's ``calibration.trials``) unless ``include_calibration``. A trial
    without a complete cycle is listed as excluded with its reason, gets no cycle
    figure, and ``warn(message)`` (default: print to stderr) is called once for it.
    """
    from carpus.emg.calibration import EMGDrivenModel
    from carpus.emg.evaluation import evaluate_trial, participant_summary
    from carpus.emg.subject import load_subject
    from carpus.io import (
        save_figure,
        table_from_arrays,
        write_json,
        write_table,
    )
    from carpus.plot.emg import CycleTorqueDisplay, PipelineDisplay, StiffnessDisplay

    if tendon not in ("elastic", "rigid"):
        raise CarpusError(f"invalid --tendon {tendon!r}: choose elastic or rigid")
    model = EMGDrivenModel.load(params, tendon=tendon)
    calibration_trials = _calibration_trials(params)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        subject = load_subject(folder)
    notes = [str(w.message) for w in caught]
    results = []
    excluded = {}
    for tr in subject.trials:
        if tr.flat_groups:
            excluded[tr.name] = f"no activity in {', '.join(tr.flat_groups)}"
            continue
        res = model.predict(tr)
        ev = evaluate_trial(tr.time, tr.torque, res.torque, name=tr.name)
        results.append((tr, res, ev))
    if not results:
        raise CarpusError(f"{folder}: no trial could be predicted ({excluded})")
    # everything computed: now write, as one set
    with output_folder(output, PREDICT_FILES) as stage:
        written: list[Path] = []
        for tr, res, ev in results:
            cols: dict[str, Any] = {"torque_measured": tr.torque, "torque_estimated": res.torque}
            for i, m in enumerate(res.muscles):
                cols[f"{m}_excitation"] = res.excitation[:, i]
                cols[f"{m}_activation"] = res.activation[:, i]
                cols[f"{m}_force"] = res.force[:, i]
                cols[f"{m}_fiber_length"] = res.fiber_length[:, i]
                cols[f"{m}_fiber_velocity"] = res.fiber_velocity[:, i]
                if res.mtu_stiffness is not None:
                    cols[f"{m}_mtu_stiffness"] = res.mtu_stiffness[:, i]
            if res.joint_stiffness is not None:
                cols["joint_stiffness"] = res.joint_stiffness
            written.append(write_table(table_from_arrays(tr.time, cols, name=f"{tr.name}_estimation",
                                                         in_degrees=False),
                                       stage / f"{tr.name}_estimation.sto"))
            if figures and not ev.excluded:  # an excluded trial has no cycle to draw
                written.append(save_figure(CycleTorqueDisplay(ev).plot(), stage / f"{tr.name}_cycles.png"))
            if figures:
                written.append(save_figure(PipelineDisplay(res, tr.torque, tr.name).plot(),
                                           stage / f"{tr.name}_pipeline.png"))
                written.append(save_figure(StiffnessDisplay(res).plot(),
                                           stage / f"{tr.name}_stiffness.png"))
        say = warn if warn is not None else (lambda msg: print(f"carpus: warning: {msg}", file=sys.stderr))
        for _, _, ev in results:
            if ev.excluded:
                excluded[ev.name] = ev.reason
                say(f"trial {ev.name} excluded from the cycle scores: {ev.reason}")
        summary = {
            "participant": subject.name, "parameters": str(params), "tendon": tendon,
            "calibration_trials": calibration_trials,
            "trials": [dict(ev.to_dict(),
                            role="calibration" if ev.name in calibration_trials else "held-out",
                            joint_stiffness_mean_Nm_per_rad=(
                                None if res.joint_stiffness is None else float(res.joint_stiffness.mean())))
                       for _, res, ev in results],
            "participant_average": participant_summary(
                [ev for _, _, ev in results], calibration_trials=calibration_trials,
                include_calibration=include_calibration),
            "excluded": excluded, "warnings": notes,
        }
        written.append(write_json(summary, stage / "summary.json"))
    return [output / p.name for p in written]


@emg_app.command("synth")
def synth_command(
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the participant files.")],
    n_trials: Annotated[int, typer.Option("--n-trials", help="Number of trials.")] = 6,
    cycles: Annotated[int, typer.Option("--cycles", help="FE cycles per trial.")] = 4,
    seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 7,
    c3d: Annotated[bool, typer.Option("--c3d", help="Raw bipolar EMG, torque and angle in one C3D file per trial.")] = False,
    mvc: Annotated[bool, typer.Option("--mvc", help="With --c3d: add mvc.c3d and normalise to it.")] = False,
) -> None:
    """Write a synthetic participant (discharges, torque, angle, MuscleAnalysis, truth;
    or, with --c3d, bipolar EMG in C3D files)."""
    files = synth(output, n_trials=n_trials, n_cycles=cycles, seed=seed, c3d=c3d, mvc=mvc)
    typer.echo(f"wrote {len(files)} files to {output}")


@emg_app.command("calibrate")
def calibrate_command(
    folder: Annotated[Path, typer.Argument(help="Participant folder (see `carpus emg synth`).")],
    trials: Annotated[str, typer.Option("--trials", help="Calibration trials, e.g. 4,5.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Parameters file (.json).")] = Path("params.json"),
    optimizer: Annotated[str, typer.Option("--optimizer", help="fast or annealing.")] = "fast",
    tendon: Annotated[str, typer.Option("--tendon", help="elastic (EET) or rigid.")] = "elastic",
    max_evaluations: Annotated[int | None, typer.Option("--max-evaluations", help="Budget (annealing: evaluations, default 16000; fast: iterations per start).")] = None,
    initial: Annotated[Path | None, typer.Option("--initial", help="Starting parameters (.json, as calibrate writes).")] = None,
    bounds: Annotated[Path | None, typer.Option("--bounds", help="Calibration bounds (.toml; docs/emg.md).")] = None,
    strength_scale: Annotated[str, typer.Option("--strength-scale", help="torque: strength bounds relative to the torque-matched strength; initial: absolute.")] = "torque",
) -> None:
    """Calibrate the six-MTU model on the given trials (progress on stderr)."""
    from carpus.cli.progress import progress_reporter

    names = _parse_trials(trials)
    unit = "evaluations" if optimizer == "annealing" else "starts"
    with progress_reporter(f"emg calibrate ({optimizer})", unit=unit) as bar:
        t0 = time.perf_counter()
        model = calibrate(folder, names, output, optimizer=optimizer, tendon=tendon,
                          max_evaluations=max_evaluations, progress=bar, initial=initial,
                          bounds=bounds, strength_scale=strength_scale)
    typer.echo(f"wrote {output} (objective {model.objective_:.5g} from "
               f"{model.initial_objective_:.5g}, {model.n_evaluations_} runs, "
               f"{time.perf_counter() - t0:.1f} s)")


@emg_app.command("predict")
def predict_command(
    folder: Annotated[Path, typer.Argument(help="Participant folder.")],
    params: Annotated[Path, typer.Option("--params", help="Calibrated parameters (.json).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Output folder.")] = Path("emg-predict"),
    tendon: Annotated[str, typer.Option("--tendon", help="elastic (EET) or rigid.")] = "elastic",
    include_calibration: Annotated[bool, typer.Option("--include-calibration", help="Average the calibration trials too (default: held-out trials only).")] = False,
) -> None:
    """Run the calibrated model open-loop on every trial; write .sto, summary.json, figures."""
    files = predict(folder, params, output, tendon=tendon, include_calibration=include_calibration)
    typer.echo(f"wrote {len(files)} files to {output}")


def demo_part(output: Path) -> Iterator[str]:
    """synth → calibrate (fast) → predict into ``output / "emg"``; one line per written file."""
    root = Path(output) / "emg"
    data = root / "synthetic_subject"
    for p in synth(data, n_trials=4, n_cycles=3):
        yield f"wrote {p}"
    params = root / "params.json"
    calibrate(data, ["3", "4"], params)
    yield f"wrote {params}"
    for p in predict(data, params, root / "prediction"):
        yield f"wrote {p}"
