"""Elastic-tendon equilibrium for 1,000,000 (MTU length, velocity, activation) triples.

Prints states per second for :func:`carpus.muscles.equilibrium_elastic_tendon`
(compiled, bracketed safeguarded Newton over the whole array) beside a
per-element ``scipy.optimize.brentq`` loop on the same residual, run on a subset
and scaled, both measured in the same run. Curves: Thelen 2003; three wrist-like
muscles (CEINMS magnitudes: l_opt 5-8 cm, l_ts 22-26 cm).

Run: ``python benchmarks/bench_muscles.py [--states 1000000] [--loop-states 2000]
[--curves thelen|millard] [-o FILE]``; every figure is also written to
``benchmarks/results/muscles.json`` (strict JSON). The baseline is like for like: the
same residual (same curves, pennation, velocity handling) solved to machine precision
(``xtol=1e-15``, ``rtol=8.9e-16``) against carpus's force tolerance; the fibre lengths
of the two are compared on the loop's states and the largest difference recorded.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
from pathlib import Path

import numba
import numpy as np
from _timing import best_of, machine, write_json  # benchmarks/ is on sys.path when a script runs
from scipy.optimize import brentq

from carpus.muscles import (
    EquilibriumTendonSolver,
    MuscleTendonParameters,
    equilibrium_elastic_tendon,
    millard2012_curves,
    thelen2003_curves,
)

RESULTS = Path(__file__).parent / "results" / "muscles.json"


CURVES = {"thelen": ("Thelen 2003", thelen2003_curves), "millard": ("Millard 2012", millard2012_curves)}


def params(curves: str = "thelen") -> MuscleTendonParameters:
    return MuscleTendonParameters(
        max_isometric_force=np.array([300.0, 150.0, 80.0]),
        optimal_fiber_length=np.array([0.06, 0.08, 0.05]),
        tendon_slack_length=np.array([0.24, 0.22, 0.26]),
        pennation_angle=np.array([0.05, 0.15, 0.3]),
        curves=(CURVES[curves][1](),) * 3)


def brentq_loop(p: MuscleTendonParameters, lmt, vmt, act) -> np.ndarray:
    """The same equilibrium, one element at a time, with scipy's Brent and numpy curves."""
    out = np.empty(lmt.shape)
    for r in range(lmt.shape[0]):
        for m in range(lmt.shape[1]):
            cs = p.curves[m]
            f, lopt, lts = (p.max_isometric_force[m], p.optimal_fiber_length[m],
                            p.tendon_slack_length[m])
            h = p.fiber_height[m]
            vmax = p.max_contraction_velocity[m]
            ll, v, a = lmt[r, m], vmt[r, m], act[r, m]
            lm_r = math.hypot(ll - lts, h)
            vt = max(-1.0, min(1.0, v * (ll - lts) / lm_r / (lopt * vmax)))
            fv = float(cs.force_velocity.value(vt))

            def g(lm, ll=ll, a=a, fv=fv, cs=cs, f=f, lopt=lopt, lts=lts, h=h):
                along = math.sqrt(lm * lm - h * h)
                ft = float(cs.tendon_force_strain.value((ll - along - lts) / lts))
                fm = (a * float(cs.active_force_length.value(lm / lopt)) * fv
                      + float(cs.passive_force_length.value(lm / lopt)))
                return f * (ft - fm * along / lm)

            lo = max(0.2 * lopt, h * (1 + 1e-9))
            hi = min(2.0 * lopt, math.hypot(ll, h))
            out[r, m] = brentq(g, lo, hi, xtol=1e-15, rtol=8.9e-16, maxiter=200)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=1_000_000)
    parser.add_argument("--loop-states", type=int, default=2_000)
    parser.add_argument("--curves", choices=sorted(CURVES), default="thelen")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    info = machine(baselines=())
    p = params(args.curves)
    n_mus = p.n_muscles
    rows = args.states // n_mus  # states rounded down to a multiple of n_mus
    rng = np.random.default_rng(0)
    stretch = rng.uniform(0.8, 1.3, (rows, n_mus))
    lmt = p.tendon_slack_length + stretch * p.optimal_fiber_length * np.cos(p.pennation_angle)
    vmt = rng.uniform(-0.3, 0.3, (rows, n_mus))
    act = rng.uniform(0.0, 1.0, (rows, n_mus))
    n_states = rows * n_mus
    solver = EquilibriumTendonSolver()

    equilibrium_elastic_tendon(p, lmt[:10], vmt[:10], act[:10], solver=solver)  # compile
    st = equilibrium_elastic_tendon(p, lmt, vmt, act, solver=solver)
    t_vec = best_of(lambda: equilibrium_elastic_tendon(p, lmt, vmt, act, solver=solver), args.repeats)

    sub = max(1, args.loop_states // n_mus)
    t_loop_sub = best_of(lambda: brentq_loop(p, lmt[:sub], vmt[:sub], act[:sub]), 1)
    t_loop = t_loop_sub * rows / sub
    ref = brentq_loop(p, lmt[:sub], vmt[:sub], act[:sub])
    agree = np.max(np.abs(ref - st.fiber_length[:sub]) / p.optimal_fiber_length)

    print(f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cores "
          f"(numba threads {numba.get_num_threads()}), Python {platform.python_version()}, "
          f"numpy {np.__version__}, numba {numba.__version__}")
    print(f"problem: {CURVES[args.curves][0]} curves, {n_mus} muscles x {rows} rows = {n_states} states, "
          f"velocity 'rigid', force tolerance {solver.force_tolerance} N")
    print(f"converged {st.converged.mean() * 100:.2f} %, max |residual| "
          f"{np.abs(st.residual[st.converged]).max():.1e} N, mean iterations "
          f"{st.iterations.mean():.1f}")
    print(f"carpus vectorised : {t_vec * 1e3:9.1f} ms -> {n_states / t_vec / 1e6:7.2f} M states/s")
    print(f"brentq loop ({sub * n_mus} states, scaled): {t_loop:9.1f} s  -> "
          f"{n_states / t_loop / 1e6:7.4f} M states/s")
    print(f"ratio carpus / brentq loop: {t_loop / t_vec:.0f}x; fibre lengths agree to "
          f"{agree:.1e} l_opt")
    info["load_average_end"] = list(os.getloadavg())
    conv = st.converged
    write_json({
        "machine": info,
        "sizes": {"curves": CURVES[args.curves][0], "muscles": n_mus, "rows": rows,
                  "states": n_states, "loop_states": sub * n_mus, "repeats": args.repeats,
                  "force_tolerance_N": solver.force_tolerance, "velocity": "rigid",
                  "stretch_range": [0.8, 1.3], "velocity_range_m_per_s": [-0.3, 0.3]},
        "carpus": {"wall_s": t_vec, "M_states_per_s": n_states / t_vec / 1e6,
                   "converged_fraction": float(conv.mean()),
                   "max_abs_residual_N": float(np.abs(st.residual[conv]).max()),
                   "mean_iterations": float(st.iterations.mean()),
                   "numba_threads": numba.get_num_threads()},
        "baseline": {"label": "per-element scipy.optimize.brentq loop on the same residual",
                     "wall_s_scaled": t_loop, "wall_s_measured": t_loop_sub,
                     "M_states_per_s": n_states / t_loop / 1e6},
        "ratios": {"carpus_vs_brentq_loop": t_loop / t_vec},
        "agreement_worst_l_opt": float(agree),
    }, args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
