"""carpus vs MuJoCo on the same job: tendon lengths and moment arms of the Monsabert wrist.

Run ``python benchmarks/bench_mujoco.py [--poses 10000] [--repeats 40]``.

The model is ``monsabert2018`` with one wrapping cylinder per muscle (C_flex; MuJoCo wraps
one geom between two sites), written for MuJoCo by :func:`carpus.io.mjcf_write.mjcf_document`
and compiled by MuJoCo once, outside every timed region. For every pose of a grid over the
paper's range (FE -70..70 deg x RUD -20..20 deg) each contender computes the 7 tendon
lengths (m) and their moment arms about flexion and deviation (m, ``r = -dL/dq``), into
``(n, 7)`` and ``(n, 7, 2)`` arrays in carpus's muscle and coordinate order. The timed
region of every contender runs from the ``(n, 2)`` pose array to those two arrays.

Contenders (best of ``--repeats`` rounds, the contenders interleaved in each round so that
load from other jobs on the shared cores falls on all of them alike):

* ``carpus``: one batched :func:`carpus.path_geometry` call, with numba's default thread
  count (2 here), and again with ``numba.set_num_threads(1)``.
* ``mujoco_loop_kin_com_tendon``: the per-pose Python loop over one ``MjData``:
  write ``qpos``, ``mj_kinematics``, ``mj_comPos`` (``mj_tendon``'s Jacobian needs
  ``cdof`` and ``subtree_com``), ``mj_tendon``, copy ``ten_length`` and the ``nnz``
  values of the sparse ``ten_J`` into rows of preallocated arrays; after the loop one
  vectorised gather turns the sparse values into moment arms. MuJoCo 4.2 stores the
  tendon Jacobian in compressed sparse rows whose structure is in the *model*
  (``MjModel.ten_J_rownnz``, ``ten_J_rowadr``, ``ten_J_colind``: fixed at compile
  time), so the gather index is built once, outside the timed region; no allocation per
  pose. Loop variants: ``mj_fwdKinematics`` (one call: kinematics, comPos, camera and
  light, flex, tendon) and ``mj_fwdPosition`` (all position-dependent stages, inertia
  factorisation included). The fastest of the three is "the fastest MuJoCo loop".
* ``mujoco_threads2``: the first loop split over 2 Python threads, one ``MjData`` each.
  The GIL probe below shows that MuJoCo 4.2's Python bindings keep the GIL during
  ``mj_kinematics``/``mj_comPos``/``mj_fwdPosition``, so these threads cannot overlap.
* ``mujoco_batch``: MuJoCo 4.2's own batched path, ``mujoco.batch.Batch`` (a C++ thread
  pool over many simulations of one model, GIL released): ``n`` simulations, ``qpos``
  written into the bound state rows, ``Batch.forward(stage=mjSTAGE_POS)``
  (``mj_fwdPosition`` per simulation; there is no lower stage), ``ten_length`` and
  ``ten_J`` read from the bound outputs; 1 and 2 threads. The ``Batch`` is built outside
  the timed region, like the compiled model. (``mujoco.rollout`` steps trajectories in time
  and is not a pose-evaluation path; ``Batch.forward`` is.)
* ``mujoco_path_geometry``: the earlier baseline, :func:`carpus.io.mjcf_write.mujoco_path_geometry`
  (MJCF compiled inside the call, a dense Jacobian allocated per pose), kept for
  comparison with the figure published before.

GIL probe: a Python thread counts while the main thread makes single long MuJoCo calls on a
5,000-body model (0.1-0.5 ms each); a call that releases the GIL lets the counter advance
during it, one that holds it leaves the counter still in at least some of 20 trials
(``min`` count 0). Agreement: every contender's lengths and moment arms against carpus's,
largest absolute difference (measured 1.7e-16 m and 7.2e-16 m); the script fails if any
exceeds ``AGREEMENT_M`` (5e-15 m).

Everything goes to ``benchmarks/results/mujoco.json`` (strict JSON, written atomically):
machine, versions, sizes, every time, rate, ratio and difference.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from _timing import write_json  # benchmarks/ is on sys.path when a script runs
from _timing import machine as shared_machine

import carpus
from carpus.io.mjcf_write import mjcf_document, mujoco_path_geometry
from carpus.models import model_spec
from carpus.models.variants import with_cylinders

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "mujoco.json"
AGREEMENT_M = 5e-15  # m; measured 1.7e-16 (lengths) and 7.2e-16 (moment arms)
FE_RANGE_DEG = (-70.0, 70.0)
RUD_RANGE_DEG = (-20.0, 20.0)
GIL_PROBE_BODIES = 5000

Result = tuple[np.ndarray, np.ndarray]


# ----------------------------------------------------------------------------- records


def machine() -> dict[str, Any]:
    """Platform, cores, library versions and the git commit (``_timing.machine``)."""
    return shared_machine(("mujoco",))




# ----------------------------------------------------------------------------- MuJoCo
class MujocoJob:
    """A compiled MuJoCo model of the MJCF text and the index maps to carpus's order.

    Parameters
    ----------
    xml : str
        MJCF text from :func:`carpus.io.mjcf_write.mjcf_document`.
    model : carpus.Model
        The compiled carpus model it was written from (muscle and coordinate names).

    Notes
    -----
    ``gather`` (n_muscles, n_dof) int indexes the ``nnz`` values of ``MjData.ten_J`` (CSR,
    structure ``MjModel.ten_J_rownnz/rowadr/colind``, MuJoCo 4.x) for carpus muscle ``i``
    and coordinate ``j``; ``absent`` marks the pairs outside the sparsity pattern (a zero
    moment arm). With MuJoCo's older dense ``ten_J`` (ntendon x nv), the index is
    ``tendon * nv + dof``.
    """

    def __init__(self, xml: str, model: carpus.Model) -> None:
        import mujoco

        self.mujoco = mujoco
        self.mm = mujoco.MjModel.from_xml_string(xml)
        mm = self.mm
        self.qadr = np.array([mm.joint(n).qposadr[0] for n in model.coordinate_names])
        dadr = np.array([mm.joint(n).dofadr[0] for n in model.coordinate_names])
        self.tid = np.array([mm.tendon(n).id for n in model.muscle_names])
        n_mus, n_dof = len(self.tid), len(dadr)
        self.gather = np.zeros((n_mus, n_dof), dtype=np.intp)
        self.absent = np.zeros((n_mus, n_dof), dtype=bool)
        if hasattr(mm, "ten_J_rownnz"):
            self.layout = "CSR in MjModel.ten_J_rownnz/rowadr/colind, values MjData.ten_J (nnz,)"
            for i, t in enumerate(self.tid):
                adr, nnz = int(mm.ten_J_rowadr[t]), int(mm.ten_J_rownnz[t])
                cols = list(mm.ten_J_colind[adr:adr + nnz])
                for j, dof in enumerate(dadr):
                    if dof in cols:
                        self.gather[i, j] = adr + cols.index(dof)
                    else:
                        self.absent[i, j] = True
            self.nnz = int(mm.ten_J_rowadr[-1] + mm.ten_J_rownnz[-1]) if mm.ntendon else 0
        else:
            self.layout = "dense MjData.ten_J (ntendon x nv)"
            self.gather[:] = self.tid[:, None] * mm.nv + dadr[None, :]
            self.nnz = mm.ntendon * mm.nv

    def data(self) -> Any:
        """A fresh ``MjData`` of the model."""
        return self.mujoco.MjData(self.mm)

    def qpos_rows(self, poses: np.ndarray) -> np.ndarray:
        """(n, nq) MuJoCo ``qpos`` rows of the (n, n_dof) carpus poses."""
        rows = np.zeros((len(poses), self.mm.nq))
        rows[:, self.qadr] = poses
        return rows

    def finish(self, lengths_all: np.ndarray, jac_values: np.ndarray) -> Result:
        """Carpus-ordered (n, n_mus) lengths and (n, n_mus, n_dof) moment arms.

        ``lengths_all`` is (n, ntendon) ``ten_length`` rows, ``jac_values`` (n, nnz)
        ``ten_J`` rows; one vectorised gather each.
        """
        arms = np.negative(jac_values[:, self.gather])
        if self.absent.any():
            arms[:, self.absent] = 0.0
        return lengths_all[:, self.tid], arms

    # --------------------------------------------------------------- per-pose loops
    def loop(self, poses: np.ndarray, stages: str = "kin_com_tendon") -> Result:
        """The per-pose Python loop (one ``MjData``), ``stages`` one of ``kin_com_tendon``,
        ``fwdKinematics``, ``fwdPosition``."""
        d = self.data()
        rows = self.qpos_rows(poses)
        n = len(poses)
        lengths = np.empty((n, self.mm.ntendon))
        jac = np.empty((n, self.nnz))
        self._run_rows(d, rows, lengths, jac, 0, n, stages)
        return self.finish(lengths, jac)

    def _run_rows(self, d: Any, rows: np.ndarray, lengths: np.ndarray, jac: np.ndarray,
                  lo: int, hi: int, stages: str) -> None:
        """Poses ``lo:hi`` of ``rows`` through ``d`` into ``lengths`` and ``jac``."""
        mj, mm = self.mujoco, self.mm
        qpos, ten_length, ten_j = d.qpos, d.ten_length, d.ten_J
        if stages == "kin_com_tendon":
            kin, com, ten = mj.mj_kinematics, mj.mj_comPos, mj.mj_tendon
            for k in range(lo, hi):
                qpos[:] = rows[k]
                kin(mm, d)
                com(mm, d)
                ten(mm, d)
                lengths[k] = ten_length
                jac[k] = ten_j
            return
        one = {"fwdKinematics": mj.mj_fwdKinematics, "fwdPosition": mj.mj_fwdPosition}[stages]
        for k in range(lo, hi):
            qpos[:] = rows[k]
            one(mm, d)
            lengths[k] = ten_length
            jac[k] = ten_j

    def threads(self, poses: np.ndarray, datas: list[Any]) -> Result:
        """The ``kin_com_tendon`` loop split over ``len(datas)`` Python threads."""
        rows = self.qpos_rows(poses)
        n = len(poses)
        lengths = np.empty((n, self.mm.ntendon))
        jac = np.empty((n, self.nnz))
        cuts = np.linspace(0, n, len(datas) + 1).astype(int)
        workers = [threading.Thread(target=self._run_rows,
                                    args=(d, rows, lengths, jac, int(cuts[i]), int(cuts[i + 1]),
                                          "kin_com_tendon"))
                   for i, d in enumerate(datas)]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        return self.finish(lengths, jac)

    # --------------------------------------------------------------- batch
    def batch(self, n: int, nthread: int) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
        """A ``mujoco.batch.Batch`` of ``n`` simulations and its bound qpos / ten_length / ten_J."""
        from mujoco import batch as mjbatch

        b = mjbatch.Batch(self.mm, nsim=n, nthread=nthread)
        return b, b.bind("qpos"), b.bind("ten_length"), b.bind("ten_J")

    def run_batch(self, bound: tuple[Any, np.ndarray, np.ndarray, np.ndarray],
                  poses: np.ndarray) -> Result:
        """Poses into the batch's state rows, ``forward`` at ``mjSTAGE_POS``, outputs gathered."""
        b, qpos, ten_length, ten_j = bound
        qpos[:, self.qadr] = poses
        b.forward(stage=self.mujoco.mjtStage.mjSTAGE_POS.value)
        return self.finish(ten_length, ten_j)


