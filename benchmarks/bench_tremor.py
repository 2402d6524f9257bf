"""Speed of the Yao 2012 tremor simulation: single run, 1,000-member batch, OpenSim baseline.

Run ``python benchmarks/bench_tremor.py``. Prints

1. one 5-s run of the paper's protocol (1-kHz output), against real time;
2. a 1,000-member batch with randomised parameters (+-20 % on F_max, inertia,
   damping, l~0, tau_act/deact; 100-Hz output), in simulations per second;
3. the same 4-muscle wrist in OpenSim 4.6 (``wrist_hand_wrist6.osim`` with ECRB,
   ECU, FCR, FCU as Millard2012EquilibriumMuscle on their wrist.osim paths, other
   muscles removed, fingers, thumb and elbow locked, excitations prescribed as the
   carpus excitations ``u = a_r(PW) a_f(f)`` of the same protocol), as the baseline.
   If OpenSim cannot run it, the reason is printed and the carpus numbers stand.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

from carpus.activation import StimulationProtocol
from carpus.dynamics.simulate import simulate
from carpus.models.yao2012 import MUSCLES, Yao2012Parameters

DURATION = 5.0
OSIM = Path(__file__).resolve().parents[2] / "shared" / "data" / "opensim" / "wrist_hand_wrist6.osim"
_LOCKED = ("elbow_flexion", "MCP2_lateral", "MCP2_flex", "PIP_flex", "DIP_flex", "thumb_abd",
           "thumb_flex")  # the auxiliary carpal coordinates follow flexion/deviation
_OSIM_NAMES = {"ECRB": "ECRB", "ECU": "ECU_pre-surgery", "FCR": "FCR", "FCU": "FCU"}


def _best(fn, repeat: int = 5) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bench_single() -> float:
    p, prot = Yao2012Parameters(), StimulationProtocol.yao2012()
    wall = _best(lambda: simulate(p, prot, (0.0, DURATION)), repeat=10)
    print(f"single {DURATION:g} s run: {wall * 1e3:.2f} ms wall, {DURATION / wall:,.0f}x real time")
    return wall


def bench_batch(n: int = 1000) -> float:
    rng = np.random.default_rng(0)
    names = [f"Fmax_{m}" for m in MUSCLES] + [f"ltilde0_{m}" for m in MUSCLES] + [
        "J_FE", "J_RUD", "J_PS", "B_FE", "B_RUD", "B_PS", "tau_act", "tau_deact"]
    base = Yao2012Parameters()
    batch = [{k: getattr(base, k) * rng.uniform(0.8, 1.2) for k in names} for _ in range(n)]
    prot = StimulationProtocol.yao2012()
    simulate(base, prot, (0.0, DURATION), batch=batch[:4], output_step=0.01)
    t0 = time.perf_counter()
    tr = simulate(base, prot, (0.0, DURATION), batch=batch, output_step=0.01)
    wall = time.perf_counter() - t0
    print(f"batch of {n} x {DURATION:g} s (randomised parameters): {wall:.2f} s wall, "
          f"{n / wall:,.0f} simulations/s, {int(tr.n_steps.sum()):,} steps")
    return wall


def bench_opensim() -> float | None:
    try:
        import opensim as osim
    except ImportError as exc:
        print(f"OpenSim baseline skipped: {exc}")
        return None
    if not OSIM.is_file():
        print(f"OpenSim baseline skipped: {OSIM} not found")
        return None
    try:
        osim.Logger.setLevelString("error")
        model = osim.Model(str(OSIM))
        forces = model.updForceSet()
        keep = set(_OSIM_NAMES.values())
        for i in reversed(range(forces.getSize())):
            if forces.get(i).getName() not in keep:
                forces.remove(i)
        for ours, theirs in _OSIM_NAMES.items():
            old = osim.Muscle.safeDownCast(forces.get(theirs))
            new = osim.Millard2012EquilibriumMuscle(
                ours, old.getMaxIsometricForce(), old.getOptimalFiberLength(),
                old.getTendonSlackLength(), old.getPennationAngleAtOptimalFiberLength())
            new.set_path(old.get_path())
            new.set_max_contraction_velocity(10.0)
            new.set_activation_time_constant(0.04)
            new.set_deactivation_time_constant(0.07)
            forces.remove(forces.getIndex(old))
            model.addForce(new)
        for c in range(model.getCoordinateSet().getSize()):
            coord = model.getCoordinateSet().get(c)
            if coord.getName() in _LOCKED:
                coord.set_locked(True)
        p, prot = Yao2012Parameters(), StimulationProtocol.yao2012()
        t = np.arange(0.0, DURATION + 1e-9, 1e-3)
        pw = prot.pulse_width(t)
        ar = np.clip((pw - p.PWd) / (p.PWs - p.PWd), 0, 1)
        u = ar * (p.q * 20.0) ** 2 / (1 + (p.q * 20.0) ** 2)
        ctrl = osim.PrescribedController()
        for i, name in enumerate(MUSCLES):
            ctrl.addActuator(osim.Muscle.safeDownCast(model.getForceSet().get(name)))
            fn = osim.PiecewiseConstantFunction()
            for k in range(0, t.size, 10):
                fn.addPoint(float(t[k]), float(max(u[k, prot.muscle_names.index(name)], 0.01)))
            ctrl.prescribeControlForActuator(name, fn)
        model.addController(ctrl)
        state = model.initSystem()
        model.equilibrateMuscles(state)
        manager = osim.Manager(model)
        manager.setIntegratorAccuracy(1e-4)
        manager.initialize(state)
        t0 = time.perf_counter()
        manager.integrate(DURATION)
        wall = time.perf_counter() - t0
        fe = model.getCoordinateSet().get("flexion").getValue(manager.getState())
    except Exception as exc:  # noqa: BLE001 - report any OpenSim failure and go on
        print(f"OpenSim baseline could not run: {type(exc).__name__}: {exc}")
        return None
    print(f"OpenSim 4.6 ({DURATION:g} s, 4 Millard muscles, 3 free DoF, accuracy 1e-4): "
          f"{wall:.2f} s wall, {DURATION / wall:,.1f}x real time (final FE {np.rad2deg(fe):.1f} deg)")
    return wall


def main() -> int:
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores")
    single = bench_single()
    batch = bench_batch()
    ref = bench_opensim()
    goals = [f"single >= 1000x real time: {'met' if DURATION / single >= 1000 else 'MISSED'}",
             f"1000-member batch < 10 s: {'met' if batch < 10 else 'MISSED'}"]
    if ref is not None:
        print(f"carpus / OpenSim speed ratio (single run): {ref / single:,.0f}x")
    print("goals: " + "; ".join(goals))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
