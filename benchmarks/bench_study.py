"""Static-optimisation study throughput: samples/s, locally and on a Dask LocalCluster.

A 10,000-sample Latin-hypercube study of the Monsabert 2018 wrist (palm-down, 70-deg
FE sine at 20 Hz = 21 frames per sample, JRF limits, proxsuite at 1e-8), varying
four PCSAs and the flexion passive stiffness, run through ``carpus.study.run_study``:

* locally with 1 worker (this process) and 2 worker processes,
* on a 2-worker ``dask.distributed.LocalCluster`` (1 thread per worker),

against a naive loop of single calls (one ``carpus.static_optimization`` per sample
with its own model variant), timed on ``--naive`` samples and reported per sample.
The batch size is the chunk size: every frame of every sample of a chunk is one
``QPBatch`` solved in one call (``chunk_size x 21`` QPs).

Run: ``python benchmarks/bench_study.py [--samples 10000] [--chunk 250] [--naive 300]
[-o FILE]``. Prints, and writes to ``benchmarks/results/study.json`` (strict JSON; a
configuration that cannot run, e.g. without ``dask.distributed``, is a ``skipped``
record). The naive baseline is like for like: the same samples (the study's first
``--naive`` draws), model variants, motion, gravity, JRF limits and solver tolerance,
one call per sample in this process; only the batching and the workers differ.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

from _timing import machine, skipped, write_json  # benchmarks/ is on sys.path when a script runs

RESULTS = Path(__file__).parent / "results" / "study.json"
FRAMES = 21  # 1 s at 20 Hz, both ends included


def definition(samples: int, chunk: int):
    from carpus.study.definition import parse_study

    return parse_study({
        "study": {"name": "bench", "workflow": "static-opt", "samples": samples, "seed": 1,
                  "chunk_size": chunk},
        "settings": {"rate": 20.0, "tolerance": 1e-8},
        "parameters": {
            "pcsa.ECU": {"dist": "uniform", "low": 6e-4, "high": 12e-4},
            "pcsa.FCU": {"dist": "uniform", "low": 5e-4, "high": 9.5e-4},
            "pcsa.ECRL": {"dist": "uniform", "low": 4e-4, "high": 8e-4},
            "pcsa.FCR": {"dist": "uniform", "low": 2.5e-4, "high": 5e-4},
            "passive.k_flexion": {"dist": "uniform", "low": 0.15, "high": 0.45},
        },
    })


def naive(d, n: int) -> float:
    """Seconds per sample of a loop of single static_optimization calls."""
    import carpus
    from carpus.models.variants import with_pcsa
    from carpus.optimization import (
        JointReactionLimits,
        ProxsuiteSolver,
        StaticOptimizationProblem,
        static_optimization,
    )
    from carpus.study.sampling import draw_samples

    x = draw_samples(d)[:n]
    base = carpus.load_model("monsabert2018")
    solver = ProxsuiteSolver(tolerance=1e-8)
    t = time.perf_counter()
    for ecu, fcu, ecrl, fcr, k in x:
        m = with_pcsa(base, {"ECU": ecu, "FCU": fcu, "ECRL": ecrl, "FCR": fcr})
        pm = list(m.passive_moments)
        pm[0] = dataclasses.replace(pm[0], positive=dataclasses.replace(pm[0].positive, k=k))
        m = dataclasses.replace(m, passive_moments=tuple(pm))
        static_optimization(StaticOptimizationProblem(
            model=m, motion=carpus.sine_motion(m, rate=20.0),
            gravity=carpus.gravity_vector(m, "palm-down"),
            jrf=JointReactionLimits.monsabert2018()), solver)
    return (time.perf_counter() - t) / n


def main(argv: list[str] | None = None) -> int:
    from carpus.errors import CarpusError
    from carpus.study.runner import run_study

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--chunk", type=int, default=250)
    ap.add_argument("--naive", type=int, default=300)
    ap.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    info = machine(baselines=("dask",))
    d = definition(args.samples, args.chunk)
    root = Path(tempfile.mkdtemp(prefix="carpus-bench-study-"))
    print(f"{args.samples} samples x 21 frames, chunk (batch) = {args.chunk} samples = "
          f"{args.chunk * 21} QPs per solve call, {os.cpu_count()} CPUs")
    per = naive(d, args.naive)
    print(f"naive loop of static_optimization calls ({args.naive} samples): "
          f"{1 / per:8.1f} samples/s  (10,000 samples: ~{1e4 * per:.0f} s)")
    runs: dict[str, Any] = {}
    try:
        for key, label, kw in (
                ("local_1_worker", "local, 1 worker (in process)", {"workers": 1}),
                ("local_2_processes", "local, 2 worker processes", {"workers": 2}),
                ("dask_local_2_workers", "Dask LocalCluster, 2 workers",
                 {"workers": 2, "dask_local": True})):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    t = time.perf_counter()
                    s = run_study(d, root / key, **kw)
                    wall = time.perf_counter() - t
            except (ImportError, CarpusError) as exc:  # e.g. no dask.distributed
                runs[key] = {"label": label, **skipped(f"{type(exc).__name__}: {exc}")}
                print(f"{label:32s} skipped: {exc}")
                continue
            runs[key] = {"label": label, "samples_per_s": s.samples_per_second,
                         "compute_s": s.elapsed, "wall_incl_startup_s": wall,
                         "ratio_vs_naive": s.samples_per_second * per}
            print(f"{label:32s} {s.samples_per_second:8.1f} samples/s  compute {s.elapsed:6.1f} s, "
                  f"wall incl. start-up {wall:6.1f} s, x{s.samples_per_second * per:5.1f} vs naive")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    info["load_average_end"] = list(os.getloadavg())
    write_json({
        "machine": info,
        "sizes": {"model": "monsabert2018", "samples": args.samples, "chunk": args.chunk,
                  "frames_per_sample": FRAMES, "qps_per_solve_call": args.chunk * FRAMES,
                  "naive_samples": args.naive, "parameters": {
                      p.path: [p.distribution.kind, p.distribution.low, p.distribution.high]
                      for p in d.parameters}, "rate_hz": 20.0,
                  "tolerance": 1e-8, "solver": "ProxsuiteSolver", "gravity": "palm-down",
                  "jrf": "monsabert2018"},
        "naive": {"label": "one carpus.static_optimization call per sample, in process",
                  "s_per_sample": per, "samples_per_s": 1 / per},
        "runs": runs,
    }, args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