def gil_probe() -> dict[str, Any]:
    """Does a MuJoCo call release the GIL? A counter thread runs while the main thread makes
    single long calls (a 5,000-body model); the smallest count seen during a call over 20
    trials is 0 when the call holds the GIL."""
    import mujoco

    bodies = "".join(f'<body pos="{0.01 * i} 0 0"><joint type="hinge" axis="0 1 0"/>'
                     '<geom type="capsule" size="0.001 0.004" mass="0.001"/></body>'
                     for i in range(GIL_PROBE_BODIES))
    mm = mujoco.MjModel.from_xml_string(f"<mujoco><worldbody>{bodies}</worldbody></mujoco>")
    d = mujoco.MjData(mm)
    state = {"count": 0, "run": True}

    def spin() -> None:
        while state["run"]:
            state["count"] += 1

    worker = threading.Thread(target=spin)
    worker.start()
    time.sleep(0.02)
    out: dict[str, Any] = {"bodies": GIL_PROBE_BODIES, "trials": 20}
    try:
        for fn in (mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_fwdPosition):
            counts, times = [], []
            for _ in range(20):
                c0 = state["count"]
                t0 = time.perf_counter()
                fn(mm, d)
                times.append(time.perf_counter() - t0)
                counts.append(state["count"] - c0)
            out[fn.__name__] = {"call_s_min": min(times), "counter_min": min(counts),
                                "counter_max": max(counts), "gil_released": min(counts) > 0}
    finally:
        state["run"] = False
        worker.join()
    out["note"] = ("counter_min 0: in at least one trial the other thread made no progress "
                   "during a whole call, so the call holds the GIL (counter_max: forced switches "
                   "before or after the call)")
    return out


