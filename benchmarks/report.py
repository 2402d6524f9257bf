"""Regenerate the README's speed rows from the stored benchmark results, or check them.

    python benchmarks/report.py            # rewrite the rows in README.md (atomically)
    python benchmarks/report.py --check    # exit 1 when a README row differs from the results

Each row is rendered from ``benchmarks/results/<name>.json`` (written by the benchmark of
that name); a row the results cannot fill says so instead of carrying a number. Rows of
benchmarks without a results file are left as they are.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
README = HERE.parent / "README.md"


def _x(v: float) -> str:
    return f"{v:.2g}×" if v < 1 else f"{v:.1f}×"


def forward_rows(d: dict[str, Any]) -> list[str]:
    """The three ``bench_forward.py`` rows."""
    classes = ("Schutte1993", "Thelen2003", "Millard2012")
    o = [d["opensim"][c] for c in classes]
    call = " / ".join(f"{r['dopri5']['call_s'] * 1e3:.0f}" for r in o)
    integ = " / ".join(f"{r['dopri5']['integrate_s'] * 1e3:.0f}" for r in o)
    x_call = " / ".join(f"{r['dopri5']['speedup_vs_opensim_call']:.1f}×" for r in o)
    x_int = " / ".join(f"{r['dopri5']['speedup_vs_opensim_integrate']:.0f}×" for r in o)
    osim = " / ".join(f"{r['opensim']['integrate_s']:.2f}" for r in o)
    worst = min(r["dopri5"]["speedup_vs_opensim_call"] for r in o)
    met = "met" if worst >= 100 else "not met"
    b = d["batch"]
    m = d["mujoco"]
    ratio = m["ratio_mujoco_python_loop_over_carpus_dp5"]
    commit = d["machine"]["commit"]
    return [
        f"| `bench_forward.py`: `wrist_hand_wrist6.osim`, 1 s, the same job at equal accuracy "
        f"(Schutte1993 / Thelen2003 / Millard2012 muscles; `benchmarks/results/forward.json`, "
        f"commit {commit}) | {call} ms per `simulate` call (integration {integ} ms) | "
        f"**{x_call}** OpenSim 4.6's Manager at accuracy 1e-8 ({osim} s); {x_int} counting the "
        f"integration only. The goal, 100×, is {met} |",
        f"| `bench_forward.py`: the same job, {b['members']:,} members ({b['threads']} threads) | "
        f"{b['simulated_s_per_wall_s']:.0f} simulated s per wall s | "
        f"{b['speedup_vs_opensim']:.0f}× {b['members']:,} OpenSim runs; "
        f"{b['speedup_vs_sequential_carpus']:.1f}× {b['members']:,} single carpus calls; the goal, "
        f"20,000 s/s, is {'met' if b['simulated_s_per_wall_s'] >= 20000 else 'not met'} |",
        f"| `bench_forward.py`: Monsabert wrist, rigid tendons, 1 s, vs MuJoCo's `mj_step` loop "
        f"(2 ms steps, MuJoCo muscle actuators, same geometry and inertia; curves and integrator "
        f"differ) | {m['carpus_dp5']['call_s'] * 1e3:.0f} ms (error-controlled DP5, rtol "
        f"{m['carpus_dp5']['rtol']:g}) | MuJoCo {m['mujoco_python_loop_s'] * 1e3:.1f} ms: "
        f"**{_x(ratio)}** (the goal, 2×, is {'met' if ratio >= 2 else 'not met'}) |",
    ]


def mujoco_rows(d: dict[str, Any]) -> list[str]:
    """The ``bench_mujoco.py`` row."""
    c = d["contenders"]
    r = d["ratios"]
    fast = c[d["fastest_mujoco_loop"]]
    return [
        f"| `bench_mujoco.py`: Monsabert wrist with one cylinder per muscle, "
        f"{d['sizes']['muscles']} tendons × {d['sizes']['poses']:,} poses, exported with "
        f"`write_mjcf`; MuJoCo {d['machine']['mujoco']} compiled once, outside the timing "
        f"(`benchmarks/results/mujoco.json`, commit {d['machine']['commit']}) | "
        f"{c['carpus']['M_muscle_pose_per_s']:.1f} M muscle·pose/s (2 numba threads; "
        f"{c['carpus_1thread']['M_muscle_pose_per_s']:.1f} M on 1) | "
        f"**{_x(r['carpus_vs_fastest_loop'])}** the fastest MuJoCo loop ({fast['label']}: "
        f"{fast['M_muscle_pose_per_s']:.1f} M/s); **{_x(r['carpus_vs_batch_2threads'])}** "
        f"MuJoCo's `mujoco.batch.Batch.forward` on 2 threads "
        f"({c['mujoco_batch_2threads']['M_muscle_pose_per_s']:.1f} M/s); "
        f"{_x(r['carpus_vs_old_baseline'])} the former baseline that compiled the MJCF and "
        f"densified `ten_J` per pose. Lengths and moment arms agree to "
        f"{d['agreement_worst_m']:.1e} m |",
    ]


def tremor_rows(d: dict[str, Any]) -> list[str]:
    """The ``bench_tremor.py`` row."""
    one, b = d["single_run"], d["batch"]
    return [
        f"| `bench_tremor.py`: Yao 2012 FES tremor on the forward-dynamics core, 5 s, paper "
        f"protocol, rtol = atol = 1e-6 (`benchmarks/results/tremor.json`, commit "
        f"{d['machine']['commit']}; 1-min load {d['machine']['load_average_start'][0]:.1f} on "
        f"{d['machine']['cpu_count']} cores) | {one['wall_s'] * 1e3:.0f} ms per run, "
        f"{one['real_time_factor']:.0f}× real time; {b['members']:,}-member batch "
        f"(parameters ±20 %, 100-Hz output) {b['wall_s']:.1f} s, "
        f"{b['simulated_s_per_s']:.0f} simulated s per s | "
        f"{_x(b['ratio_one_by_one_over_batch'])} the same members one call each. The dedicated "
        f"Yao integrator this replaced ran one 5-s run in 4–5 ms; the like-for-like OpenSim "
        f"comparison is `bench_forward.py` |",
    ]


RENDERERS: dict[str, Callable[[dict[str, Any]], list[str]]] = {
    "forward": forward_rows,
    "tremor": tremor_rows,
    "mujoco": mujoco_rows,
}


def rendered(results: Path = RESULTS) -> dict[str, list[str]]:
    """Benchmark name -> its README rows, for every results file present."""
    out = {}
    for name, render in RENDERERS.items():
        path = results / f"{name}.json"
        if path.is_file():
            out[name] = render(json.loads(path.read_text()))
    return out


def _prefix(name: str) -> str:
    return f"| `bench_{name}.py`"


def apply(text: str, rows: dict[str, list[str]]) -> str:
    """``text`` with each benchmark's rows replaced (in place of its first row)."""
    lines = text.split("\n")
    out: list[str] = []
    done: set[str] = set()
    for ln in lines:
        name = next((n for n in rows if ln.startswith(_prefix(n))), None)
        if name is None:
            out.append(ln)
        elif name not in done:
            out.extend(rows[name])
            done.add(name)
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare, do not write")
    parser.add_argument("--readme", type=Path, default=README)
    args = parser.parse_args(argv)
    text = args.readme.read_text(encoding="utf-8")
    new = apply(text, rendered())
    if args.check:
        if new != text:
            old = set(text.split("\n"))
            for ln in new.split("\n"):
                if ln not in old:
                    print(f"README differs from benchmarks/results: expected\n  {ln}")
            return 1
        print("README speed rows match benchmarks/results")
        return 0
    fd, tmp = tempfile.mkstemp(dir=args.readme.parent, prefix=".README.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(new)
    os.replace(tmp, args.readme)
    print(f"wrote {args.readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
