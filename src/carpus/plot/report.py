"""One HTML page per run: figures, their numbers, the papers' values beside carpus's.

:func:`write_report` reads any workflow's output folder (``carpus static-opt``,
``compare-datasets``, ``tremor``, ``simulate``, ``emg predict``, ``hdemg``, ``convert``
checks or the whole ``carpus demo`` folder) and writes a single self-contained HTML
file: per folder that holds results, its PNG figures embedded (base64), the numbers of
its ``summary.json`` (or ``comparison.json``/``decomposition.json``) as a table, the
settings it ran with, and, where the paper gives them, the paper's values beside
carpus's (:func:`paper_values`, from ``carpus/plot/data/paper_values.json``:
Monsabert 2018's geometry extremes and Figs. 6-7 peak forces, Yao 2012's Figs. 3-4
axis ranges and 5-Hz tremor, the EMG study's held-out R range). A model view
(``model.html``, :mod:`carpus.plot.viewer`) in the folder is linked, its ``model.png``
shown. Every file of the folder is linked from the page (relative links).

JSON files from older runs may hold bare ``NaN`` (not JSON); they are read with those
values as missing, and the page says so.
"""

from __future__ import annotations

import base64
import html
import json
import platform
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from carpus.errors import CarpusError

__all__ = [
    "Section",
    "detect_workflow",
    "paper_rows",
    "paper_values",
    "report_html",
    "report_sections",
    "versions",
    "write_report",
]

_SUMMARIES = ("summary.json", "comparison.json", "decomposition.json", "report.json")
_MAX_ROWS = 60


@cache
def paper_values() -> dict[str, Any]:
    """The papers' reference values with their sources (``plot/data/paper_values.json``)."""
    text = resources.files("carpus.plot").joinpath("data/paper_values.json").read_text("utf-8")
    return json.loads(text)