# ----------------------------------------------------------------------------- main
def _timed(fns: dict[str, Callable[[], Result]], repeats: int) -> dict[str, float]:
    """Best wall time (s) of each function over ``repeats`` interleaved rounds."""
    best = {k: math.inf for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    import numba

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=40)
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    t_start = time.perf_counter()
    info = machine()
    spec = with_cylinders(model_spec("monsabert2018"), "_flex")
    model = carpus.compile(spec)
    xml_raw = mjcf_document(spec)
    xml = xml_raw.decode() if isinstance(xml_raw, bytes) else xml_raw
    side = round(math.sqrt(args.poses))
    fe, dev = np.meshgrid(np.deg2rad(np.linspace(*FE_RANGE_DEG, side)),
                          np.deg2rad(np.linspace(*RUD_RANGE_DEG, side)))
    poses = np.column_stack([fe.ravel(), dev.ravel()])
    n = len(poses)
    n_eval = n * model.n_muscles

    t0 = time.perf_counter()
    job = MujocoJob(xml, model)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    carpus.path_geometry(model, poses[:10])
    first = time.perf_counter() - t0
    datas = [job.data(), job.data()]
    t0 = time.perf_counter()
    batches = {t: job.batch(n, t) for t in (1, 2)}
    batch_build_s = time.perf_counter() - t0
    threads_default = numba.get_num_threads()

    def carpus_call() -> Result:
        g = carpus.path_geometry(model, poses)
        return g.length, g.moment_arms

    def carpus_1thread() -> Result:
        numba.set_num_threads(1)
        try:
            return carpus_call()
        finally:
            numba.set_num_threads(threads_default)

    fns: dict[str, Callable[[], Result]] = {
        "carpus": carpus_call,
        "carpus_1thread": carpus_1thread,
        "mujoco_loop_kin_com_tendon": lambda: job.loop(poses, "kin_com_tendon"),
        "mujoco_loop_fwdKinematics": lambda: job.loop(poses, "fwdKinematics"),
        "mujoco_loop_fwdPosition": lambda: job.loop(poses, "fwdPosition"),
        "mujoco_threads2": lambda: job.threads(poses, datas),
        "mujoco_batch_1thread": lambda: job.run_batch(batches[1], poses),
        "mujoco_batch_2threads": lambda: job.run_batch(batches[2], poses),
        "mujoco_path_geometry": lambda: mujoco_path_geometry(xml, model, poses),
    }
    labels = {
        "carpus": f"carpus path_geometry, batched ({threads_default} numba threads)",
        "carpus_1thread": "carpus path_geometry, batched (1 numba thread)",
        "mujoco_loop_kin_com_tendon": "MuJoCo loop: mj_kinematics+mj_comPos+mj_tendon",
        "mujoco_loop_fwdKinematics": "MuJoCo loop: mj_fwdKinematics",
        "mujoco_loop_fwdPosition": "MuJoCo loop: mj_fwdPosition",
        "mujoco_threads2": "MuJoCo loop on 2 Python threads",
        "mujoco_batch_1thread": "MuJoCo batch.Batch.forward(POS), 1 thread",
        "mujoco_batch_2threads": "MuJoCo batch.Batch.forward(POS), 2 threads",
        "mujoco_path_geometry": "mujoco_path_geometry (old baseline, compiles)",
    }
    ref_len, ref_arm = carpus_call()
    agreement: dict[str, dict[str, float]] = {}
    for key, fn in fns.items():
        lengths, arms = fn()
        agreement[key] = {"lengths_m": float(np.max(np.abs(lengths - ref_len))),
                          "moment_arms_m": float(np.max(np.abs(arms - ref_arm)))}
    times = _timed(fns, args.repeats)
    gil = gil_probe()

    loops = ("mujoco_loop_kin_com_tendon", "mujoco_loop_fwdKinematics", "mujoco_loop_fwdPosition")
    fastest_loop = min(loops, key=times.__getitem__)
    contenders: dict[str, Any] = {}
    for key in fns:
        row: dict[str, Any] = {"label": labels[key], "best_s": times[key],
                               "M_muscle_pose_per_s": n_eval / times[key] / 1e6,
                               "max_abs_difference_vs_carpus": agreement[key]}
        if key.startswith("mujoco"):
            row["carpus_speedup"] = times[key] / times["carpus"]
            row["carpus_1thread_speedup"] = times[key] / times["carpus_1thread"]
        contenders[key] = row
    worst = max(max(a.values()) for a in agreement.values())
    results: dict[str, Any] = {
        "machine": info,
        "sizes": {"poses": n, "muscles": model.n_muscles, "dof": model.n_dof,
                  "muscle_pose_evaluations": n_eval, "repeats": args.repeats,
                  "grid_deg": {"flexion": list(FE_RANGE_DEG), "deviation": list(RUD_RANGE_DEG),
                               "side": side}},
        "model": "monsabert2018 with one C_flex cylinder per muscle (with_cylinders(..., '_flex'))",
        "rate_unit": "M muscle·pose/s: one tendon length and its moment arms about both "
                     "coordinates, per second",
        "timing": "best of the repeats; contenders interleaved in each round",
        "setup_outside_timing_s": {"mujoco_compile": compile_s, "mujoco_batch_build_1_and_2": batch_build_s,
                                   "carpus_first_call": first},
        "mujoco_ten_J_layout": job.layout,
        "contenders": contenders,
        "fastest_mujoco_loop": fastest_loop,
        "ratios": {
            "carpus_vs_fastest_loop": times[fastest_loop] / times["carpus"],
            "carpus_1thread_vs_fastest_loop": times[fastest_loop] / times["carpus_1thread"],
            "carpus_vs_batch_2threads": times["mujoco_batch_2threads"] / times["carpus"],
            "carpus_1thread_vs_batch_1thread": times["mujoco_batch_1thread"] / times["carpus_1thread"],
            "carpus_vs_old_baseline": times["mujoco_path_geometry"] / times["carpus"],
        },
        "gil_probe": gil,
        "not_timed": {"mujoco.rollout": "steps trajectories in time (mj_step per step, states and "
                                        "sensordata out); no tendon Jacobian output; not a "
                                        "pose-evaluation path (Batch.forward is)"},
        "agreement_bound_m": AGREEMENT_M,
        "agreement_worst_m": worst,
    }
    results["benchmark_wall_s"] = time.perf_counter() - t_start
    results["machine"]["load_average_end"] = list(os.getloadavg())

    print(f"machine: {info['machine']}, {info['cpu_count']} cores ({threads_default} numba threads), "
          f"Python {info['python']}, numpy {info['numpy']}, numba {info['numba']}, "
          f"mujoco {info['mujoco']}; commit {info.get('commit')}; load {info['load_average_start'][0]:.2f}")
    print(f"model: monsabert2018 with one cylinder per muscle (C_flex), {model.n_muscles} tendons, "
          f"{model.n_dof} hinges; {n} poses over FE {FE_RANGE_DEG[0]:g}..{FE_RANGE_DEG[1]:g} x RUD "
          f"{RUD_RANGE_DEG[0]:g}..{RUD_RANGE_DEG[1]:g} deg; best of {args.repeats}, interleaved")
    print(f"outside timing: MuJoCo compile {compile_s * 1e3:.1f} ms, Batch build {batch_build_s * 1e3:.1f} ms, "
          f"carpus first call {first:.2f} s; ten_J: {job.layout}")
    print(f"{'contender':52} {'ms':>8} {'M/s':>7} {'carpus x':>9} {'1-thr x':>8} {'dL m':>8} {'dr m':>8}")
    for key, row in contenders.items():
        sp = f"{row['carpus_speedup']:9.2f} {row['carpus_1thread_speedup']:8.2f}" if "carpus_speedup" in row \
            else f"{'':9} {'':8}"
        a = row["max_abs_difference_vs_carpus"]
        star = " *" if key == fastest_loop else ""
        print(f"{row['label'] + star:52} {row['best_s'] * 1e3:8.2f} {row['M_muscle_pose_per_s']:7.2f} {sp} "
              f"{a['lengths_m']:8.1e} {a['moment_arms_m']:8.1e}")
    print("(carpus x: MuJoCo time / carpus time; 1-thr x: against carpus on 1 numba thread; "
          "* the fastest MuJoCo loop)")
    print("GIL held during the call: " + ", ".join(
        f"{k} {'no' if v['gil_released'] else 'yes'} (counter min {v['counter_min']})"
        for k, v in gil.items() if isinstance(v, dict)))
    write_json(results, args.output)
    print(f"written {args.output} ({results['benchmark_wall_s']:.0f} s)")
    if not worst <= AGREEMENT_M:
        print(f"FAILED: largest difference {worst:.1e} m exceeds {AGREEMENT_M:g} m", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
