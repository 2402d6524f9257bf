"""HD-EMG decomposition benchmark: the generator (30 s × 2 grids × 64 channels at 2048 Hz)
and the real recording of issue 19 (32.5 s × 64 channels, OTBioLab+ export).

Run: ``python benchmarks/bench_hdemg.py [--iterations 200] [--extension 16] [--oracle]
[--skip-generator] [--skip-real]``.
Goals: the generator's recording in ≤ 60 s (issue 8); the real file in ≤ 60 s with at
least 4 of OTB's 5 reference units at RoA ≥ 0.8 (issue 19). Prints wall and CPU time,
units found per CPU-second, the accuracy against the truth (the generator's, or OTB's
reference decomposition), the extra units with their SIL and PNR, and writes
``benchmarks/results/hdemg.json``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import ROOT, machine, skipped, write_json

from carpus.emg.hdemg import (
    DecompositionSettings,
    GeneratorSettings,
    decompose,
    detectable_units,
    generate,
    match_units,
    rate_of_agreement,
)

REAL = ROOT.parent / "shared" / "data" / "hdemg" / "openhdemg_otb_testfile.mat"


def real_file(settings: DecompositionSettings) -> dict:
    """Decompose the real recording with ``settings``; score against OTB's reference."""
    from carpus.emg.hdemg.otb_mat import read_otb_mat

    if not REAL.is_file():
        return skipped(f"{REAL} not found")
    exp = read_otb_mat(REAL)
    rec = exp.recording
    ref = exp.reference.units[rec.grids[0]]
    t0, c0 = time.perf_counter(), time.process_time()
    dec = decompose(rec, settings)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    roa = np.array([[rate_of_agreement(t, u.times, rec.sample_rate).roa for t in ref]
                    for u in dec.units]).reshape(dec.n_units, len(ref))
    best = roa.max(axis=0) if dec.n_units else np.zeros(len(ref))
    found = best >= 0.8
    extras = [{"n_discharges": u.n_discharges, "sil": u.sil, "pnr_db": u.pnr, "rate_hz": u.rate}
              for u, r in zip(dec.units, roa, strict=True) if r.max() < 0.8]
    print(f"real file: {rec.duration:.1f} s x {rec.n_channels} channels at "
          f"{rec.sample_rate:.0f} Hz; {dec.n_units} units in {dec.candidates[rec.grids[0]]} "
          f"candidates ({dec.stop_reason[rec.grids[0]]})")
    print(f"  wall {wall:.1f} s, CPU {cpu:.1f} s (goal <= 60 s), "
          f"{dec.n_units / cpu:.3f} units per CPU-second")
    print(f"  OTB reference units at RoA >= 0.8: {int(found.sum())}/{len(ref)} (goal >= 4), "
          f"best RoA per reference unit {np.round(best, 3).tolist()}, mean over the found "
          f"{best[found].mean() if found.any() else 0:.3f}")
    for e in extras:
        print(f"  extra: {e['n_discharges']} discharges, SIL {e['sil']:.3f}, "
              f"PNR {e['pnr_db']:.1f} dB, {e['rate_hz']:.1f} Hz")
    return {"file": REAL.name, "duration_s": rec.duration, "channels": rec.n_channels,
            "wall_s": wall, "cpu_s": cpu, "units": dec.n_units,
            "units_per_cpu_s": dec.n_units / cpu, "candidates": dec.candidates[rec.grids[0]],
            "stop_reason": dec.stop_reason[rec.grids[0]],
            "reference_best_roa": best.tolist(), "reference_found_at_0.8": int(found.sum()),
            "mean_roa_found": float(best[found].mean()) if found.any() else 0.0,
            "extras": extras}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--extension", type=int, default=16)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--units", type=int, default=60)
    ap.add_argument("--oracle", action="store_true")
    ap.add_argument("--skip-generator", action="store_true")
    ap.add_argument("--skip-real", action="store_true")
    args = ap.parse_args()
    np.seterr(all="raise", under="ignore")
    settings = DecompositionSettings(iterations=args.iterations, extension=args.extension)
    results: dict = {"machine": machine(baselines=()), "settings": {
        "iterations": settings.iterations, "extension": settings.extension,
        "patience": settings.patience, "sil_method": str(settings.sil_method),
        "restart": str(settings.restart), "accept": str(settings.accept)}}
    print(f"settings: extension R = {settings.extension}, <= {settings.iterations} candidates "
          f"per grid (stop after {settings.patience} without a new unit), batch "
          f"{settings.batch}, <= {settings.max_fixed_point} fixed-point steps, contrast "
          f"{settings.contrast}, SIL {settings.sil_method}, restart {settings.restart}")
    results["real"] = skipped("--skip-real") if args.skip_real else real_file(settings)
    if args.skip_generator:
        results["generator"] = skipped("--skip-generator")
    else:
        results["generator"] = generator(args, settings)
    write_json(results, ROOT / "benchmarks" / "results" / "hdemg.json")
    print("wrote benchmarks/results/hdemg.json")


