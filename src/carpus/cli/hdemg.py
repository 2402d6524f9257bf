"""``carpus hdemg``: synthetic HD-EMG, motor-unit decomposition and scoring.

``register(app)`` adds the sub-app; ``demo_part(output)`` runs synth → decompose →
CST → EMG-driven torque for ``carpus demo``. User errors raise
:class:`carpus.errors.CarpusError`; library warnings are collected into the
output's ``decomposition.json`` and echoed on stderr.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from carpus.errors import CarpusError
from carpus.io.atomic import output_folder
from carpus.status import ProgressCallback

__all__ = ["register", "hdemg_app", "demo_part", "synth", "decompose_file", "score"]

hdemg_app = typer.Typer(no_args_is_help=True, add_completion=False,
                        pretty_exceptions_enable=False,
                        help="HD-EMG: synthetic grids, motor-unit decomposition, accuracy.")

#: Most MUAP figures written per grid (the best units by SIL).
MAX_MUAP_FIGURES = 6
#: The output sets, written as a whole (:func:`carpus.io.atomic.output_folder`): an
#: existing ``-o`` folder is replaced; other files in it are kept.
SYNTH_FILES = ("hdemg.npy", "hdemg.json", "truth_discharges.csv", "truth.json")
DECOMPOSE_FILES = ("discharges.csv", "discharges.json", "cst.sto", "quality.csv",
                   "decomposition.json", "openhdemg_*.json", "raster.png", "muap_*.png",
                   "score.csv")


def register(app: typer.Typer) -> None:
    """Add the ``hdemg`` sub-app to ``app``."""
    app.add_typer(hdemg_app, name="hdemg")


def synth(output: Path, *, snr: float = 20.0, duration: float = 30.0, n_units: int = 60,
          seed: int = 0, groups: tuple[str, ...] = ("CST_FLE", "CST_EXT"),
          max_memory: str | None = None) -> list[Path]:
    """Generate and write a synthetic recording: ``hdemg.npy`` + ``hdemg.json``,
    ``truth_discharges.csv``, ``truth.json``; returns the files written."""
    from carpus.emg.hdemg.generator import GeneratorSettings, generate

    from carpus.io.validate import check_memory

    if not (np.isfinite(duration) and duration * 2048 >= 2):
        raise CarpusError(f"--duration must be at least 2 samples (1/1024 s); got {duration}")
    if seed < 0:
        raise CarpusError(f"--seed must be a non-negative integer; got {seed}")
    # 2 grids x 64 channels at 2048 Hz, float64, about 4 copies while generating
    check_memory(8.0 * 4 * 128 * 2048 * duration, f"hdemg synth: {duration:g} s of 128 channels",
                 limit=max_memory, hint="lower --duration")
    settings = GeneratorSettings(duration=duration, snr_db=snr, n_units=n_units, seed=seed,
                                 groups=groups)
    syn = generate(settings)
    with output_folder(output, SYNTH_FILES) as stage:
        files = _write_synth(stage, syn, settings, snr, duration, n_units, seed, groups)
    return [output / f.name for f in files]


def _write_synth(output: Path, syn: Any, settings: Any, snr: float, duration: float,
                 n_units: int, seed: int, groups: Any) -> list[Path]:
    from carpus.emg.hdemg.formats import write_hdemg
    from carpus.emg.neural import write_discharges
    from carpus.io import write_json

    files = write_hdemg(syn.recording, output / "hdemg.npy")
    files.append(write_discharges(syn.discharges, output / "truth_discharges.csv"))
    files.append(write_json({
        "format": "carpus.hdemg.truth/1", "sample_rate_hz": settings.sample_rate,
        "snr_db": snr, "duration_s": duration, "n_units": n_units, "seed": seed,
        "noise_sd_V": dict(syn.noise_sd),
        "active_units": {g: list(syn.active_units(g)) for g in groups},
        "geometry": {g: geo.to_dict() for g, geo in syn.geometry.items()},
    }, output / "truth.json"))
    return files


def decompose_file(path: Path, output: Path, *, iterations: int = 200, extension: int = 16,
                   sil: float = 0.9, figures: bool = True,
                   progress: ProgressCallback | None = None,
                   max_memory: str | None = None, options: dict[str, Any] | None = None,
                   openhdemg: bool = False) -> tuple[Any, list[Path], list[str]]:
    """Decompose ``path`` and write the results into ``output``.

    Writes ``discharges.csv`` (group,unit,time_s), ``discharges.json``, ``cst.sto``
    (one column per grid, counts per sample), ``quality.csv`` (SIL, PNR, rate, CoV per
    unit), ``decomposition.json``, ``raster.png`` and ``muap_<grid>_<k>.png``.
    ``options`` are further :class:`~carpus.emg.hdemg.decompose.DecompositionSettings`
    fields (``sil_method``, ``accept``, ``pnr_threshold``, ``restart``, ``patience``,
    ``notch``, ``bad_channels``, ``seed``, ...). ``openhdemg`` also writes each grid as
    openhdemg's JSON emgfile, ``openhdemg_<grid>.json``.
    Returns (decomposition, files, warning messages).
    """
    from carpus.emg.hdemg.decompose import DecompositionSettings, decompose
    from carpus.emg.hdemg.formats import read_hdemg

    from carpus.io.validate import check_memory, memory_limit

    if max_memory is not None:
        memory_limit(max_memory)
    # options first: a bad value is refused before the recording is read
    opts = dict(options or {})
    unknown_opts = sorted(set(opts) - set(DecompositionSettings.__dataclass_fields__))
    if unknown_opts:
        raise CarpusError(f"unknown decomposition setting(s) {', '.join(unknown_opts)}")
    settings = DecompositionSettings(iterations=iterations, extension=extension,
                                     sil_threshold=sil, **opts)
    rec = read_hdemg(path)
    n, m = rec.data.shape[0], max(lay.n_channels for lay in rec.layouts)
    # per grid: the extended (m R, n) float32 signal, whitened, about 3 copies
    check_memory(12.0 * m * extension * n + 16.0 * rec.data.size,
                 f"hdemg decompose: {n} samples x {m} channels x R = {extension}",
                 limit=max_memory, hint="lower --extension or cut the recording")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dec = decompose(rec, settings, progress=progress)
    notes = [str(w.message) for w in caught]
    with output_folder(output, DECOMPOSE_FILES) as stage:
        files = _write_decomposition(stage, path, rec, dec, settings, notes, figures, openhdemg)
    return dec, [output / f.name for f in files], notes


def _write_decomposition(output: Path, path: Path, rec: Any, dec: Any, settings: Any,
                         notes: list[str], figures: bool, openhdemg: bool) -> list[Path]:
    import hashlib

    from carpus.emg.neural import write_discharges
    from carpus.io import save_figure, table_from_arrays, write_json, write_records_csv, write_table
    from carpus.plot.hdemg import MUAPDisplay, RasterDisplay

    files = [write_discharges(dec.discharges(), output / "discharges.csv")]
    per_grid: dict[str, int] = {}
    records = []
    for u in dec.units:
        k = per_grid.get(u.grid, 0)
        per_grid[u.grid] = k + 1
        records.append((u, k))
    files.append(write_json({"sample_rate_hz": dec.sample_rate, "units": [
        dict(u.summary(), unit=k, times_s=u.times.tolist()) for u, k in records]},
        output / "discharges.json"))
    cols = {g: dec.cst(g) for g in dec.grids}
    files.append(write_table(table_from_arrays(rec.time(), cols, name="cumulative_spike_trains",
                                               in_degrees=False), output / "cst.sto"))
    files.append(write_records_csv(
        output / "quality.csv",
        ["grid", "unit", "n_discharges", "sil", "pnr_db", "rate_hz", "cov_isi"],
        [(u.grid, k, u.n_discharges, u.sil, u.pnr, u.rate, u.cov) for u, k in records]))
    files.append(write_json({
        "input": str(path), "sample_rate_hz": dec.sample_rate, "n_samples": dec.n_samples,
        "discharges_sha256": hashlib.sha256(files[0].read_bytes()).hexdigest(),  # score checks it
        "grids": list(dec.grids), "n_units": {g: len(dec.grid_units(g)) for g in dec.grids},
        "excluded_channels": {g: list(v) for g, v in dec.excluded_channels.items()},
        "bad_channels": {g: [{"channel": c, "reason": r} for c, r in v.items()]
                         for g, v in dec.channel_flags.items()},
        "mains_hz": dict(dec.mains),
        "elapsed_s": dict(dec.elapsed), "candidates": dict(dec.candidates),
        "stop_reason": dict(dec.stop_reason),
        "settings": _settings_record(settings),
        "definitions": {"sil": _SIL_DEFINITION[str(settings.sil_method)],
                        "pnr_db": "Holobar 2014: 10 log10(mean s^2 at spikes / elsewhere)"},
        "warnings": notes,
    }, output / "decomposition.json"))
    if openhdemg:
        from carpus.emg.hdemg.openhdemg_json import write_openhdemg

        for g in dec.grids:
            safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in g)
            files.append(write_openhdemg(output / f"openhdemg_{safe}.json", rec, dec, grid=g))
    if figures:
        files.append(save_figure(RasterDisplay(dec).plot(), output / "raster.png"))
        for u, k in records:
            if k < MAX_MUAP_FIGURES:
                files.append(save_figure(MUAPDisplay(u, rec.layout(u.grid), dec.sample_rate)
                                         .plot(), output / f"muap_{u.grid}_{k}.png"))
    return files


_SIL_DEFINITION = {
    "squared": "Negro 2016 / openhdemg: 2-means on the peaks of s|s| over the whole source; "
               "(B - W)/max(B, W), squared distances, noise = the other peaks",
    "squared_all": "as 'squared', noise centroid over every non-spike sample (openhdemg < 0.2)",
    "abs": "carpus's earlier variant: (D_b - D_w)/max(D_w, D_b) on |s| peak amplitudes",
}


def _settings_record(settings: Any) -> dict[str, Any]:
    """JSON-ready copy of the decomposition settings (enums as strings)."""
    import dataclasses

    out: dict[str, Any] = {}
    for f in dataclasses.fields(settings):
        v = getattr(settings, f.name)
        out[f.name] = (list(v) if isinstance(v, tuple) else
                       v if v is None or isinstance(v, (bool, int, float)) else str(v))
    out["bandpass_hz"] = out.pop("bandpass")
    out["sil_threshold"] = settings.sil_threshold
    return out


def _truth_file(truth: Path) -> Path:
    if truth.is_dir():
        truth = truth / "truth_discharges.csv"
    if not truth.is_file():
        raise CarpusError(f"--truth {truth}: no such file (a discharge CSV or a synth folder)")
    return truth


def _read_truth(truth: Path) -> Any:
    """Discharges of the truth: a discharge CSV, a synth folder, an OTBioLab+ ``.mat``
    export (its reference decomposition), or a DEMUSE/MUedit ``.mat`` decomposition."""
    from carpus.emg.neural import read_discharges

    if truth.suffix.lower() == ".mat" and truth.is_file():
        from carpus.emg.hdemg.demuse import read_decomposition_mat
        from carpus.emg.hdemg.otb_mat import is_otb_mat, read_otb_mat

        if is_otb_mat(truth):
            return read_otb_mat(truth).reference
        return read_decomposition_mat(truth)           # DEMUSE or MUedit
    return read_discharges(_truth_file(truth))


def score(folder: Path, truth: Path) -> tuple[list[dict], Path]:
    """RoA, sensitivity and precision per decomposed unit; writes ``score.csv``.

    ``truth`` is a discharge CSV, a ``carpus hdemg synth`` folder or an OTBioLab+
    ``.mat`` export, whose reference decomposition (OTB's units) is then the truth:
    the reference is a subset of the active units, so unmatched units are extras.
    """
    import hashlib

    from carpus.emg.hdemg.accuracy import match_units
    from carpus.io.validate import DecompositionInfo, load_json, validated
    from carpus.emg.neural import read_discharges
    from carpus.io import write_records_csv

    info_path = folder / "decomposition.json"
    dis_path = folder / "discharges.csv"
    if not info_path.is_file() or not dis_path.is_file():
        raise CarpusError(f"{folder}: not a decomposition folder (need decomposition.json "
                          "and discharges.csv from `carpus hdemg decompose`)")
    info = validated(DecompositionInfo, load_json(info_path, "decomposition summary"), info_path)
    fs = info.sample_rate_hz
    if info.discharges_sha256 not in (None, hashlib.sha256(dis_path.read_bytes()).hexdigest()):
        raise CarpusError(f"{dis_path}: not the discharges.csv that {info_path} was written with "
                          "(its SHA-256 differs from discharges_sha256); rerun `carpus hdemg "
                          "decompose`, or restore the file")
    found = read_discharges(dis_path)
    true = _read_truth(truth)
    rows: list[dict] = []
    for g in found.groups:
        if g not in true.units:
            raise CarpusError(f"group {g!r} is not in the truth (groups: {', '.join(true.groups)})")
        m = match_units(true.units[g], found.units[g], fs)
        for k, (j, a) in enumerate(zip(m.true_index, m.agreements, strict=True)):
            rows.append({"grid": g, "unit": k, "true_unit": int(j),
                         "roa": a.roa if a and j >= 0 else 0.0,
                         "sensitivity": a.sensitivity if a and j >= 0 else 0.0,
                         "precision": a.precision if a and j >= 0 else 0.0,
                         "lag_ms": a.lag * 1e3 if a and j >= 0 else float("nan")})
    header = ["grid", "unit", "true_unit", "roa", "sensitivity", "precision", "lag_ms"]
    path = write_records_csv(folder / "score.csv", header,
                             [[r[h] for h in header] for r in rows])
    return rows, path


@hdemg_app.command("synth")
def synth_command(
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the recording.")],
    snr: Annotated[float, typer.Option("--snr", help="Signal-to-noise ratio per grid (dB).")] = 20.0,
    duration: Annotated[float, typer.Option("--duration", help="Duration (s).")] = 30.0,
    units: Annotated[int, typer.Option("--units", help="Motor units per pool.")] = 60,
    seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 0,
    max_memory: Annotated[str | None, typer.Option("--max-memory", help="Refuse runs estimated above this size, e.g. 4G (default: half the RAM).")] = None,
) -> None:
    """Write a synthetic two-grid (2 × 64 channels, 2048 Hz) recording with its truth."""
    files = synth(output, snr=snr, duration=duration, n_units=units, seed=seed,
                  max_memory=max_memory)
    typer.echo(f"wrote {len(files)} files to {output}")


@hdemg_app.command("decompose")
def decompose_command(
    file: Annotated[Path, typer.Argument(help="Recording: .otb+, an OTBioLab+ .mat export, or .npy/.csv/.mat with a .json sidecar.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Output folder.")],
    iterations: Annotated[int, typer.Option("--iterations", help="Candidate sources per grid.")] = 200,
    extension: Annotated[int, typer.Option("--extension", help="Extension factor R.")] = 16,
    sil: Annotated[float, typer.Option("--sil", help="Accept units with SIL >= this.")] = 0.9,
    sil_method: Annotated[str, typer.Option("--sil-method", help="squared (Negro 2016, openhdemg), squared_all, or abs (carpus's earlier variant).")] = "squared",
    accept: Annotated[str, typer.Option("--accept", help="Acceptance rule: sil, pnr, either, both.")] = "sil",
    pnr: Annotated[float, typer.Option("--pnr", help="Accept units with PNR >= this (dB) under --accept pnr/either/both.")] = 30.0,
    restart: Annotated[str, typer.Option("--restart", help="Start points: activity (ordered) or random (seeded).")] = "activity",
    patience: Annotated[int, typer.Option("--patience", help="Stop after this many candidates without a new unit (0: never).")] = 96,
    notch: Annotated[str, typer.Option("--notch", help="Mains notch: auto (detect 50/60 Hz), none, or a frequency in Hz.")] = "auto",
    bad_channels: Annotated[bool, typer.Option("--bad-channels/--keep-all-channels", help="Flag and exclude bad channels (amplitude, correlation with neighbours).")] = True,
    seed: Annotated[int, typer.Option("--seed", help="Random seed of the start points.")] = 0,
    openhdemg: Annotated[bool, typer.Option("--openhdemg", help="Also write each grid as openhdemg's JSON emgfile (openhdemg_<grid>.json).")] = False,
    max_memory: Annotated[str | None, typer.Option("--max-memory", help="Refuse runs estimated above this size, e.g. 4G (default: half the RAM).")] = None,
) -> None:
    """Decompose into motor units; write discharges, CSTs (.sto), quality table and figures."""
    from carpus.cli.progress import progress_reporter

    with progress_reporter("hdemg decompose", unit="candidates") as bar:
        dec, files, notes = decompose_file(
            file, output, iterations=iterations, extension=extension, sil=sil,
            progress=bar, max_memory=max_memory,
            options={"sil_method": sil_method, "accept": accept, "pnr_threshold": pnr,
                     "restart": restart, "patience": patience, "notch": notch,
                     "bad_channels": bad_channels, "seed": seed}, openhdemg=openhdemg)
    for n in notes:
        print(f"carpus: warning: {n}", file=sys.stderr)
    counts = ", ".join(f"{g}: {len(dec.grid_units(g))}" for g in dec.grids)
    typer.echo(f"{dec.n_units} motor units ({counts}); wrote {len(files)} files to {output}"
               + ("" if dec.n_units else " (no motor unit found: empty result)"))


@hdemg_app.command("score")
def score_command(
    folder: Annotated[Path, typer.Argument(help="Output folder of `carpus hdemg decompose`.")],
    truth: Annotated[Path, typer.Option("--truth", help="True discharges CSV, a synth folder, an OTBioLab+ .mat export (its reference decomposition) or a DEMUSE/MUedit .mat decomposition.")],
) -> None:
    """Rate of agreement (±0.5 ms after a lag search) of every unit with the truth."""
    from rich.console import Console
    from rich.table import Table as RichTable

    rows, path = score(folder, truth)
    table = RichTable("grid", "unit", "true unit", "RoA", "sensitivity", "precision", "lag (ms)",
                      title="rate of agreement per motor unit")
    for r in rows:
        table.add_row(r["grid"], str(r["unit"]), str(r["true_unit"]) if r["true_unit"] >= 0
                      else "-", f"{r['roa']:.3f}", f"{r['sensitivity']:.3f}",
                      f"{r['precision']:.3f}", f"{r['lag_ms']:.1f}")
    Console().print(table)
    matched = [r for r in rows if r["true_unit"] >= 0]
    mean = float(np.mean([r["roa"] for r in matched])) if matched else 0.0
    typer.echo(f"{len(matched)}/{len(rows)} units matched, mean RoA {mean:.3f}; wrote {path}")


def _torque(dec: Any, truth: Any, n_samples: int, fs: float,
            output: Path) -> tuple[list[Path], dict[str, Any]]:
    """EMG-driven torque from the decomposed and the true CSTs (isometric-to-sinusoid FE).

    Writes ``output / "torque.sto"`` (columns ``torque_decomposed``, ``torque_true``, N m,
    100 Hz) and returns (files, agreement): the Pearson R (1) and RMSE (N m) of the torque
    from the decomposed discharges against the torque from the true ones, as written
    (``repr`` floats: the file reads back to the same numbers). R is ``None`` with a
    ``status`` and a ``reason`` when a torque is constant (strict JSON, no NaN).
    """
    from carpus.emg.evaluation import pearson_r, rmse
    from carpus.emg.forward import Trial, forward
    from carpus.emg.mtu_kinematics import kinematics_from_model
    from carpus.emg.processing import envelope, resample
    from carpus.emg.subject import reference_lengths
    from carpus.emg.synthetic import ground_truth
    from carpus.io import table_from_arrays, write_table
    from carpus.models import load_model

    groups = ("CST_FLE", "CST_EXT")
    t_emg = np.arange(n_samples) / fs
    t = np.arange(int(np.floor(n_samples / fs * 100 - 1e-9))) / 100.0
    model = load_model("monsabert2018")
    theta = np.deg2rad(30.0) * np.sin(2 * np.pi * 0.25 * t)
    kin = kinematics_from_model(model, t, theta, reference_length=reference_lengths())
    cols: dict[str, np.ndarray] = {}
    for label, source in (("decomposed", dec), ("true", truth)):
        cst = np.stack([source.cst(g, fs, n_samples) for g in groups], axis=1)
        env = resample(t_emg, envelope(cst, fs), t)
        peak = env.max(axis=0)
        exc = np.clip(env / np.where(peak > 0, peak, 1.0), 0.0, 1.0)
        tr = Trial(name=label, time=t, groups=groups, excitation=exc, kinematics=kin)
        cols[f"torque_{label}"] = forward(ground_truth(), tr, stiffness=False).torque
    path = write_table(table_from_arrays(t, cols, name="hdemg_torque", in_degrees=False),
                       output / "torque.sto")
    r = pearson_r(cols["torque_decomposed"], cols["torque_true"])
    agreement: dict[str, Any] = {
        "file": "torque.sto",
        "compared": "torque from the decomposed discharges vs from the true discharges",
        "r": r if np.isfinite(r) else None,
        "rmse_nm": rmse(cols["torque_decomposed"], cols["torque_true"]),
    }
    if not np.isfinite(r):
        agreement.update(status="not computed", reason="a torque signal is constant")
    return [path], agreement


def demo_part(output: Path) -> Iterator[str]:
    """synth (8 s, 2 grids) → decompose → CST → EMG-driven torque into ``output / "hdemg"``.

    ``hdemg/summary.json`` holds the headline figures: units found and matched (RoA
    >= 0.9 counted by ``score``), and ``torque``, the agreement of the torque from the
    decomposed discharges with the torque from the true ones (:func:`_torque`), or a
    ``status`` and ``reason`` when a grid has no unit and no torque was computed.
    """
    from carpus.emg.neural import read_discharges
    from carpus.io import write_json

    root = Path(output) / "hdemg"
    data = root / "synthetic"
    duration = 8.0
    for p in synth(data, duration=duration, n_units=40):
        yield f"wrote {p}"
    dec, files, _ = decompose_file(data / "hdemg.npy", root / "decomposition", iterations=64)
    for p in files:
        yield f"wrote {p}"
    rows, path = score(root / "decomposition", data)
    matched = sum(r["true_unit"] >= 0 for r in rows)
    yield f"wrote {path} ({matched}/{len(rows)} units matched)"
    torque: dict[str, Any] = {
        "status": "not computed",
        "reason": "a grid has no decomposed unit, so no torque was computed (no torque.sto)"}
    if all(dec.grid_units(g) for g in ("CST_FLE", "CST_EXT")):
        truth = read_discharges(data / "truth_discharges.csv")
        written, torque = _torque(dec.discharges(), truth, dec.n_samples, dec.sample_rate, root)
        for p in written:
            yield f"wrote {p}"
    summary = {
        "recording": "synthetic/hdemg.npy", "duration_s": duration,
        "n_units": {g: len(dec.grid_units(g)) for g in dec.grids},
        "n_matched": matched, "score_file": "decomposition/score.csv",
        "torque": torque,
    }
    yield f"wrote {write_json(summary, root / 'summary.json')}"