def versions() -> dict[str, str]:
    """Versions of carpus, Python and the numerical libraries installed now."""
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for name in ("carpus", "numpy", "scipy", "numba", "matplotlib", "plotly", "proxsuite",
                 "clarabel", "opensim", "mujoco"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            continue
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class Section:
    """One results folder of a report.

    Attributes
    ----------
    folder : path relative to the report's root ("." for the root).
    workflow : what wrote it (:func:`detect_workflow`).
    summary : the folder's summary JSON (empty when there is none).
    summary_file : its file name ("" when there is none).
    figures : PNG files (paths relative to the root).
    files : every file directly in the folder (relative to the root).
    paper : rows (quantity, paper, carpus, note) setting the paper beside carpus.
    notes : warnings about the folder (e.g. non-strict JSON).
    """

    folder: str
    workflow: str
    summary: Mapping[str, Any]
    summary_file: str
    figures: tuple[str, ...]
    files: tuple[str, ...]
    paper: tuple[tuple[str, str, str, str], ...] = ()
    notes: tuple[str, ...] = field(default=())


def _read_json(path: Path) -> tuple[Any, list[str]]:
    notes: list[str] = []

    def constant(token: str) -> None:
        notes.append(f"{path.name}: bare {token} (not JSON) read as missing")

    try:
        return json.loads(path.read_text(encoding="utf-8"), parse_constant=constant), notes
    except (OSError, ValueError) as exc:
        raise CarpusError(f"{path}: cannot read as JSON ({exc})") from None


def detect_workflow(folder: Path, summary: Mapping[str, Any]) -> str:
    """``demo``, ``static-opt``, ``compare-datasets``, ``tremor``, ``simulate``,
    ``emg-predict``, ``emg-subject``, ``hdemg``, ``osim-export``, ``study`` or ``files``."""
    names = {p.name for p in folder.iterdir()} if folder.is_dir() else set()
    if "workflows" in summary and "geometry_vs_paper" in summary:
        return "demo"
    if "comparison.json" in names:
        return "compare-datasets"
    if "tremor.sto" in names or ("paper" in summary and "settings" in summary
                                 and "flexion" in summary):
        return "tremor"
    if "states.sto" in names:
        return "simulate"
    if "jrf.sto" in names or "jrf_limits" in summary:
        return "static-opt"
    if "participant_average" in summary:
        return "emg-predict"
    if "subject.json" in names:
        return "emg-subject"
    if "decomposition.json" in names or "cst.sto" in names:
        return "hdemg"
    if any(n.endswith(".osim") for n in names):
        return "osim-export"
    if "report.json" in names:
        return "study"
    return "files"


def _fmt(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list) and len(v) <= 6 and all(not isinstance(x, (dict, list)) for x in v):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _flatten(d: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(d, Mapping):
        for k, v in d.items():
            yield from _flatten(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(d, list) and d and all(isinstance(x, Mapping) for x in d):
        for i, x in enumerate(d):
            label = x.get("trial", x.get("name", i)) if isinstance(x, Mapping) else i
            yield from _flatten(x, f"{prefix}[{label}]")
    elif isinstance(d, list) and len(d) > 6:
        yield prefix, f"list of {len(d)} values"
    else:
        yield prefix, d


def _posture(folder: str, summary: Mapping[str, Any]) -> str | None:
    for name in ("palm-down", "thumb-up"):
        if summary.get("posture") == name or name in folder.replace("_", "-").split("/"):
            return name
    return None


def paper_rows(workflow: str, folder: str, summary: Mapping[str, Any]
               ) -> tuple[tuple[str, str, str, str], ...]:
    """(quantity, paper, carpus, note) rows for a results folder, where the paper has values."""
    ref = paper_values()
    rows: list[tuple[str, str, str, str]] = []
    if "geometry_vs_paper" in summary:
        geo = ref["monsabert2018"]["geometry_mm"]
        for key, row in summary["geometry_vs_paper"].items():
            if key not in geo or not isinstance(row, Mapping):
                continue
            diff = row.get("difference_percent")
            rows.append((geo[key]["what"], f"{geo[key]['muscle']} {geo[key]['value']} mm",
                         f"{row.get('carpus_muscle')} {_fmt(row.get('carpus_mm'))} mm",
                         f"{diff:+.0f} %" if isinstance(diff, (int, float)) else ""))
    if workflow == "static-opt":
        posture = _posture(folder, summary)
        muscles = summary.get("muscles", {})
        for item in ref["monsabert2018"]["peak_forces_N"].get(posture or "", []):
            got = muscles.get(item["muscle"], {})
            peak = got.get("peak_force_N")
            when = got.get("peak_time_s")
            ours = "—" if peak is None else f"{_fmt(peak)} N (peak at {_fmt(when)} s)"
            ratio = f"{peak / item['value']:.2f}×" if isinstance(peak, (int, float)) else ""
            t = "" if item["time_s"] is None else f" ({item['time_s']} s)"
            rows.append((f"{posture}: {item['what']}", f"{item['value']} N{t}", ours, ratio))
    if workflow == "tremor":
        y = ref["yao2012"]
        lo, hi = y["fig3_angle_axis_deg"]
        alo, ahi = y["fig4_acceleration_axis_deg_s2"]
        for c in ("flexion", "deviation", "pro_sup"):
            s = summary.get(c)
            if not isinstance(s, Mapping):
                continue
            rng = s.get("range_deg")
            if isinstance(rng, list) and len(rng) == 2 and None not in rng:
                inside = lo <= rng[0] and rng[1] <= hi
                rows.append((f"{c} angle range (deg)", f"Fig. 3 axis {lo:g}…{hi:g}",
                             f"{rng[0]:.1f}…{rng[1]:.1f}", "within the axis" if inside
                             else "outside the axis"))
            f = s.get("dominant_frequency_hz")
            if isinstance(f, (int, float)):
                rows.append((f"{c} dominant frequency", f"{y['tremor_frequency_hz']:g} Hz",
                             f"{f:.2f} Hz", ""))
            acc = s.get("max_abs_acc_deg_s2")
            if isinstance(acc, (int, float)):
                rows.append((f"{c} peak |angular acceleration| (deg/s²)",
                             f"Fig. 4 axis {alo:g}…{ahi:g}", f"{acc:.0f}",
                             "within the axis" if acc <= max(abs(alo), abs(ahi)) else
                             f"{acc / max(abs(alo), abs(ahi)):.0f}× the axis"))
    if workflow == "emg-predict":
        lo, hi = ref["emg"]["r_range"]
        avg = summary.get("participant_average", {})
        r = avg.get("r_mean") if isinstance(avg, Mapping) else None
        rows.append(("participant mean R, held-out trials" if not avg.get("include_calibration")
                     else "participant mean R (calibration trials included)",
                     f"{lo}–{hi} (per participant)",
                     "null: " + str(avg.get("r_mean_status", "")) if r is None else f"{r:.4f}",
                     f"{avg.get('n_trials', 0)} trials"))
        for t in summary.get("trials", []):
            if isinstance(t, Mapping):
                r = t.get("r")
                rows.append((f"R, {t.get('trial')} ({t.get('role', 'trial')})", f"{lo}–{hi}",
                             f"{r:.4f}" if isinstance(r, (int, float)) else
                             f"excluded: {t.get('reason', t.get('r_status', ''))}", ""))
    return tuple(rows)


def report_sections(root: Path, *, name: str | None = None) -> list[Section]:
    """The results folders under ``root`` (itself included), in path order.

    ``name``: the name ``root`` goes by (default its own; a command writing its output
    set into a staging folder gives the final folder's name).
    """
    root = Path(root)
    shown = name if name is not None else root.resolve().name
    if not root.is_dir():
        raise CarpusError(f"{root}: no such folder")
    sections: list[Section] = []
    for folder in [root, *sorted(p for p in root.rglob("*") if p.is_dir())]:
        files = sorted(p for p in folder.iterdir() if p.is_file())
        if not files:
            continue
        summary: Mapping[str, Any] = {}
        summary_file = ""
        notes: list[str] = []
        for name in _SUMMARIES:
            if (folder / name).is_file():
                data, notes = _read_json(folder / name)
                if isinstance(data, Mapping):
                    summary, summary_file = data, name
                break
        else:
            stems = sorted(folder.glob("*summary.json"))
            if stems:
                data, notes = _read_json(stems[0])
                if isinstance(data, Mapping):
                    summary, summary_file = data, stems[0].name
        rel = "." if folder == root else folder.relative_to(root).as_posix()
        figures = tuple(p.relative_to(root).as_posix() for p in files if p.suffix.lower() == ".png")
        if not summary and not figures:
            continue
        workflow = detect_workflow(folder, summary)
        sections.append(Section(
            folder=rel, workflow=workflow, summary=summary, summary_file=summary_file,
            figures=figures, files=tuple(p.relative_to(root).as_posix() for p in files),
            paper=paper_rows(workflow, shown if rel == "." else f"{shown}/{rel}", summary),
            notes=tuple(notes)))
    if not sections:
        raise CarpusError(f"{root}: no results to report (no summary.json and no PNG figures)")
    return sections


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;max-width:1100px;
padding:1em 2em;color:#222}h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-top:.6em}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}td,th{border:1px solid #ddd;
padding:.2em .5em;text-align:left;vertical-align:top}th{background:#f4f4f4}
figure{display:inline-block;margin:.4em;max-width:100%}figure img{max-width:520px;width:100%;
border:1px solid #eee}figcaption{font-size:.8em;color:#555}.note{color:#a05000}
nav li{margin:.1em 0}code{background:#f6f6f6;padding:0 .2em}
"""


def _table(header: tuple[str, ...], rows: list[tuple[str, ...]] | tuple) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _anchor(folder: str) -> str:
    return "root" if folder == "." else "s-" + "".join(c if c.isalnum() else "-" for c in folder)


def _img(root: Path, rel: str, prefix: str) -> str:
    data = base64.b64encode((root / rel).read_bytes()).decode("ascii")
    name = html.escape(rel)
    return (f'<figure><a href="{html.escape(prefix + rel)}"><img alt="{name}" '
            f'src="data:image/png;base64,{data}"></a><figcaption>{name}</figcaption></figure>')


def report_html(root: Path, *, title: str | None = None, link_prefix: str = "",
                name: str | None = None) -> str:
    """The report page of the results folder ``root`` (see the module docstring).

    ``link_prefix`` is put before every file link (the path from the page to ``root``,
    with a trailing slash; "" for a page inside ``root``). ``name`` is the folder name
    shown (default ``root``'s own; a staging folder's final name).
    """
    root = Path(root)
    pre = link_prefix
    sections = report_sections(root, name=name)
    ref = paper_values()
    root_name = name if name is not None else root.name
    head = title or f"carpus report: {root_name}"
    parts = [(f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(head)}"
              f"</title><style>{_CSS}</style></head><body><h1>{html.escape(head)}</h1>")]
    views = sorted(root.rglob("model*.html"))
    if views:
        links = " · ".join(f'<a href="{html.escape(pre + v.relative_to(root).as_posix())}">'
                           f"{html.escape(v.relative_to(root).as_posix())}</a>" for v in views)
        parts.append(f"<p><b>Model view</b> (interactive, offline): {links}</p>")
    parts.append("<nav><b>Contents</b><ul>")
    for s in sections:
        shown_name = f"{root_name}/" if s.folder == "." else s.folder
        parts.append(f'<li><a href="#{_anchor(s.folder)}">{html.escape(shown_name)}</a> '
                     f"({html.escape(s.workflow)}, {len(s.figures)} figures)</li>")
    parts.append('<li><a href="#versions">settings and versions</a></li></ul></nav>')
    for s in sections:
        shown_name = f"{root_name}/ (this folder)" if s.folder == "." else s.folder
        parts.append(f'<h2 id="{_anchor(s.folder)}">{html.escape(shown_name)} '
                     f"<small>({html.escape(s.workflow)})</small></h2>")
        for n in s.notes:
            parts.append(f'<p class="note">{html.escape(n)}</p>')
        if s.paper:
            sources = {"static-opt": ref["monsabert2018"]["source"],
                       "tremor": ref["yao2012"]["source"], "emg-predict": ref["emg"]["source"],
                       "demo": ref["monsabert2018"]["source"]}
            parts.append("<h3>The paper beside carpus</h3>")
            parts.append(_table(("quantity", "paper", "carpus", ""), list(s.paper)))
            src = sources.get(s.workflow)
            if src:
                parts.append(f"<p><small>Source: {html.escape(src)}</small></p>")
        if s.figures:
            parts.append("<div>" + "".join(_img(root, f, pre) for f in s.figures) + "</div>")
        if s.summary:
            items = [(k, _fmt(v)) for k, v in _flatten({k: v for k, v in s.summary.items()
                                                        if k not in ("settings", "workflows")})]
            shown = items[:_MAX_ROWS]
            parts.append(f"<h3>Numbers ({html.escape(s.summary_file)})</h3>")
            parts.append(_table(("key", "value"), shown))
            if len(items) > _MAX_ROWS:
                rest = _table(("key", "value"), items[_MAX_ROWS:])
                parts.append(f"<details><summary>{len(items) - _MAX_ROWS} more</summary>"
                             f"{rest}</details>")
            if isinstance(s.summary.get("settings"), Mapping):
                parts.append("<h3>Settings</h3>")
                parts.append(_table(("setting", "value"),
                                    [(k, _fmt(v)) for k, v in _flatten(s.summary["settings"])]))
        links = " · ".join(f'<a href="{html.escape(pre + f)}">{html.escape(Path(f).name)}</a>'
                           for f in s.files)
        parts.append(f"<p><small>Files: {links}</small></p>")
    run = {k: str(v) for s in sections for k, v in s.summary.items()
           if k in ("carpus_version", "python") and s.folder == "."}
    parts.append('<h2 id="versions">Settings and versions</h2>')
    if run:
        parts.append("<p>Run with:</p>" + _table(("package", "version"), sorted(run.items())))
    parts.append("<p>Report written with:</p>" + _table(("package", "version"),
                                                        sorted(versions().items())))
    parts.append("</body></html>\n")
    return "".join(parts)


def write_report(root: Path, output: Path, *, title: str | None = None,
                 name: str | None = None) -> Path:
    """Write :func:`report_html` of ``root`` to ``output`` atomically; returns ``output``.

    File links are relative to the page's folder (the figures are embedded anyway).
    ``name``: the folder name shown (see :func:`report_html`).
    """
    import os

    from carpus.io import atomic_write_text

    output = Path(output)
    rel = os.path.relpath(Path(root).resolve(), output.resolve().parent).replace(os.sep, "/")
    prefix = "" if rel == "." else rel + "/"
    return atomic_write_text(output, report_html(Path(root), title=title, link_prefix=prefix,
                                                      name=name))
