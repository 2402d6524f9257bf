"""Regenerate the README's speed rows from the stored benchmark results, or check them.

    python benchmarks/report.py            # rewrite the rows in README.md (atomically)
    python benchmarks/report.py --check    # exit 1 when a README row differs from the results
    python benchmarks/report.py --readme COPY.md   # rewrite the rows of another file

Each speed row is rendered from ``benchmarks/results/<name>.json`` (written by the benchmark of
that name); a row the results cannot fill says so instead of carrying a number. Rows of
benchmarks without a results file are left as they are. Each generated row names its
results file, the commit and the load average it was measured at; see ``PENDING`` for
rows not yet generated in the README.

The agreement table (carpus against OpenSim 4.6, MuJoCo and closed forms) is a block
between the markers ``<!-- report:agreement -->`` and ``<!-- /report:agreement -->``,
rendered from ``benchmarks/results/agreement.json`` (``benchmarks/bench_agreement.py``,
which measures each figure as its test does) by :func:`agreement_rows`. When the README
has no such block, writing inserts it, under its own heading, before ``## Speed``;
``--check`` then fails until it is written.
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
    so = [r["dopri5"]["states_only"] for r in o]
    call = " / ".join(f"{r['call_s'] * 1e3:.0f}" for r in so)
    full = " / ".join(f"{r['dopri5']['call_s'] * 1e3:.0f}" for r in o)
    x_call = " / ".join(f"{r['speedup_vs_opensim_call']:.1f}×" for r in so)
    x_full = " / ".join(f"{r['dopri5']['speedup_vs_opensim_call']:.0f}×" for r in o)
    osim = " / ".join(f"{r['opensim']['integrate_s']:.2f}" for r in o)
    worst = min(r["speedup_vs_opensim_call"] for r in so)
    met = "met" if worst >= 100 else "not met"
    b = d["batch"]
    m = d["mujoco"]
    si = m["carpus_semi_implicit"]
    ratio = m["ratio_mujoco_python_loop_over_carpus_semi_implicit_integration"]
    ratio_call = m["ratio_mujoco_python_loop_over_carpus_semi_implicit"]
    # a part kept from an earlier run (``--only``) names the commit that measured it
    commit = d["opensim"].get("measured_by_run", d["machine"])["commit"]
    return [
        (f"| `bench_forward.py`: `wrist_hand_wrist6.osim`, 1 s, the same job at equal accuracy "
         f"(Schutte1993 / Thelen2003 / Millard2012 muscles; `benchmarks/results/forward.json`, "
         f"commit {commit}) | {call} ms per `simulate` call, states on a 1-ms grid as OpenSim "
         f"records them (`derived=False`); {full} ms with forces and accelerations at every "
         f"output | **{x_call}** OpenSim 4.6's Manager at accuracy 1e-8 ({osim} s); {x_full} "
         f"with the derived outputs. The goal, 100×, is {met} |"),
        (f"| `bench_forward.py`: the same job, {b['members']:,} members ({b['threads']} threads), "
         f"states only | {b['simulated_s_per_wall_s']:.0f} simulated s per wall s | "
         f"{b['speedup_vs_opensim']:.0f}× {b['members']:,} OpenSim runs; "
         f"{b['speedup_vs_sequential_carpus']:.1f}× {b['members']:,} single carpus calls; the goal, "
         f"20,000 s/s, is {'met' if b['simulated_s_per_wall_s'] >= 20000 else 'not met'} |"),
        (f"| `bench_forward.py`: Monsabert wrist, rigid tendons, 1 s, vs MuJoCo's `mj_step` loop "
         f"(MuJoCo muscle actuators, same geometry and inertia, both semi-implicit Euler at 2 ms; "
         f"muscle curves differ) | {si['integrate_s'] * 1e3:.1f} ms integration "
         f"({si['rhs_us']:.1f} µs per right-hand side), {si['call_s'] * 1e3:.1f} ms per "
         f"`simulate` call; DP5 rtol {m['carpus_dp5']['rtol']:g}: "
         f"{m['carpus_dp5']['call_s'] * 1e3:.0f} ms | MuJoCo {m['mujoco_python_loop_s'] * 1e3:.1f} ms: "
         f"**{_x(ratio)}** integration, {_x(ratio_call)} call (the goal, 2×, is "
         f"{'met' if ratio >= 2 else 'not met'}) |"),
    ]


def mujoco_rows(d: dict[str, Any]) -> list[str]:
    """The ``bench_mujoco.py`` row."""
    c = d["contenders"]
    r = d["ratios"]
    fast = c[d["fastest_mujoco_loop"]]
    return [
        (f"| `bench_mujoco.py`: Monsabert wrist with one cylinder per muscle, "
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
         f"{d['agreement_worst_m']:.1e} m |"),
    ]


def tremor_rows(d: dict[str, Any]) -> list[str]:
    """The ``bench_tremor.py`` row."""
    one, b = d["single_run"], d["batch"]
    return [
        (f"| `bench_tremor.py`: Yao 2012 FES tremor on the forward-dynamics core, 5 s, paper "
         f"protocol, rtol = atol = 1e-6 (`benchmarks/results/tremor.json`, commit "
         f"{d['machine']['commit']}; 1-min load {d['machine']['load_average_start'][0]:.1f} on "
         f"{d['machine']['cpu_count']} cores) | {one['wall_s'] * 1e3:.0f} ms per run, "
         f"{one['real_time_factor']:.0f}× real time; {b['members']:,}-member batch "
         f"(parameters ±20 %, 100-Hz output) {b['wall_s']:.1f} s, "
         f"{b['simulated_s_per_s']:.0f} simulated s per s | "
         f"{_x(b['ratio_one_by_one_over_batch'])} the same members one call each. The dedicated "
         f"Yao integrator this replaced ran one 5-s run in 4–5 ms; the like-for-like OpenSim "
         f"comparison is `bench_forward.py` |"),
    ]


def _src(name: str, d: dict[str, Any]) -> str:
    """The results file, commit and 1-min load average (at the start and the end of the
    run) a row was measured at."""
    m = d["machine"]
    load = [v[0] for v in (m.get("load_average_start"), m.get("load_average_end"))
            if isinstance(v, list)]
    span = "–".join(f"{v:.1f}" for v in load)
    at = f", load {span} on {m['cpu_count']} cores" if load else ""
    return f"`benchmarks/results/{name}.json`, commit {m['commit']}{at}"


def _skip_row(name: str, what: str, d: dict[str, Any]) -> list[str]:
    """The row of a benchmark whose results say it could not run."""
    return [f"| `bench_{name}.py`: {what} ({_src(name, d)}) | not measured: {d['reason']} | — |"]


def geometry_rows(d: dict[str, Any]) -> list[str]:
    """The ``bench_geometry.py`` row."""
    z, r = d["sizes"], d["ratios"]
    same = "identical results" if d["agreement_worst_m"] == 0 else (
        f"results agree to {d['agreement_worst_m']:.1e} m")
    return [
        (f"| `bench_geometry.py`: length + moment arms, Monsabert wrist, {z['muscles']} muscles × "
         f"{z['poses']:,} poses ({_src('geometry', d)}) | "
         f"{d['carpus']['M_muscle_pose_per_s']:.2g} M muscle·pose/s | "
         f"{r['vectorised_vs_loop']:.0f}× a per-pose Python loop of the same code ({same}) |"),
    ]


def osim_wraps_rows(d: dict[str, Any]) -> list[str]:
    """The ``bench_osim_wraps.py`` row."""
    what = "`arm26.osim` (cylinders, ellipsoids, 3-wrap TRIlong)"
    if d.get("status") == "skipped":
        return _skip_row("osim_wraps", what, d)
    z, r, a = d["sizes"], d["ratios"], d["agreement_worst_m"]
    return [
        (f"| `bench_osim_wraps.py`: {what}, {z['muscles']} muscles × {z['poses']:,} poses "
         f"({_src('osim_wraps', d)}) | {d['carpus']['muscle_pose_per_s']:,.0f} muscle·pose/s | "
         f"**{r['carpus_vs_opensim']:.0f}×** OpenSim 4.6 ({d['opensim']['muscle_pose_per_s']:,.0f}/s); "
         f"{r['compiled_parallel_vs_python_reference']:.0f}× the plain-Python reference. Lengths "
         f"and moment arms agree with OpenSim to {a['vs_opensim']:.1e} m |"),
    ]


def static_opt_rows(d: dict[str, Any]) -> list[str]:
    """The two ``bench_static_opt.py`` rows: like for like against OpenSim, then with JRF."""
    rows = []
    w = d["wrist6_vs_opensim"]
    if w.get("status") == "skipped":
        rows.append(f"| `bench_static_opt.py`: `wrist_hand_wrist6.osim` against OpenSim's "
                    f"StaticOptimization ({_src('static_opt', d)}) | not measured: "
                    f"{w['reason']} | — |")
    else:
        o = w["opensim"][w["like_for_like"]]
        rows.append(
            f"| `bench_static_opt.py`: `wrist_hand_wrist6.osim`, the same problem on both sides "
            f"({w['muscles']} muscles, 1 s task, {w['frames']} frames, Σa², no JRF, forces = "
            f"a·F_max; OpenSim convergence {o['convergence_criterion']:g}, proxsuite "
            f"{w['carpus']['tolerance']:g}; {_src('static_opt', d)}) | "
            f"{w['carpus']['frames_per_s']:,.0f} frames/s | "
            f"**{o['ratio_opensim_over_carpus']:.0f}×** OpenSim 4.6's StaticOptimization "
            f"({o['frames_per_s']:,.0f} frames/s, `AnalyzeTool.run`); "
            f"{o['ratio_opensim_over_carpus_incl_load']:.0f}× counting carpus's model load. "
            f"Forces agree to {o['worst_force_diff_of_peak_5_95']:.1e} of peak over 5–95 % |")
    m, b = d["monsabert2018"], d["backends_100Hz_jrf"]
    hi, lo = m["10000Hz_jrf"], m["100Hz_jrf"]
    be = " / ".join(f"{b[k]['frames_per_s']:,.0f}"
                    for k in ("ProxsuiteSolver", "ClarabelSolver", "OsqpSolver"))
    rows.append(
        f"| `bench_static_opt.py`: Monsabert wrist (7 muscles), 1 s task at "
        f"{hi['rate_hz']:,} Hz with JRF limits | {hi['frames_per_s']:,.0f} frames/s "
        f"({m['10000Hz_no_jrf']['frames_per_s']:,.0f} without JRF) | no OpenSim counterpart "
        f"(OpenSim has no JRF constraint); at {lo['rate_hz']} Hz with JRF, proxsuite / "
        f"Clarabel / OSQP {be} frames/s |")
    return rows


def muscles_rows(d: dict[str, Any]) -> list[str]:
    """The ``bench_muscles.py`` row."""
    z, c = d["sizes"], d["carpus"]
    return [
        (f"| `bench_muscles.py`: elastic-tendon equilibrium, {z['curves']} curves, "
         f"{z['states']:,} states ({_src('muscles', d)}) | {c['M_states_per_s']:.2g} M states/s "
         f"({c['converged_fraction'] * 100:.0f} % converged to {z['force_tolerance_N']:g} N) | "
         f"**{d['ratios']['carpus_vs_brentq_loop']:.0f}×** a `scipy.optimize.brentq` loop on the "
         f"same residual; fibre lengths agree to {d['agreement_worst_l_opt']:.1e} l_opt |"),
    ]


def emg_rows(d: dict[str, Any]) -> list[str]:
    """The ``bench_emg.py`` row."""
    z, o, f, a = d["sizes"], d["open_loop"], d["fast"], d["annealing"]
    ok = "met" if o["frames_per_s"] >= o["goal_frames_per_s"] else "not met"
    fok = "met" if f["fit_s"] <= f["goal_s"] else "not met"
    return [
        (f"| `bench_emg.py`: open-loop EMG-driven estimation, {z['mtu']} MTU, elastic tendon "
         f"({_src('emg', d)}) | {o['frames_per_s']:,.0f} frames/s "
         f"({o['real_time_factor_at_100Hz']:,.0f}× real time at 100 Hz; the goal, "
         f"{o['goal_frames_per_s']:,}/s, is {ok}) | `fast` calibration {f['fit_s']:.1f} s "
         f"({len(z['calibration_trials'])} trials, {z['calibration_frames']:,} frames; the goal, "
         f"{f['goal_s']:g} s, is {fok}) vs annealing {a['fit_s']:.0f} s "
         f"({a['max_evaluations']:,} evaluations, objective "
         f"{d['ratios']['annealing_over_fast_objective']:.1f}× fast's) |"),
    ]


def study_rows(d: dict[str, Any]) -> list[str]:
    """The ``bench_study.py`` row."""
    z, r = d["sizes"], d["runs"]

    def rate(key: str) -> str:
        run = r[key]
        return "skipped" if run.get("status") == "skipped" else f"{run['samples_per_s']:,.0f}"

    two = r["local_2_processes"]
    head = ("not measured" if two.get("status") == "skipped"
            else f"{two['samples_per_s']:,.0f} samples/s")
    ratio = ("—" if two.get("status") == "skipped"
             else f"**{two['ratio_vs_naive']:.1f}×**")
    return [
        (f"| `bench_study.py`: {z['samples']:,}-sample static-optimisation study (Monsabert "
         f"wrist, {z['frames_per_sample']} frames each, JRF limits; {_src('study', d)}) | "
         f"{head} (2 processes; {rate('local_1_worker')} on 1, {rate('dask_local_2_workers')} "
         f"on a 2-worker Dask LocalCluster) | {ratio} a loop of single calls "
         f"({d['naive']['samples_per_s']:,.1f} samples/s) |"),
    ]


def osim_geometry_rows(d: dict[str, Any]) -> list[str]:
    """The ``bench_osim_geometry.py`` rows: wrist.osim and MoBL-ARMS against OpenSim."""
    rows = []
    for key, what in (("wrist", "`wrist.osim`"), ("mobl_arms", "MoBL-ARMS (`MOBL_ARMS_41.osim`)")):
        r = d["models"].get(key)
        if not isinstance(r, dict) or "ratio" not in r:
            continue
        extra = f", {r['tori']} tori" if r.get("tori") else ""
        rows.append(
            f"| `bench_osim_geometry.py`: {what}, {r['muscles']} muscles{extra} × "
            f"{r['poses']:,} poses ({_src('osim_geometry', d)}) | "
            f"{r['carpus_muscle_pose_per_s']:,.0f} muscle·pose/s | **{r['ratio']:.0f}×** OpenSim "
            f"4.6 ({r['opensim_muscle_pose_per_s']:,.0f}/s, from {r['opensim_poses']} poses); "
            f"lengths agree to {r['max_length_difference_m']:.1e} m (goal 300×: "
            f"{'met' if r['ratio'] >= 300 else 'not met'}) |")
    return rows


RENDERERS: dict[str, Callable[[dict[str, Any]], list[str]]] = {
    "forward": forward_rows,
    "tremor": tremor_rows,
    "mujoco": mujoco_rows,
    "geometry": geometry_rows,
    "osim_wraps": osim_wraps_rows,
    "static_opt": static_opt_rows,
    "muscles": muscles_rows,
    "emg": emg_rows,
    "study": study_rows,
    "osim_geometry": osim_geometry_rows,
}

PENDING: frozenset[str] = frozenset()
"""Benchmarks whose generated rows README.md may not carry yet (it is edited by hand in
one place, by the project's lead): ``--check`` skips such a benchmark, with a note, while
none of its README rows names its results file; once ``report.py`` has written them the
rows carry ``benchmarks/results/<name>.json`` and are checked like the others. Remove a
name once its rows are in the README."""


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


def pending(text: str, names: frozenset[str] = PENDING) -> set[str]:
    """The ``names`` none of whose rows in ``text`` names its results file yet."""
    lines = text.split("\n")
    return {n for n in names
            if not any(ln.startswith(_prefix(n)) and f"benchmarks/results/{n}.json" in ln
                       for ln in lines)}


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


AGREEMENT_BEGIN = "<!-- report:agreement -->"
AGREEMENT_END = "<!-- /report:agreement -->"
AGREEMENT_HEADING = "## Agreement with OpenSim, MuJoCo and closed forms"
_UNITS = {"m": " m", "deg": "°", "J": " J", "N m": " N m", "of peak": " of peak",
          "relative": " relative", "": ""}


def _e(v: float) -> str:
    if v == 0:
        return "0"
    return f"{v:.2g}" if 1e-3 <= abs(v) < 1e3 else f"{v:.1e}"


def _times(ratio: float) -> str:
    """A bound-to-figure ratio, two significant figures."""
    return f"{ratio:.1f}×" if ratio < 100 else f"{float(f'{ratio:.2g}'):,.0f}×"


def _bound(v: float) -> str:
    return f"{v:.2g}"


def agreement_rows(d: dict[str, Any]) -> list[str]:
    """The lines of the README's agreement block (between its markers): one sentence
    naming the results file, then the table "quantity | oracle | carpus vs oracle | test
    (bound)". A bound more than 10x the stored figure says how many times; a row that
    could not be measured says why instead of carrying a number."""
    commits = sorted({str(r.get("commit", d["machine"]["commit"])) for r in d["rows"]})
    at = f"commit{'s' if len(commits) > 1 else ''} {', '.join(commits)}"
    lines = [
        (f"Each figure is the worst difference over the test's own inputs, measured by "
         f"`python benchmarks/bench_agreement.py` the way the named test measures it "
         f"(`benchmarks/results/agreement.json`, {at}) and written here by "
         f"`python benchmarks/report.py`; `tests/test_agreement_table.py` checks that each "
         f"stored figure is within its test's bound, and the bound within 10× the figure "
         f"(where it is not, the last column says so)."),
        "",
        "| quantity | oracle | carpus vs oracle | test (bound) |",
        "|---|---|---|---|",
    ]
    for r in d["rows"]:
        unit = _UNITS[r["unit"]]
        meas = r["measured"]
        test = f"`{r['test'].split('::')[0]}` (≤ {_bound(r['bound'])}{unit})"
        if isinstance(meas, dict):
            verb = "not measured" if meas.get("status") == "skipped" else "failed"
            fig = f"{verb}: {meas.get('reason', '')}".replace("|", "/")
        else:
            fig = f"{_e(meas)}{unit}"
            if r.get("show_note") and r.get("note"):
                fig += f" ({r['note']})"
            # a figure below one ulp (0: the same doubles) counts as one ulp, as in
            # tests/test_agreement_table.py
            floor = max(meas, _ROUNDING.get(r["unit"], 0.0))
            ratio = r["bound"] / floor if floor > 0 else float("inf")
            if ratio > 10:
                loose = "∞" if ratio == float("inf") else _times(ratio)
                test = test[:-1] + f"; {loose} the figure)"
        lines.append(f"| {r['quantity']} | {r['oracle']} | {fig} | {test} |")
    return lines


#: The spacing of doubles where a unit's quantities live (lengths below 1 m: 2**-53 m).
_ROUNDING = {"m": 2.0**-53}


BLOCKS: dict[str, tuple[str, str, str, Callable[[dict[str, Any]], list[str]]]] = {
    "agreement": (AGREEMENT_BEGIN, AGREEMENT_END, AGREEMENT_HEADING, agreement_rows),
}
"""Results name -> (begin marker, end marker, heading, renderer) of a generated README block."""


def rendered_blocks(results: Path = RESULTS) -> dict[str, list[str]]:
    """Results name -> the lines of its README block, for every results file present."""
    out = {}
    for name, (_, _, _, render) in BLOCKS.items():
        path = results / f"{name}.json"
        if path.is_file():
            out[name] = render(json.loads(path.read_text()))
    return out


def block_of(text: str, name: str) -> list[str] | None:
    """The lines between ``name``'s markers in ``text``, or None without both markers."""
    begin, end = BLOCKS[name][:2]
    lines = text.split("\n")
    if begin not in lines or end not in lines or lines.index(end) < lines.index(begin):
        return None
    return lines[lines.index(begin) + 1:lines.index(end)]


def apply_blocks(text: str, blocks: dict[str, list[str]]) -> str:
    """``text`` with each block's lines replaced between its markers; a block without
    markers is inserted, under its heading, before the ``## Speed`` heading (at the end
    when there is none)."""
    for name, body in blocks.items():
        begin, end, heading = BLOCKS[name][:3]
        lines = text.split("\n")
        if block_of(text, name) is not None:
            i, j = lines.index(begin), lines.index(end)
            lines[i + 1:j] = body
        else:
            new = [heading, "", begin, *body, end, ""]
            at = lines.index("## Speed") if "## Speed" in lines else len(lines)
            lines[at:at] = new
        text = "\n".join(lines)
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare, do not write")
    parser.add_argument("--readme", type=Path, default=README)
    args = parser.parse_args(argv)
    text = args.readme.read_text(encoding="utf-8")
    rows = rendered()
    if args.check:
        for name in sorted(pending(text) & rows.keys()):
            print(f"not checked yet: the README's bench_{name}.py row is not generated "
                  f"(run python benchmarks/report.py to write it)")
            del rows[name]
    new = apply(text, rows)
    blocks = rendered_blocks()
    if args.check:
        for name in sorted(blocks):
            if block_of(text, name) is None:
                print(f"README has no {name} block ({BLOCKS[name][0]} ... {BLOCKS[name][1]}): "
                      f"run python benchmarks/report.py to write it")
                return 1
    new = apply_blocks(new, blocks)
    if args.check:
        if new != text:
            old = set(text.split("\n"))
            for ln in new.split("\n"):
                if ln not in old:
                    print(f"README differs from benchmarks/results: expected\n  {ln}")
            return 1
        print("README speed rows and agreement table match benchmarks/results")
        return 0
    fd, tmp = tempfile.mkstemp(dir=args.readme.parent, prefix=".README.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(new)
    os.replace(tmp, args.readme)
    print(f"wrote {args.readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
