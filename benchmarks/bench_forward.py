"""carpus's forward-dynamics core (:func:`carpus.simulate`) against OpenSim 4.6 and MuJoCo.

Run ``python benchmarks/bench_forward.py [--quick]``. Like for like, in one run:

1. **OpenSim** (``wrist_hand_wrist6.osim`` from ``../shared/data/opensim/``; skipped with
   the reason when it or ``opensim`` is missing). The reference job of
   ``tests/dynamics/opensim_forward.py``: constant excitation 0.2 on ECRB and FCU, 0.01
   on the other four muscles, from rest at q = 0, activations equal to the excitations,
   fibres equilibrated, 1 s. For the file's Schutte1993 muscles and the Thelen2003 and
   Millard2012 variants that ``write_muscle_variant`` writes (carpus reads the very same
   file with ``carpus.load_model(path)``):

   * OpenSim's ``Manager.integrate`` wall time at accuracy 1e-8 (RungeKuttaMerson; the
     harness times the integrate call alone, setup is reported apart), best of the
     repeats; OpenSim's own error: max |q(1e-8) - q(1e-10)| over the 1-ms grid (deg,
     flexion and deviation).
   * carpus's ``simulate`` wall time (the whole call, and the integration alone,
     ``SimulationResult.wall_time``) with ``ExplicitSettings(rtol=1e-8, atol=...)`` (DP5) and
     ``ImplicitSettings(rtol=1e-8, atol=...)`` (Radau IIA 5), where ``atol`` is the
     loosest of 1e-6 ... 1e-12 that keeps carpus's error against its own tight
     reference (DP5 at rtol 1e-12, atol 1e-14) no larger than OpenSim's own error at
     1e-8: equal accuracy. When rtol 1e-8 is not enough at any atol, rtol 1e-9 and then
     1e-10 (atol 1e-12) are tried, and the row says so. Both errors are printed, and the carpus - OpenSim(1e-10)
     difference for information (it is the models' agreement, not an integration error).
     Warm runs (numba compiled and cached first; the first call is reported apart).

2. **Batch**: N members (1,000; 100 with ``--quick``) of the Schutte1993 job, member k
   with ECRB = x and FCU = 0.4 - x, x spread over 0.15 ... 0.25, one ``simulate`` call with
   ``threads=2``; simulated seconds per wall second, against N x OpenSim's single run
   (measured above) and against N sequential single carpus calls (a subset of 20
   measured, extrapolated); 1-ms output as in part 1, and again with 10-ms output.
   (Near x = 0.29, DP5's stiffness test stops a member with status 4, so the spread
   stays within 0.15 ... 0.25; failed members are counted in the results.)

3. **MuJoCo**: ``monsabert2018`` with one cylinder per path piece
   (``with_cylinders(..., "_flex")``, as ``bench_mujoco.py``), written by
   ``mjcf_document``, with a MuJoCo ``<muscle>`` actuator on each of the 7 tendons; a
   1-s ``mj_step`` loop in Python (compiled outside the timed region), ``mj_step`` with
   ``nstep`` (the loop in C) and ``mujoco.rollout`` (also a batch of N), under the same
   constant controls. carpus: the same spec compiled, ``tendon="rigid"``,
   ``curves="thelen2003"``: like for like, **semi-implicit Euler at MuJoCo's timestep**
   (``SemiImplicitSettings(step=timestep)``, MuJoCo's integrator 0: velocities first,
   then positions from the new velocities; one right-hand side per step); also DP5 at
   rtol 1e-6 (atol 1e-8), and DP5 at a fixed step equal to MuJoCo's timestep.

   Alike: segments, hinges, inertia, gravity, the 7 paths and their 7 cylinders
   (``bench_mujoco.py`` shows the tendon lengths agree to 1e-16 m), rigid tendons,
   F_max, the 1-s duration, the constant controls, initial activations equal to them.
   Not alike: the muscle curves (MuJoCo's piecewise-quadratic FL/FV/passive curves vs
   Thelen 2003's), pennation (MuJoCo has none: its ``force`` is F_max cos(phi0) and its
   length scale L0 = l_opt cos(phi0), normalised length (L - l_ts) / L0, vmax 10 L0/s),
   activation dynamics (MuJoCo's ``timeconst`` 0.01/0.04 s; both stay at the constant
   control here) and Monsabert's passive joint moments (carpus only). The trajectories
   therefore differ (both flex under gravity to 50-65 deg; the largest difference is
   printed); the figure is speed per simulated second. Without muscles and passive
   moments the two semi-implicit runs agree to 1e-13 rad
   (``tests/dynamics/test_semi_implicit.py``).

   Ratios: MuJoCo's time over carpus's, for carpus's whole ``simulate`` call (its
   per-call packing of the model included) and for its integration alone
   (``SimulationResult.wall_time``; MuJoCo's compilation and ``MjData`` are outside its
   timed region too). The goal row uses the Python ``mj_step`` loop and the integration.

   The fixed-step DP5 row uses ``ExplicitSettings(fixed_step=timestep)``: DP5 at
   MuJoCo's step, without error control.

   ``--only mujoco`` runs this part alone and merges it into the stored json (the other
   parts and their goals as they were, marked with the run that wrote them).

4. Everything goes to ``benchmarks/results/forward.json`` (strict JSON; what cannot be
   measured is ``{"status": "skipped", "reason": ...}``), written atomically.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from _timing import best_of, skipped, write_json  # benchmarks/ is on sys.path when a script runs
from _timing import machine as shared_machine

import carpus
from carpus.dynamics import forward as F
from carpus.dynamics import integrators as I
from carpus.dynamics.controls import ConstantControls
from carpus.dynamics.forward import simulate

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the OpenSim harness: tests/dynamics/opensim_forward.py
OSIM = ROOT.parent / "shared" / "data" / "opensim" / "wrist_hand_wrist6.osim"
RESULTS = ROOT / "benchmarks" / "results" / "forward.json"

DURATION = 1.0
JOB = {"ECRB": 0.2, "FCU": 0.2}
DEFAULT_EXCITATION = 0.01
OSIM_ACCURACY = 1e-8
OSIM_REFERENCE_ACCURACY = 1e-10
CARPUS_RTOL = 1e-8
CARPUS_REFERENCE = I.ExplicitSettings(rtol=1e-12, atol=1e-14)
ATOL_LADDER = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)
#: (rtol, atol) tried in turn: rtol 1e-8 with atol loosest first, then (only when that is
#: not enough) tighter rtol at atol 1e-12.
LADDER = tuple((CARPUS_RTOL, a) for a in ATOL_LADDER) + ((1e-9, 1e-12), (1e-10, 1e-12))
CLASSES = (("Schutte1993", None), ("Thelen2003", "Thelen2003Muscle"),
           ("Millard2012", "Millard2012EquilibriumMuscle"))
COARSE_REPORT = 0.01  # s: the batch again with 100-Hz output (bench_tremor's batch output)
MUJOCO_RTOL, MUJOCO_ATOL = 1e-6, 1e-8
GOALS = {"single_vs_opensim": 100.0, "batch_sim_s_per_wall_s": 20_000.0, "rigid_vs_mujoco": 2.0}






def machine() -> dict[str, Any]:
    """Platform, cores, library versions and the git commit (``_timing.machine``)."""
    return shared_machine(("opensim", "mujoco"))


def _fe_dev(model: carpus.Model, sim: F.SimulationResult, names: tuple[str, ...]) -> np.ndarray:
    """(n_t, 2) deg: member 0's coordinates ``names`` (OpenSim's order)."""
    return np.rad2deg(sim.q[0][:, [model.coordinate(n) for n in names]])


def _max_diff(a: np.ndarray, b: np.ndarray) -> float:
    d = np.abs(a - b)
    return float(np.max(d)) if np.all(np.isfinite(d)) else float("inf")


def _carpus_timing(fn: Callable[[], F.SimulationResult], repeats: int) -> dict[str, Any]:
    """Best whole-call wall time and best integration time of ``repeats`` calls."""
    integ: list[float] = []

    def run() -> None:
        integ.append(fn().wall_time)

    call = best_of(run, repeats)
    return {"call_s": call, "integrate_s": min(integ)}


def _interleaved(contenders: dict[str, Callable[[], Any]],
                 repeats: int) -> tuple[dict[str, float], dict[str, float]]:
    """Best wall time and best CPU time of the calling thread (s) of each contender over
    ``repeats`` rounds, one call each per round. Under load, a run longer than the
    scheduler's slice waits for other jobs between its slices: its best wall time grows
    more than a short run's; the thread's CPU time does not."""
    best = dict.fromkeys(contenders, math.inf)
    cpu = dict.fromkeys(contenders, math.inf)
    for _ in range(repeats):
        for name, fn in contenders.items():
            c0 = time.thread_time()
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
            cpu[name] = min(cpu[name], time.thread_time() - c0)
    return best, cpu


# ----------------------------------------------------------------------------- OpenSim
def bench_opensim(repeats: int, workdir: Path) -> dict[str, Any]:
    """Part 1: each muscle class, OpenSim vs carpus at equal accuracy."""
    try:
        import opensim  # noqa: F401
    except ImportError as exc:
        return skipped(f"opensim is not importable: {exc}")
    if not OSIM.is_file():
        return skipped(f"{OSIM} not found")
    from dynamics.opensim_forward import opensim_forward

    out: dict[str, Any] = {}
    ctl = ConstantControls(values=JOB, default=DEFAULT_EXCITATION)
    first_call_done = False
    for label, cls in CLASSES:
        kw = {"excitations": JOB, "default_excitation": DEFAULT_EXCITATION, "duration": DURATION}
        ref = opensim_forward(OSIM, accuracy=OSIM_REFERENCE_ACCURACY, muscle_class=cls,
                              workdir=workdir, **kw)
        path = ref.model_file
        runs = [opensim_forward(path, accuracy=OSIM_ACCURACY, **kw) for _ in range(repeats)]
        best = min(runs, key=lambda r: r.wall_time_s)
        osim_err = _max_diff(best.q, ref.q)
        model = carpus.load_model(str(path))
        names = ref.coordinate_names
        row: dict[str, Any] = {
            "model_file": path.name,
            "opensim": {"accuracy": OSIM_ACCURACY, "integrator": best.integrator,
                        "integrate_s": best.wall_time_s,
                        "integrate_cpu_s": min(r.cpu_time_s for r in runs),
                        "setup_s": min(r.setup_time_s for r in runs), "n_steps": best.n_steps,
                        "error_vs_1e-10_deg": osim_err,
                        "reference_steps_1e-10": ref.n_steps,
                        "reference_integrate_s_1e-10": ref.wall_time_s},
        }
        if not first_call_done:
            t0 = time.perf_counter()
            simulate(model, ctl, (0.0, DURATION), settings=I.ExplicitSettings())
            simulate(model, ctl, (0.0, DURATION), settings=I.ImplicitSettings())
            out["first_call_s"] = time.perf_counter() - t0
            out["first_call_note"] = ("first DP5 + Radau calls of this process (numba cache "
                                      "loads, or compiles where the cache is stale), minus nothing")
            first_call_done = True
        tight = simulate(model, ctl, (0.0, DURATION), settings=CARPUS_REFERENCE)
        tight_q = _fe_dev(model, tight, names)
        row["carpus_reference"] = {"rtol": CARPUS_REFERENCE.rtol, "atol": CARPUS_REFERENCE.atol,
                                   "ok": tight.ok, "n_steps": int(tight.n_steps[0]),
                                   "difference_vs_opensim_1e-10_deg": _max_diff(tight_q, ref.q)}
        for key, kind in (("dopri5", I.ExplicitSettings), ("radau5", I.ImplicitSettings)):
            ladder = []
            chosen = None
            for rtol, atol in LADDER:
                s = kind(rtol=rtol, atol=atol)
                sim = simulate(model, ctl, (0.0, DURATION), settings=s)
                err = _max_diff(_fe_dev(model, sim, names), tight_q) if sim.ok else float("inf")
                ladder.append({"rtol": rtol, "atol": atol, "error_deg": err, "n_steps": int(sim.n_steps[0]),
                               "ok": sim.ok})
                if sim.ok and err <= osim_err:
                    chosen = s
                    break
            equal = chosen is not None
            if chosen is None:
                chosen = kind(rtol=LADDER[-1][0], atol=LADDER[-1][1])
            sim = simulate(model, ctl, (0.0, DURATION), settings=chosen)
            tm = _carpus_timing(lambda s=chosen, m=model: simulate(m, ctl, (0.0, DURATION), settings=s),
                                repeats)
            st = _carpus_timing(lambda s=chosen, m=model: simulate(
                m, ctl, (0.0, DURATION), settings=s, derived=False), repeats)
            row[key] = {"rtol": chosen.rtol, "atol": chosen.atol, "equal_accuracy": equal,
                        "error_deg": ladder[-1]["error_deg"], "ladder": ladder,
                        "n_steps": int(sim.n_steps[0]), "n_rhs": int(sim.n_rhs[0]),
                        "difference_vs_opensim_1e-10_deg": _max_diff(_fe_dev(model, sim, names), ref.q),
                        **tm,
                        "speedup_vs_opensim_call": best.wall_time_s / tm["call_s"],
                        "speedup_vs_opensim_integrate": best.wall_time_s / tm["integrate_s"],
                        "states_only": {
                            **st, "note": "derived=False: states on the 1-ms grid, as OpenSim's "
                                          "Manager records them (no forces)",
                            "speedup_vs_opensim_call": best.wall_time_s / st["call_s"],
                            "speedup_vs_opensim_integrate": best.wall_time_s / st["integrate_s"]}}
        out[label] = row
    return out


# ----------------------------------------------------------------------------- batch
def bench_batch(n: int, osim_single: float | None, threads: int) -> dict[str, Any]:
    """Part 2: an N-member batch of the Schutte1993 job in one call."""
    if not OSIM.is_file():
        return skipped(f"{OSIM} not found")
    model = carpus.load_model(str(OSIM))
    levels = np.linspace(0.15, 0.25, n)
    ctls = [ConstantControls(values={"ECRB": float(x), "FCU": float(0.4 - x)},
                             default=DEFAULT_EXCITATION) for x in levels]
    settings = I.ExplicitSettings(rtol=CARPUS_RTOL, atol=1e-10)
    simulate(model, ctls[:4], (0.0, DURATION), settings=settings, threads=threads,
             derived=False)  # warm
    t0 = time.perf_counter()
    sim = simulate(model, ctls, (0.0, DURATION), settings=settings, threads=threads,
                   derived=False)
    wall = time.perf_counter() - t0
    n_sub = min(20, n)
    sub = np.linspace(0, n - 1, n_sub).astype(int)
    t0 = time.perf_counter()
    for k in sub:
        simulate(model, ctls[k], (0.0, DURATION), settings=settings, derived=False)
    seq = (time.perf_counter() - t0) / n_sub * n
    rate = n * DURATION / wall
    t0 = time.perf_counter()
    coarse = simulate(model, ctls, (0.0, DURATION), settings=settings, threads=threads,
                      report_interval=COARSE_REPORT)
    wall_coarse = time.perf_counter() - t0
    res: dict[str, Any] = {
        "members": n, "threads": threads, "model": OSIM.name + " (Schutte1993)",
        "settings": {"method": "dopri5", "rtol": settings.rtol, "atol": settings.atol},
        "excitations": "ECRB = x, FCU = 0.4 - x, x = 0.15 ... 0.25; 0.01 on the others",
        "wall_s": wall, "integrate_s": sim.wall_time, "all_ok": sim.ok,
        "n_failed": int(np.sum(sim.status != 0)), "steps_total": int(sim.n_steps.sum()),
        "simulated_s_per_wall_s": rate,
        "sequential_single_calls_s_extrapolated": seq,
        "sequential_note": f"{n_sub} single simulate calls timed, scaled to {n}",
        "speedup_vs_sequential_carpus": seq / wall,
        "report_interval_s": 0.001, "derived": False,
        "derived_note": "states only (derived=False), as OpenSim's Manager records them",
        "coarse_output": {"derived": True,"report_interval_s": COARSE_REPORT, "wall_s": wall_coarse,
                          "integrate_s": coarse.wall_time, "all_ok": coarse.ok,
                          "simulated_s_per_wall_s": n * DURATION / wall_coarse},
    }
    if osim_single is not None:
        res["opensim_n_x_single_s"] = n * osim_single
        res["speedup_vs_opensim"] = n * osim_single / wall
    else:
        res["speedup_vs_opensim"] = skipped("no OpenSim single-run time")
    return res


# ----------------------------------------------------------------------------- MuJoCo
def mujoco_model(spec: Any, model: carpus.Model) -> tuple[bytes, dict[str, Any]]:
    """MJCF text of ``spec`` with a ``<muscle>`` actuator per tendon, and its parameters."""
    from lxml import etree

    from carpus.io.mjcf_write import mjcf_document

    root = etree.fromstring(mjcf_document(spec))
    grid = np.deg2rad(np.stack(np.meshgrid(np.linspace(-70, 70, 57), np.linspace(-20, 20, 17),
                                           indexing="ij"), -1)).reshape(-1, 2)
    lengths = carpus.length(model, grid)
    actuators = etree.SubElement(root, "actuator")
    params = {}
    for i, name in enumerate(model.muscle_names):
        cos = math.cos(float(model.pennation_angle[i]))
        l0 = float(model.optimal_fiber_length[i]) * cos
        lts = float(model.tendon_slack_length[i])
        norm = (lengths[:, i] - lts) / l0
        r0, r1 = float(norm.min()), float(norm.max())
        force = float(model.max_isometric_force[i]) * cos
        etree.SubElement(actuators, "muscle", name=name, tendon=name, force=repr(force),
                         range=f"{r0!r} {r1!r}", lengthrange=f"{lts + r0 * l0!r} {lts + r1 * l0!r}",
                         vmax="10", lmin="0.4", lmax="1.7", timeconst="0.01 0.04")
        params[name] = {"force_N": force, "L0_m": l0, "range": [r0, r1]}
    return etree.tostring(root), params


def bench_mujoco(repeats: int, n_batch: int, threads: int) -> dict[str, Any]:
    """Part 3: MuJoCo's step loop vs carpus with rigid tendons on the same geometry."""
    try:
        import mujoco
    except ImportError as exc:
        return skipped(f"mujoco is not importable: {exc}")
    from carpus.models import model_spec
    from carpus.models.variants import with_cylinders

    spec = with_cylinders(model_spec("monsabert2018"), "_flex")
    model = carpus.compile(spec)
    xml, params = mujoco_model(spec, model)
    mm = mujoco.MjModel.from_xml_string(xml.decode())
    d = mujoco.MjData(mm)
    u = np.full(mm.nu, DEFAULT_EXCITATION)
    for name, v in JOB.items():
        u[model.muscle(name)] = v
    h = float(mm.opt.timestep)
    n_step = round(DURATION / h)

    def reset() -> None:
        mujoco.mj_resetData(mm, d)
        d.ctrl[:] = u
        d.act[:] = u

    def loop() -> None:
        reset()
        step, m_, d_ = mujoco.mj_step, mm, d
        for _ in range(n_step):
            step(m_, d_)

    def nstep() -> None:
        reset()
        mujoco.mj_step(mm, d, nstep=n_step)

    loop()
    q_mj = np.rad2deg(d.qpos.copy())
    ctl = ConstantControls(values=JOB, default=DEFAULT_EXCITATION)
    kw = {"tendon": "rigid", "curves": "thelen2003"}
    semi = I.SemiImplicitSettings(step=h)
    si = simulate(model, ctl, (0.0, DURATION), settings=semi, report_interval=h, **kw)
    si_integ: list[float] = []

    def carpus_semi() -> None:
        si_integ.append(simulate(model, ctl, (0.0, DURATION), settings=semi, report_interval=h,
                                 derived=False, **kw).wall_time)

    # the like-for-like pair interleaved, round by round: load from other jobs on the
    # shared cores falls on both alike
    best, cpu = _interleaved({"loop": loop, "nstep": nstep, "semi": carpus_semi}, repeats)
    tms = {"call_s": best["semi"], "integrate_s": min(si_integ), "call_cpu_s": cpu["semi"]}
    res: dict[str, Any] = {
        "model": "monsabert2018, one cylinder per muscle (C_flex), write_mjcf + 7 <muscle> actuators",
        "muscle_parameters": params, "timestep_s": h, "integrator": int(mm.opt.integrator),
        "n_steps": n_step,
        "mujoco_python_loop_s": best["loop"],
        "mujoco_nstep_s": best["nstep"],
        "mujoco_final_q_deg": q_mj.tolist(),
        "mujoco_python_loop_cpu_s": cpu["loop"], "mujoco_nstep_cpu_s": cpu["nstep"],
        "timing_note": "MuJoCo's loops and carpus's semi-implicit call interleaved in each "
                       "of the repeats, best of each; *_cpu_s: CPU time of the calling "
                       "thread (time.thread_time), robust to the load on the shared cores",
    }
    try:
        from mujoco import rollout

        state0 = np.empty(mujoco.mj_stateSize(mm, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        reset()
        mujoco.mj_getState(mm, d, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        ctrl = np.tile(u, (1, n_step, 1))
        res["mujoco_rollout_s"] = best_of(lambda: rollout.rollout(mm, d, state0[None], ctrl), repeats)
        datas = [mujoco.MjData(mm) for _ in range(threads)]
        ctrl_b = np.tile(u, (n_batch, n_step, 1))
        s0 = np.tile(state0, (n_batch, 1))
        rollout.rollout(mm, datas, s0[:4], ctrl_b[:4])
        t0 = time.perf_counter()
        rollout.rollout(mm, datas, s0, ctrl_b)
        wall = time.perf_counter() - t0
        res["mujoco_rollout_batch"] = {"members": n_batch, "threads": threads, "wall_s": wall,
                                       "simulated_s_per_wall_s": n_batch * DURATION / wall}
    except Exception as exc:  # noqa: BLE001 - an older MuJoCo without rollout
        res["mujoco_rollout_s"] = skipped(f"mujoco.rollout: {type(exc).__name__}: {exc}")

    reset()  # MuJoCo's trajectory on its step grid (untimed), for the difference
    q_traj = [d.qpos.copy()]
    for _ in range(n_step):
        mujoco.mj_step(mm, d)
        q_traj.append(d.qpos.copy())
    q_mj_traj = np.rad2deg(np.array(q_traj))

    si_q = np.rad2deg(si.q[0])
    res["carpus_semi_implicit"] = {
        "step_s": h, "ok": si.ok, "n_steps": int(si.n_steps[0]), "n_rhs": int(si.n_rhs[0]),
        **tms, "rhs_us": tms["integrate_s"] / int(si.n_rhs[0]) * 1e6,
        "final_q_deg": si_q[-1].tolist(),
        "max_difference_vs_mujoco_deg": _max_diff(si_q, q_mj_traj),
        "difference_note": "max over the 2-ms grid of |q_carpus - q_MuJoCo| (flexion, "
                           "deviation); the muscle curves, pennation and passive moments "
                           "differ (see the docstring)",
        "note": "SemiImplicitSettings(step=MuJoCo's timestep): MuJoCo's Euler, like for like"}
    settings = I.ExplicitSettings(rtol=MUJOCO_RTOL, atol=MUJOCO_ATOL)
    sim = simulate(model, ctl, (0.0, DURATION), settings=settings, **kw)
    tm = _carpus_timing(lambda: simulate(model, ctl, (0.0, DURATION), settings=settings,
                                         derived=False, **kw), repeats)
    res["carpus_dp5"] = {"rtol": MUJOCO_RTOL, "atol": MUJOCO_ATOL, "ok": sim.ok,
                         "n_steps": int(sim.n_steps[0]), "n_rhs": int(sim.n_rhs[0]), **tm,
                         "final_q_deg": np.rad2deg(sim.q[0, -1]).tolist()}
    fixed_settings = I.ExplicitSettings(rtol=MUJOCO_RTOL, atol=MUJOCO_ATOL, fixed_step=h)
    fixed = simulate(model, ctl, (0.0, DURATION), settings=fixed_settings, report_interval=h,
                     **kw)
    tmf = _carpus_timing(lambda: simulate(model, ctl, (0.0, DURATION), settings=fixed_settings,
                                          report_interval=h, derived=False, **kw), repeats)
    res["carpus_dp5_fixed_step"] = {
        "step_s": h, "ok": fixed.ok, "n_steps": int(fixed.n_steps[0]), **tmf,
        "difference_vs_error_controlled_deg": _max_diff(np.rad2deg(fixed.q[0, -1]),
                                                        np.rad2deg(sim.q[0, -1])),
        "note": "ExplicitSettings(fixed_step=MuJoCo's timestep)"}
    for key in ("mujoco_python_loop_s", "mujoco_nstep_s", "mujoco_rollout_s"):
        base = res[key]
        if isinstance(base, float):
            res[f"ratio_{key[:-2]}_over_carpus_dp5"] = base / tm["call_s"]
            res[f"ratio_{key[:-2]}_over_carpus_fixed"] = base / tmf["call_s"]
            res[f"ratio_{key[:-2]}_over_carpus_semi_implicit"] = base / tms["call_s"]
            res[f"ratio_{key[:-2]}_over_carpus_semi_implicit_integration"] = \
                base / tms["integrate_s"]
    res["ratio_mujoco_python_loop_over_carpus_semi_implicit_cpu"] = \
        cpu["loop"] / tms["call_cpu_s"]
    return res


# ----------------------------------------------------------------------------- report
def _table(results: dict[str, Any]) -> str:
    lines = []
    osr = results["opensim"]
    if "status" not in osr:
        lines.append("1 s of the wrist_hand_wrist6 job: OpenSim Manager (accuracy 1e-8) vs carpus "
                     "at equal accuracy (rtol 1e-8)")
        lines.append(f"{'muscles':12} {'who':22} {'atol':>7} {'steps':>6} {'error deg':>10} "
                     f"{'call ms':>9} {'integ ms':>9} {'x OpenSim':>10}")
        for label, _ in CLASSES:
            row = osr[label]
            o = row["opensim"]
            lines.append(f"{label:12} {'OpenSim RKMerson':22} {'':>7} {o['n_steps']:6d} "
                         f"{o['error_vs_1e-10_deg']:10.2e} {'':>9} {o['integrate_s'] * 1e3:9.1f} "
                         f"{'1':>10}  (setup {o['setup_s'] * 1e3:.0f} ms)")
            for key, name in (("dopri5", "carpus DP5"), ("radau5", "carpus Radau5")):
                c = row[key]
                flag = "" if c["equal_accuracy"] else " (not equal)"
                if c["rtol"] != CARPUS_RTOL:
                    flag += f" rtol {c['rtol']:.0e}"
                lines.append(f"{'':12} {name + flag:22} {c['atol']:7.0e} {c['n_steps']:6d} "
                             f"{c['error_deg']:10.2e} {c['call_s'] * 1e3:9.1f} "
                             f"{c['integrate_s'] * 1e3:9.1f} {c['speedup_vs_opensim_call']:7.1f}"
                             f" / {c['speedup_vs_opensim_integrate']:.1f}")
                so = c["states_only"]
                lines.append(f"{'':12} {'  states only':22} {'':>7} {'':>6} {'':>10} "
                             f"{so['call_s'] * 1e3:9.1f} {so['integrate_s'] * 1e3:9.1f} "
                             f"{so['speedup_vs_opensim_call']:7.1f}"
                             f" / {so['speedup_vs_opensim_integrate']:.1f}")
        lines.append("(x OpenSim: OpenSim integrate time / carpus whole call, / carpus integration; "
                     f"carpus first call {osr['first_call_s']:.2f} s)")
    else:
        lines.append(f"OpenSim part skipped: {osr['reason']}")
    b = results["batch"]
    if "status" not in b:
        lines.append(f"batch: {b['members']} members x {DURATION:g} s, {b['threads']} threads: "
                     f"{b['wall_s']:.2f} s wall, {b['simulated_s_per_wall_s']:,.0f} simulated s per "
                     f"wall s; x{b['speedup_vs_sequential_carpus']:.2f} vs sequential carpus calls"
                     + (f"; x{b['speedup_vs_opensim']:,.0f} vs {b['members']} x OpenSim"
                        if isinstance(b.get("speedup_vs_opensim"), float) else ""))
        c = b["coarse_output"]
        lines.append(f"  same batch with {c['report_interval_s'] * 1e3:g}-ms output: {c['wall_s']:.2f} s wall, "
                     f"{c['simulated_s_per_wall_s']:,.0f} simulated s per wall s")
    m = results["mujoco"]
    if "status" not in m:
        lines.append(f"MuJoCo vs carpus rigid tendon (monsabert2018, 1 s, {m['n_steps']} MuJoCo "
                     f"steps of {m['timestep_s'] * 1e3:g} ms):")
        for key, name in (("mujoco_python_loop_s", "MuJoCo mj_step Python loop"),
                          ("mujoco_nstep_s", "MuJoCo mj_step(nstep)"),
                          ("mujoco_rollout_s", "MuJoCo rollout")):
            if isinstance(m[key], float):
                lines.append(f"  {name:34} {m[key] * 1e3:8.2f} ms  {DURATION / m[key]:10,.0f} sim s/s")
        for key, name in (("carpus_semi_implicit", "carpus semi-implicit Euler"),
                          ("carpus_dp5", f"carpus DP5 rtol {MUJOCO_RTOL:g}"),
                          ("carpus_dp5_fixed_step", "carpus DP5 fixed step")):
            c = m[key]
            lines.append(f"  {name:34} {c['call_s'] * 1e3:8.2f} ms  {DURATION / c['call_s']:10,.0f} "
                         f"sim s/s  ({c['n_steps']} steps; integration {c['integrate_s'] * 1e3:.2f} ms)")
        rb = m.get("mujoco_rollout_batch")
        if isinstance(rb, dict):
            lines.append(f"  MuJoCo rollout batch of {rb['members']} ({rb['threads']} threads): "
                         f"{rb['wall_s']:.3f} s, {rb['simulated_s_per_wall_s']:,.0f} sim s/s")
        si = m["carpus_semi_implicit"]
        lines.append(f"  carpus semi-implicit: {si['rhs_us']:.2f} us per right-hand side; "
                     f"largest difference from MuJoCo's trajectory "
                     f"{si['max_difference_vs_mujoco_deg']:.1f} deg (other muscle curves)")
        lines.append(f"  speed vs MuJoCo Python loop: semi-implicit "
                     f"{m['ratio_mujoco_python_loop_over_carpus_semi_implicit']:.3f}x call, "
                     f"{m['ratio_mujoco_python_loop_over_carpus_semi_implicit_integration']:.3f}x "
                     f"integration; vs mj_step(nstep) "
                     f"{m['ratio_mujoco_nstep_over_carpus_semi_implicit_integration']:.3f}x "
                     f"integration; DP5 {m['ratio_mujoco_python_loop_over_carpus_dp5']:.3f}x; "
                     f"DP5 fixed step {m['ratio_mujoco_python_loop_over_carpus_fixed']:.3f}x")
        lines.append(f"  CPU time of the calling thread: MuJoCo Python loop "
                     f"{m['mujoco_python_loop_cpu_s'] * 1e3:.2f} ms, carpus semi-implicit call "
                     f"{si['call_cpu_s'] * 1e3:.2f} ms: "
                     f"{m['ratio_mujoco_python_loop_over_carpus_semi_implicit_cpu']:.3f}x")
    else:
        lines.append(f"MuJoCo part skipped: {m['reason']}")
    lines.append("goals: " + "; ".join(f"{k}: {v}" for k, v in results["goals"].items()))
    return "\n".join(lines)


def _goals(results: dict[str, Any]) -> dict[str, str]:
    out = {}
    osr = results["opensim"]
    if "status" not in osr:
        worst = min(osr[label]["dopri5"]["states_only"]["speedup_vs_opensim_call"]
                    for label, _ in CLASSES)
        out["single >= 100x OpenSim"] = f"{'met' if worst >= 100 else 'MISSED'} (worst class {worst:.1f}x)"
    b = results["batch"]
    if "status" not in b:
        rate = b["simulated_s_per_wall_s"]
        out[f"{b['members']}-member batch >= 20,000 sim s/s"] = \
            f"{'met' if rate >= 2e4 else 'MISSED'} ({rate:,.0f})"
    m = results["mujoco"]
    if "status" not in m:
        r = m["ratio_mujoco_python_loop_over_carpus_semi_implicit_integration"]
        rc = m["ratio_mujoco_python_loop_over_carpus_semi_implicit"]
        rcpu = m["ratio_mujoco_python_loop_over_carpus_semi_implicit_cpu"]
        out["rigid tendon >= 2x MuJoCo step loop"] = (
            f"{'met' if r >= 2 else 'MISSED'} (semi-implicit Euler at MuJoCo's step: "
            f"{r:.3f}x integration, {rc:.3f}x whole call, {rcpu:.3f}x whole call in CPU time)")
    return out




def _keep_stored(results: dict[str, Any], path: Path, parts: tuple[str, ...]) -> None:
    """Copy ``parts`` from the json stored at ``path`` (skipped entries if there is none),
    each marked with the machine record of the run that measured it."""
    import json

    stored = json.loads(path.read_text()) if path.is_file() else {}
    for part in parts:
        if part in stored:
            results[part] = stored[part]
            if isinstance(results[part], dict) and "status" not in results[part]:
                results[part]["measured_by_run"] = stored[part].get(
                    "measured_by_run", {k: stored["machine"].get(k) for k in
                                        ("commit", "load_average_start", "load_average_end")})
        else:
            results[part] = skipped(f"--only: no stored {part} part in {path}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 repeats, a 100-member batch")
    parser.add_argument("--members", type=int, default=None)
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    parser.add_argument("--only", choices=("mujoco",), default=None,
                        help="run only this part; the others are kept from the stored json")
    args = parser.parse_args(argv)
    repeats = args.repeats or (2 if args.quick else 5)
    members = args.members or (100 if args.quick else 1000)
    t_start = time.perf_counter()
    info = machine()
    print(f"machine: {info['platform']}, {info['cpu_count']} cores, Python {info['python']}, numpy "
          f"{info['numpy']}, numba {info['numba']}, opensim {info['opensim']}, mujoco {info['mujoco']}; "
          f"commit {info['commit']}" + (" (src modified)" if info.get("src_modified_files") else ""))
    print(f"sizes: {DURATION:g} s simulated, {repeats} repeats (best of), batch of {members}, "
          f"{args.threads} threads")
    results: dict[str, Any] = {"machine": info,
                               "sizes": {"duration_s": DURATION, "repeats": repeats,
                                         "batch_members": members, "threads": args.threads,
                                         "quick": args.quick},
                               "job": {"excitations": JOB, "default_excitation": DEFAULT_EXCITATION,
                                       "start": "rest at q = 0, a = u, fibres equilibrated"}}
    if args.only == "mujoco":
        _keep_stored(results, args.output, ("opensim", "batch"))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            results["opensim"] = bench_opensim(repeats, Path(tmp))
        osr = results["opensim"]
        single = osr["Schutte1993"]["opensim"]["integrate_s"] if "status" not in osr else None
        results["batch"] = bench_batch(members, single, args.threads)
    results["mujoco"] = bench_mujoco(repeats, members, args.threads)
    results["goals"] = _goals(results)
    results["benchmark_wall_s"] = time.perf_counter() - t_start
    results["machine"]["load_average_end"] = list(os.getloadavg())
    print(_table(results))
    write_json(results, args.output)
    print(f"written {args.output} ({results['benchmark_wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
