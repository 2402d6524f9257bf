"""``carpus study run|status|report``: sensitivity and population studies.

``run`` executes (or resumes) a TOML study into a folder, locally on a process pool
(``--workers N``) or on Dask (``--scheduler tcp://host:port`` or ``--dask-local``),
with its progress on stderr (:mod:`carpus.cli.progress`: a bar on a terminal, plain
lines in a log) and the backend and, on Dask, the dashboard link on stdout; ``status`` prints the
progress of a folder; ``report`` writes ``report/report.json``, ``histograms.png``
and one ``tornado_<output>.png`` per output.

Every user error is one line (exit code 2, through :func:`carpus.cli.main.main`):
the definition is validated and the run's memory estimated (``--max-memory``,
default half the RAM) before any file or folder is created; a folder used by
another run, or a study folder with a corrupt chunk or a garbled manifest, is named
with what to do. Repairs made on resume (a stale lock, a corrupt chunk) are one
``carpus: warning:`` line each on stderr.
"""

from __future__ import annotations

import math
import os
import re
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

__all__ = [
    "REPORT_FILES",
    "register",
    "report_command",
    "run_command",
    "status_command",
    "study_app",
    "write_report",
]

def _warn(message: str) -> None:
    print(f"carpus: warning: {message}", file=sys.stderr)

study_app = typer.Typer(no_args_is_help=True, pretty_exceptions_enable=False,
                        help="Sensitivity and population studies (TOML definition, Parquet results).")


def _console() -> Any:
    from rich.console import Console

    return Console(soft_wrap=True)


@study_app.command("run")
def run_command(
    definition: Annotated[Path, typer.Argument(help="Study definition (.toml).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Study folder (created; resumed if it holds this study).")],
    workers: Annotated[int | None, typer.Option("--workers", help="Local processes or --dask-local workers (default: CPUs; 1 = this process).")] = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786.")] = None,
    dask_local: Annotated[bool, typer.Option("--dask-local", help="Run on a Dask LocalCluster started for this run.")] = False,
    timeout: Annotated[float, typer.Option("--timeout", help="Seconds to wait for the Dask scheduler.")] = 10.0,
    max_memory: Annotated[str | None, typer.Option("--max-memory", help="Refuse a run whose estimated memory exceeds this (e.g. 8G; default: half the RAM).")] = None,
) -> None:
    """Run or resume a study; every finished chunk is written at once."""
    from carpus.cli.progress import progress_reporter
    from carpus.errors import CarpusError
    from carpus.study.definition import read_study_text
    from carpus.study.runner import check_resources, run_study

    if not (math.isfinite(timeout) and timeout > 0):
        raise CarpusError(f"--timeout must be a positive number of seconds; got {timeout!r}")
    if workers is not None and workers < 1:
        raise CarpusError(f"--workers must be an integer >= 1; got {workers}")
    from carpus.io.validate import memory_limit

    memory_limit(max_memory)  # a bad size is an error before anything runs
    limit = max_memory
    study, text = read_study_text(definition)
    n_local = (workers or os.cpu_count() or 1) if scheduler is None else 1
    check_resources(study, n_local, limit, output)  # before the progress bar and any file
    console = _console()
    # the bar (a terminal) or plain lines every 5 s / 10 % (a log) go to stderr
    with progress_reporter(study.name, unit="chunks") as bar:

        def started(backend: str, dashboard: str | None) -> None:
            console.print(f"backend: {backend}")  # stdout, as the run's summary line
            if dashboard:
                console.print(f"Dask dashboard: {dashboard}")

        summary = run_study(study, output, workers=workers, scheduler=scheduler,
                            dask_local=dask_local, timeout=timeout, progress=bar,
                            on_start=started, source_text=text, max_memory=limit,
                            on_warning=_warn)
    if summary.chunks_computed == 0:
        console.print(f"{output}: study already complete ({summary.chunks_total} chunks); nothing to do")
    else:
        console.print(f"{output}: {summary.chunks_computed} chunks ({summary.samples_computed} samples) in "
                      f"{summary.elapsed:.2f} s, {summary.samples_per_second:.1f} samples/s; "
                      f"{summary.chunks_skipped} chunks were already done")


