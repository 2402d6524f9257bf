"""``carpus demo``: the main job on built-in data, written to one folder.

The Monsabert 2018 wrist geometry (FE and RUD sweeps) checked against the paper,
then every workflow's own demo part: the model exported as OpenSim ``.osim`` (and what the
file computes, in carpus and, if installed, in OpenSim), static optimisation (both
postures and a dataset comparison), forward dynamics under constant excitations, the
Yao 2012 tremor simulation, the EMG-driven
pipeline and HD-EMG decomposition. The model is drawn as an interactive offline page
(``model.html``, :mod:`carpus.plot.viewer`) and a PNG (``model.png``), and
``index.html`` (:mod:`carpus.plot.report`) links every part: each folder's figures with
their numbers, the papers' values beside carpus's, the settings and versions.

The folder is one output set (:func:`carpus.io.atomic.output_folder`): every file and
every part's sub-folder is written into a staging folder beside ``-o DIR`` that
replaces ``DIR`` at the end, so a failure or a kill mid-run leaves the previous demo
folder as it was, and a rerun keeps a user's own plain files in ``DIR``. The paths the
parts record in their JSON files (an input an earlier part wrote) name ``DIR``.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from carpus._version import __version__
from carpus.cli.progress import ProgressCallback
from carpus.geometry.sweep import sweep_coordinate
from carpus.io import save_figure, write_json, write_sweep_csv
from carpus.io.atomic import output_folder
from carpus.model import Model
from carpus.models import load_model
from carpus.plot import MomentArmDisplay

__all__ = ["OUTPUT_FILES", "PAPER_GEOMETRY", "WORKFLOW_PARTS", "geometry_summary", "run_demo"]

#: The workflows whose ``demo_part(output)`` writes a sub-folder of that name, in order.
WORKFLOW_PARTS = ("osim", "static_opt", "simulate", "tremor", "emg", "hdemg")

#: The files the demo writes at the top of its folder (:func:`carpus.io.atomic.output_folder`
#: patterns); with the parts' sub-folders they are the previous run's on a rerun, any
#: other plain file in the folder is the user's and is kept.
OUTPUT_FILES = ("summary.json", "index.html", "model.html", "model.png", "monsabert2018_*")

#: Monsabert 2018, Results: (muscle, value in mm) of the extremes it reports.
PAPER_GEOMETRY = {
    "fe_excursion_min": ("ECU", 6.4),
    "fe_excursion_max": ("FCU", 33.2),
    "fe_moment_arm_min": ("ECU", 3.0),
    "fe_moment_arm_max": ("PL", 29.5),
    "rud_excursion_min": ("FCR", 4.9),
    "rud_excursion_max": ("ECRL", 13.8),
    "rud_moment_arm_min": ("FCR", 7.2),
    "rud_moment_arm_max": ("APL", 30.9),
}


def _extreme(names: tuple[str, ...], values: np.ndarray, pick: Any) -> tuple[str, float]:
    i = int(pick(values))
    return names[i], round(float(values[i]) * 1e3, 2)


def geometry_summary(model: Model) -> dict[str, Any]:
    """Paper-vs-carpus extremes over FE -50..50 deg and RUD -15..15 deg (mm).

    Excursion = max - min length; FE moment arms: extremes of |r| over all angles;
    RUD moment arms: the smallest and largest per-muscle peak |r|.
    """
    fe = sweep_coordinate(model, "flexion", np.deg2rad(np.arange(-50, 50.25, 0.25)))
    rud = sweep_coordinate(model, "deviation", np.deg2rad(np.arange(-15, 15.25, 0.25)))
    names = model.muscle_names
    fe_arm = np.abs(fe.moment_arms[:, :, 0])
    rud_peak = np.abs(rud.moment_arms[:, :, 1]).max(axis=0)
    ours = {
        "fe_excursion_min": _extreme(names, fe.total_excursion(), np.argmin),
        "fe_excursion_max": _extreme(names, fe.total_excursion(), np.argmax),
        "fe_moment_arm_min": _extreme(names, fe_arm.min(axis=0), np.argmin),
        "fe_moment_arm_max": _extreme(names, fe_arm.max(axis=0), np.argmax),
        "rud_excursion_min": _extreme(names, rud.total_excursion(), np.argmin),
        "rud_excursion_max": _extreme(names, rud.total_excursion(), np.argmax),
        "rud_moment_arm_min": _extreme(names, rud_peak, np.argmin),
        "rud_moment_arm_max": _extreme(names, rud_peak, np.argmax),
    }
    return {
        key: {
            "paper_muscle": PAPER_GEOMETRY[key][0],
            "paper_mm": PAPER_GEOMETRY[key][1],
            "carpus_muscle": ours[key][0],
            "carpus_mm": ours[key][1],
            "difference_percent": round(100 * (ours[key][1] / PAPER_GEOMETRY[key][1] - 1), 1),
        }
        for key in PAPER_GEOMETRY
    }


def run_demo(output: Path, *, progress: ProgressCallback | None = None) -> Iterator[str]:
    """Write the demo results into ``output``; yields one line per file written.

    The whole set is written into a staging folder that replaces ``output`` when the
    last file is written (module docstring); the lines name the files by their final
    place under ``output``.

    ``progress(done, total, info)`` (the library's progress signature,
    :class:`carpus.cli.progress.ProgressCallback`), when given, is called as each part
    finishes: the geometry, the model view, each workflow (``info = {"part": name}``) and
    the summary with the report; ``total`` is known from the start.

    Raises
    ------
    CarpusError
        ``output`` cannot be replaced (a file, the working folder, a folder holding
        sub-folders the demo does not write) or written; nothing is changed.
    """
    parts = _workflow_parts()
    total = 2 + len(parts) + 1
    done = 0

    def step(name: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, {"part": name})

    if progress is not None:
        progress(0, total, {"part": "geometry"})
    owns = (*OUTPUT_FILES, *(name for name, _ in parts))
    with output_folder(output, owns) as stage:
        for line in _write_demo(stage, parts, step, shown_as=Path(output).name,
                                shown_at=Path(output)):
            yield line.replace(str(stage), str(output))
    step("report")
    yield f"wrote {output / 'index.html'}"


def _write_demo(output: Path, parts: list[tuple[str, Any]], step: Callable[[str], None], *,
                shown_as: str, shown_at: Path) -> Iterator[str]:
    """The demo's files and parts into the (staging) folder ``output``, whose final path
    is ``shown_at`` and final name ``shown_as`` (in ``index.html``); ``step(part)`` after
    each part but the report, whose line the caller prints once the set is in place."""
    t0 = time.perf_counter()
    model = load_model("monsabert2018")
    summary: dict[str, Any] = {
        "carpus_version": __version__,
        "python": platform.python_version(),
        "model": model.name,
        "citation": model.citation,
        "files": {},
    }
    sweeps = {
        "flexion": sweep_coordinate(model, "flexion", np.deg2rad(np.arange(-70, 70.5, 1.0))),
        "deviation": sweep_coordinate(model, "deviation", np.deg2rad(np.arange(-30, 40.5, 1.0))),
    }
    for coord, sweep in sweeps.items():
        stem = output / f"monsabert2018_{coord}"
        write_sweep_csv(sweep, stem.with_suffix(".csv"))
        save_figure(MomentArmDisplay(sweep).plot(), stem.with_suffix(".png"))
        summary["files"][f"{coord}_csv"] = stem.with_suffix(".csv").name
        summary["files"][f"{coord}_png"] = stem.with_suffix(".png").name
        yield f"wrote {stem.with_suffix('.png')} and .csv"
    summary["geometry_vs_paper"] = geometry_summary(model)
    step("geometry")
    from carpus.plot.viewer import model_png, write_model_html

    view_pose = np.deg2rad([30.0, 10.0])
    write_model_html(model, output / "model.html", view_pose, steps=9,
                     title="monsabert2018: paths, wrapping cylinders, joint axes")
    model_png(model, output / "model.png", view_pose)
    summary["files"]["model_html"] = "model.html"
    summary["files"]["model_png"] = "model.png"
    yield f"wrote {output / 'model.html'} and model.png"
    step("model view")
    for name, part in parts:
        for line in part(output):
            yield line
        summary["files"][name] = f"{name}/"
        step(name)
    _record_final_paths(output, shown_at)
    # Each workflow's own summary, so one file shows every headline result.
    import json

    summary["workflows"] = {
        str(p.relative_to(output).parent): json.loads(p.read_text())
        for p in sorted(output.glob("*/**/summary.json"))
    }
    summary.update(_headlines(output))
    summary["elapsed_s"] = round(time.perf_counter() - t0, 3)
    summary["files"]["index_html"] = "index.html"
    write_json(summary, output / "summary.json")
    yield f"wrote {output / 'summary.json'}"
    from carpus.plot.report import write_report

    write_report(output, output / "index.html", title="carpus demo", name=shown_as)


def _headlines(output: Path) -> dict[str, Any]:
    """The figures that no part's ``summary.json`` holds: the dataset comparison
    (``static_opt/compare_datasets/comparison.json``), or a status and the reason when the
    static-optimisation part did not write it (strict JSON, no NaN). The HD-EMG → torque
    agreement (R, RMSE) is in the HD-EMG part's own summary, ``workflows.hdemg.torque``."""
    import json

    comparison = output / "static_opt" / "compare_datasets" / "comparison.json"
    if comparison.is_file():
        return {"dataset_comparison": {"file": "static_opt/compare_datasets/comparison.json",
                                       **json.loads(comparison.read_text(encoding="utf-8"))}}
    return {"dataset_comparison": {"status": "not computed",
                                   "reason": "the static-optimisation part wrote no "
                                             "comparison.json"}}


def _record_final_paths(stage: Path, final: Path) -> None:
    """Rewrite, in the JSON files under ``stage``, the paths into ``stage`` that the parts
    recorded (an input an earlier part wrote, e.g. ``emg/params.json`` in the EMG
    prediction's summary) as paths into ``final``, where the set will be."""
    import json

    from carpus.io import atomic_write_bytes

    pairs = {(json.dumps(str(stage), ensure_ascii=ascii)[1:-1].encode("utf-8"),
              json.dumps(str(final), ensure_ascii=ascii)[1:-1].encode("utf-8"))
             for ascii in (True, False)}
    for path in sorted(stage.rglob("*.json")):
        raw = path.read_bytes()
        new = raw
        for old, replacement in pairs:
            new = new.replace(old, replacement)
        if new != raw:
            atomic_write_bytes(path, new)


def _workflow_parts():
    """(name, demo_part) of every workflow whose CLI module is installed."""
    parts = []
    for name in WORKFLOW_PARTS:
        try:
            module = __import__(f"carpus.cli.{name}", fromlist=["demo_part"])
        except ImportError:
            continue
        parts.append((name, module.demo_part))
    return parts