def generator(args: argparse.Namespace, settings: DecompositionSettings) -> dict:
    """The generator's two-grid recording, scored against its truth."""
    syn = generate(GeneratorSettings(duration=args.duration, n_units=args.units, seed=0))
    rec = syn.recording
    t0, c0 = time.perf_counter(), time.process_time()
    dec = decompose(rec, settings)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"recording: {rec.duration:.0f} s x {rec.n_channels} channels ({len(rec.grids)} grids "
          f"of 64) at {rec.sample_rate:.0f} Hz, SNR 20 dB, {args.units} MUs per pool")
    out: dict = {"duration_s": rec.duration, "channels": rec.n_channels, "wall_s": wall,
                 "cpu_s": cpu, "units": dec.n_units, "units_per_cpu_s": dec.n_units / cpu,
                 "grids": {}}
    for g in dec.grids:
        truth = syn.discharges.units[g]
        m = match_units(truth, [u.times for u in dec.grid_units(g)], rec.sample_rate)
        roa = [a.roa for a, j in zip(m.agreements, m.true_index, strict=True) if j >= 0]
        rec_g = {"elapsed_s": dec.elapsed[g], "units": len(dec.grid_units(g)),
                 "matched": m.n_matched, "mean_roa": float(np.mean(roa)) if roa else 0.0,
                 "active": len(syn.active_units(g)), "candidates": dec.candidates[g]}
        line = (f"  {g}: {dec.elapsed[g]:.1f} s, {len(dec.grid_units(g))} MUs "
                f"({m.n_matched} matched, mean RoA {rec_g['mean_roa']:.3f}), "
                f"{len(syn.active_units(g))} active, {dec.candidates[g]} candidates")
        if args.oracle:
            o = detectable_units(syn, g, settings)
            det = {u.unit for u in o if u.detectable}
            strong = {u.unit for u in o if u.detectable and u.pnr >= 18}
            found = {int(j) for j in m.true_index if j >= 0}
            rec_g.update(detectable=len(det), found_detectable=len(found & det),
                         strong=len(strong), found_strong=len(found & strong))
            line += (f", {len(det)} detectable: found {len(found & det)} "
                     f"({100 * len(found & det) / max(len(det), 1):.0f} %), "
                     f"of the {len(strong)} with oracle PNR >= 18 dB {len(found & strong)} "
                     f"({100 * len(found & strong) / max(len(strong), 1):.0f} %)")
        out["grids"][g] = rec_g
        print(line)
    print(f"decomposition wall time {wall:.1f} s, CPU {cpu:.1f} s (goal <= 60 s); "
          f"{dec.n_units} MUs found, {dec.n_units / cpu:.3f} MUs per CPU-second")
    return out


if __name__ == "__main__":
    main()
