"""Speed of the Yao 2012 FES tremor on the forward-dynamics core: one run, and a batch.

Run ``python benchmarks/bench_tremor.py [--members N] [-o FILE]``. Prints, and writes
to ``benchmarks/results/tremor.json`` (strict JSON):

1. one 5-s run of the paper's protocol (1-kHz output, DP5 at rtol = atol = 1e-6, the
   CLI's settings), against real time;
2. an N-member batch (default 1,000; +-20 % on F_max, inertia, damping and
   tau_act/deact; 100-Hz output) in one ``simulate_yao2012`` call, against the same
   members run one call each in the same process (the baseline: the same model,
   protocol, tolerances and outputs; only the batching differs).

The like-for-like comparison with OpenSim (the same OpenSim wrist, muscles, tolerance
and duration in both) is ``bench_forward.py``; the tremor baseline used before compared
two different models and is withdrawn.

Departure: ``ltilde0_*`` (the neutral fibre lengths) are not randomised: they move the
path's constant term, so members with other values have other geometry, which one core
call does not share (they would run as separate calls).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _timing import best_of, machine, write_json  # benchmarks/ is on sys.path when a script runs

from carpus.activation import StimulationProtocol
from carpus.models.yao2012 import MUSCLES, Yao2012Parameters
from carpus.models.yao2012_tremor import simulate_yao2012

DURATION = 5.0
RESULTS = Path(__file__).parent / "results" / "tremor.json"
RANDOMISED = [f"Fmax_{m}" for m in MUSCLES] + ["J_FE", "J_RUD", "J_PS", "B_FE", "B_RUD", "B_PS",
                                                "tau_act", "tau_deact"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=1000)
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    p, prot = Yao2012Parameters(), StimulationProtocol.yao2012(duration=DURATION)
    info = machine(baselines=())
    sizes = {"duration_s": DURATION, "rtol": 1e-6, "atol": 1e-6, "output_hz_single": 1000,
             "output_hz_batch": 100}
    print(f"python {info['python']}, {info['cpu_count']} cores, {info['platform']}, "
          f"commit {info['commit']}")

    simulate_yao2012(p, prot, (0.0, DURATION))  # compile / load the kernels once
    single = best_of(lambda: simulate_yao2012(p, prot, (0.0, DURATION)), 10)
    print(f"single {DURATION:g} s run: {single * 1e3:.2f} ms wall, "
          f"{DURATION / single:,.0f}x real time")

    rng = np.random.default_rng(0)
    batch = [{k: getattr(p, k) * rng.uniform(0.8, 1.2) for k in RANDOMISED}
             for _ in range(args.members)]
    simulate_yao2012(p, prot, (0.0, DURATION), batch=batch[:4], output_step=0.01)
    t0 = time.perf_counter()
    tr = simulate_yao2012(p, prot, (0.0, DURATION), batch=batch, output_step=0.01,
                          on_failure="report")
    batch_s = time.perf_counter() - t0
    n_bad = int(np.sum(np.asarray(tr.status) != 0))
    n_seq = min(args.members, 100)
    t0 = time.perf_counter()
    for ov in batch[:n_seq]:
        simulate_yao2012(p, prot, (0.0, DURATION), batch=[ov], output_step=0.01,
                         on_failure="report")
    seq_s = (time.perf_counter() - t0) * args.members / n_seq
    print(f"batch of {args.members} x {DURATION:g} s: {batch_s:.2f} s wall "
          f"({args.members * DURATION / batch_s:,.0f} simulated s per s; {n_bad} diverged); "
          f"one call per member: {seq_s:.2f} s (from {n_seq} members); "
          f"batch / one-by-one speed ratio {seq_s / batch_s:.2f}x")
    write_json({"machine": info, "sizes": sizes, "single_run": {"wall_s": single,
                                                "real_time_factor": DURATION / single},
                "batch": {"members": args.members, "wall_s": batch_s, "diverged": n_bad,
                          "simulated_s_per_s": args.members * DURATION / batch_s,
                          "one_call_per_member_s": seq_s, "one_by_one_from": n_seq,
                          "ratio_one_by_one_over_batch": seq_s / batch_s,
                          "randomised": RANDOMISED}}, args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
