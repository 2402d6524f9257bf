"""HD-EMG decomposition benchmark: 30 s × 2 grids × 64 channels at 2048 Hz.

Run: ``python benchmarks/bench_hdemg.py [--iterations 200] [--extension 16] [--oracle]``.
Goal (issue 8): the whole recording in ≤ 60 s on this 2-core machine. Prints the
wall time per grid, seconds per motor unit found, the extension factor and the
number of iterations, and the accuracy against the generator's truth (and, with
``--oracle``, against the detectable set).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from carpus.emg.hdemg import (
    DecompositionSettings,
    GeneratorSettings,
    decompose,
    detectable_units,
    generate,
    match_units,
)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--extension", type=int, default=16)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--units", type=int, default=60)
    ap.add_argument("--oracle", action="store_true")
    args = ap.parse_args()
    np.seterr(all="raise", under="ignore")
    syn = generate(GeneratorSettings(duration=args.duration, n_units=args.units, seed=0))
    rec = syn.recording
    settings = DecompositionSettings(iterations=args.iterations, extension=args.extension)
    t0 = time.perf_counter()
    dec = decompose(rec, settings)
    wall = time.perf_counter() - t0
    print(f"recording: {rec.duration:.0f} s x {rec.n_channels} channels ({len(rec.grids)} grids "
          f"of 64) at {rec.sample_rate:.0f} Hz, SNR 20 dB, {args.units} MUs per pool")
    print(f"settings: extension R = {settings.extension}, {settings.iterations} iterations "
          f"(candidate sources) per grid, batch {settings.batch}, <= {settings.max_fixed_point} "
          f"fixed-point steps, contrast {settings.contrast}")
    for g in dec.grids:
        truth = syn.discharges.units[g]
        m = match_units(truth, [u.times for u in dec.grid_units(g)], rec.sample_rate)
        roa = [a.roa for a, j in zip(m.agreements, m.true_index, strict=True) if j >= 0]
        line = (f"  {g}: {dec.elapsed[g]:.1f} s, {len(dec.grid_units(g))} MUs "
                f"({m.n_matched} matched, mean RoA {np.mean(roa) if roa else 0:.3f}), "
                f"{len(syn.active_units(g))} active")
        if args.oracle:
            o = detectable_units(syn, g, settings)
            det = {u.unit for u in o if u.detectable}
            strong = {u.unit for u in o if u.detectable and u.pnr >= 18}
            found = {int(j) for j in m.true_index if j >= 0}
            line += (f", {len(det)} detectable: found {len(found & det)} "
                     f"({100 * len(found & det) / max(len(det), 1):.0f} %), "
                     f"of the {len(strong)} with oracle PNR >= 18 dB {len(found & strong)} "
                     f"({100 * len(found & strong) / max(len(strong), 1):.0f} %)")
        print(line)
    print(f"decomposition wall time {wall:.1f} s (goal <= 60 s); {dec.n_units} MUs found, "
          f"{wall / max(dec.n_units, 1):.2f} s per MU")


if __name__ == "__main__":
    main()