@study_app.command("status")
def status_command(
    folder: Annotated[Path, typer.Argument(help="Study folder.")],
) -> None:
    """Progress of a study folder."""
    from carpus.study.store import StudyStore

    s = StudyStore.open(folder).status()
    state = "complete" if s["complete"] else "incomplete (run again to resume)"
    if s["running"] is not None:
        r = s["running"]
        state = f"running (PID {r['pid']} on {r['host']}, started {r['started']})"
    _console().print(
        f"{s['name']} ({s['workflow']}, fingerprint {s['fingerprint'][:12]}): {state}\n"
        f"chunks {s['chunks_done']}/{s['chunks']}, samples {s['samples_done']}/{s['samples']}, "
        f"flagged (status != 0) {s['samples_flagged']}")


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


#: The files of a study report (:func:`carpus.io.atomic.output_folder` replaces
#: ``report/`` whole; these are the previous report's).
REPORT_FILES = ("report.json", "histograms.png", "tornado_*.png")


def write_report(folder: Path) -> list[Path]:
    """Analyse a study folder into ``folder/report``; returns the files written.

    The set is atomic (:func:`carpus.io.atomic.output_folder`): the files are written
    into a staging folder ``folder/.report.carpus-new-<pid>-<hex>.tmp``, which then
    replaces ``report/``, so a reader never sees files of two reports; staging folders
    left by a killed report are removed first (and the older
    ``.report-staging-<hex>`` ones).
    """
    import shutil

    from carpus.io import save_figure, write_json
    from carpus.io.atomic import output_folder
    from carpus.plot.study import StudyDisplay
    from carpus.study.analysis import analyse
    from carpus.study.store import StudyStore

    report = analyse(StudyStore.open(folder))
    for stale in folder.glob(".report-*"):
        if re.fullmatch(r"\.report-(staging|old)-[0-9a-f]{12}", stale.name):
            shutil.rmtree(stale, ignore_errors=True)
    final = folder / "report"
    with output_folder(final, REPORT_FILES) as stage:
        display = StudyDisplay(report)
        names = [write_json(report.to_json(), stage / "report.json").name,
                 save_figure(display.plot_histograms(), stage / "histograms.png").name]
        for name in report.outputs:
            names.append(save_figure(display.plot_tornado(name),
                                     stage / f"tornado_{_safe(name)}.png").name)
    return [final / n for n in names]


@study_app.command("report")
def report_command(
    folder: Annotated[Path, typer.Argument(help="Study folder.")],
) -> None:
    """Quantiles, sensitivity indices, histograms and tornado plots of a study."""
    from rich.table import Table

    from carpus.study.analysis import analyse
    from carpus.study.store import StudyStore

    store = StudyStore.open(folder)
    store.check()
    paths = write_report(folder)
    report = analyse(store)
    console = _console()
    table = Table("output", "q5", "median", "q95", "most influential", title=f"{report.name} "
                  f"({report.n_samples} samples, {report.sensitivity_method})")
    for o in report.outputs:
        st = report.statistics[o]
        s = report.sensitivity[o]
        key = "total" if "total" in s else "prcc"
        vals = [abs(v) if not math.isnan(v) else -1.0 for v in s[key]]
        k = max(range(len(vals)), key=vals.__getitem__)
        ci = report.confidence.get(o, {}).get(key)
        interval = f" [{ci[k][0]:.2f}, {ci[k][1]:.2f}]" if ci is not None else ""
        table.add_row(o, f"{st['q5']:.4g}", f"{st['q50']:.4g}", f"{st['q95']:.4g}",
                      f"{report.parameters[k]} ({key} {s[key][k]:.2f}{interval})")
    console.print(table)
    for w in report.warnings:
        print(f"carpus: warning: {w}", file=sys.stderr)
    if not report.complete:
        console.print("the study is incomplete: the report covers the completed chunks only")
    for p in paths:
        console.print(f"wrote {p}")


def register(app: typer.Typer) -> None:
    """Add the ``study`` sub-app (run, status, report) to ``app``."""
    app.add_typer(study_app, name="study")
