"""The README's agreement figures (carpus vs OpenSim 4.6, MuJoCo, closed forms), each
measured the way its test measures it, stored in ``benchmarks/results/agreement.json``.

Every row re-runs the computation of one test: the test module is imported from
``tests/`` and its own oracle helpers (OpenSim harnesses, pose grids, error measures,
fixture bodies) are called with the test's inputs, so a row and its test cannot
measure different things. Per row the results hold the quantity, the oracle, the
worst difference measured with its unit, the test (``file::function``), the test's
bound and the literal of that bound in the test's source (``bound_literal``:
``tests/test_agreement_table.py`` finds it there, and checks that each stored figure
lies within [bound / 10, bound]). A row whose oracle is missing (``opensim`` or
``mujoco`` not importable, ``../shared/data/opensim/*.osim`` absent) is stored as
``{"status": "skipped", "reason": ...}``.

What is measured (test in brackets):

1. Equilibrium fibre length and forces against OpenSim's ``equilibrateMuscles``,
   relative (forces relative to max(|F|, 1e-3 F_max)): Thelen2003, DeGrooteFregly2016,
   Millard2012 (undamped, damped), each with the paper's or non-default constants and
   with OpenSim's defaults [tests/muscles/test_opensim_muscles.py::test_matches_opensim];
   non-default properties read from an ``.osim`` file
   [tests/io/test_osim_muscles.py::test_non_default_muscles_match_opensim].
2. Path lengths and moment arms against OpenSim's ``getLength`` /
   ``computeMomentArm``: ``wrist.osim`` on the −70…70° × −20…20° grid, the ``mini_arm``
   fixture [tests/io/test_osim.py]; MoBL-ARMS 4.1 lengths and the moment arms of its
   muscles without moving points [tests/io/test_osim_mobl.py]; ``arm26.osim`` single
   cylinders, ellipsoids and TRIlong [tests/io/test_osim_wraps.py].
3. Export: ``monsabert2018`` without wraps, with ``wrap_rule="opensim"``, ``wrist.osim``,
   ``arm26.osim`` and the moving-point fixture read → written → loaded in OpenSim
   [tests/io/test_osim_write.py]; OpenSim 3.x files upgraded on read
   [tests/io/test_osim_upgrade.py]; ``scale(wrist.osim)`` against OpenSim's
   ``Model::scale`` [tests/models/test_scaling.py].
4. MuJoCo tendon lengths and moment arms of the ``write_mjcf`` export, one cylinder per
   muscle [tests/io/test_mjcf_write.py::test_mujoco_agrees_with_carpus].
5. Static optimisation against OpenSim's StaticOptimization on
   ``wrist_hand_wrist6.osim``, worst force difference over 5–95 % of the task as a
   fraction of each muscle's peak
   [tests/optimization/test_static_opensim.py::test_matches_opensim_static_optimization].
6. Forward dynamics against OpenSim's Manager on ``wrist_hand_wrist6.osim`` (flexion and
   deviation, degrees): the skeleton swinging under gravity; the Thelen2003 and
   Millard2012 variants (both integrators); the file's Schutte1993 muscles from
   carpus's and from OpenSim's initial fibres; activations under an excitation ramp
   [tests/dynamics/test_forward_opensim.py]; energy drift without muscles (closed form,
   both integrators) [tests/dynamics/test_forward.py].
7. EMG-driven calibration on OpenSim-made torque (Thelen2003 on ``wrist.osim`` paths):
   held-out 1 − R and RMSE [tests/emg/test_emg_cross_model.py].

Run: ``python benchmarks/bench_agreement.py [--only ID,...] [-o PATH]`` (about 3-4 min
on 2 shared cores, most of it the forward-dynamics and EMG rows); then
``python benchmarks/report.py`` rewrites the README's agreement table from the file.
``--only`` measures some rows and keeps the others' stored values.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest  # the test modules' importorskip: its Skipped exception is caught per row

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _timing import ROOT, machine, skipped, write_json

import carpus

TESTS = ROOT / "tests"
DATA = ROOT.parent / "shared" / "data" / "opensim"
RESULTS = ROOT / "benchmarks" / "results" / "agreement.json"
sys.path.insert(0, str(TESTS))  # tests/ is pytest's pythonpath: helpers import each other so


class Unavailable(Exception):
    """An oracle (a package or a model file) is missing: the row is skipped."""


def test_module(rel: str) -> ModuleType:
    """The test module ``tests/<rel>``, imported as pytest imports it (its folder and
    ``tests/`` on the path). A module-level ``importorskip`` becomes :class:`Unavailable`."""
    path = TESTS / rel
    folder = str(path.parent)
    if folder not in sys.path:
        sys.path.insert(0, folder)
    name = "agreement_" + rel.replace("/", "_").removesuffix(".py")
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except pytest.skip.Exception as exc:
        raise Unavailable(str(exc)) from None
    sys.modules[name] = module
    return module


def data_file(name: str) -> Path:
    path = DATA / name
    if not path.is_file():
        raise Unavailable(f"{path} not found")
    return path


def _need(module: str) -> None:
    try:
        __import__(module)
    except ImportError as exc:
        raise Unavailable(f"{module} is not importable: {exc}") from None


def _quiet_load(path: Path) -> carpus.Model:
    from carpus.io.osim import OsimWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        return carpus.load_model(str(path))


class _TmpFactory:
    """What a fixture asks of pytest's ``tmp_path_factory``: ``mktemp(name)``."""

    def __init__(self, root: Path) -> None:
        self.root = root

    def mktemp(self, name: str) -> Path:
        return Path(tempfile.mkdtemp(prefix=name, dir=self.root))


@dataclass(frozen=True, slots=True, kw_only=True)
class Row:
    """One agreement figure: what it is, its oracle, its test and how it is measured.

    ``measure(workdir)`` returns ``(worst difference, note)``, the difference in ``unit``.
    ``bound`` is the test's bound on that difference; ``bound_literal`` the number as
    written in the test's source (they differ where the test bounds a related quantity,
    e.g. R >= 0.95 for 1 - R <= 0.05). ``show_note``: the README shows the note beside
    the figure."""

    id: str
    quantity: str
    oracle: str
    unit: str
    test: str
    bound: float
    bound_literal: float
    measure: Callable[[Path], tuple[float, str]]
    show_note: bool = False


# --- 1. muscles ----------------------------------------------------------------------

_MUSCLE_NAMES = {
    "thelen2003": "Thelen2003, the paper's constants",
    "degroote2016": "DeGrooteFregly2016, compliant tendon",
    "millard2012": "Millard2012Equilibrium, undamped",
    "millard2012_damped": "Millard2012Equilibrium, damped (fibre damping 0.1)",
    "thelen2003_defaults": "Thelen2003, OpenSim 4.6's defaults",
    "degroote2016_defaults": "DeGrooteFregly2016, OpenSim 4.6's defaults",
    "millard2012_defaults": "Millard2012Equilibrium, OpenSim 4.6's defaults",
}


def _muscle_cases() -> list[tuple[str, Any, float]]:
    """The ``(kind, curves, bound)`` cases of ``test_matches_opensim``'s parametrize mark."""
    mod = test_module("muscles/test_opensim_muscles.py")
    mark = next(m for m in mod.test_matches_opensim.pytestmark if m.name == "parametrize")
    return list(mark.args[1])


def _muscle_row(kind: str, bound: float) -> Row:
    def measure(_: Path) -> tuple[float, str]:
        mod = test_module("muscles/test_opensim_muscles.py")
        curves = next(c for k, c, _ in _muscle_cases() if k == kind)
        err = mod._relative_error(mod._carpus_grid(curves), mod._opensim_grid(kind))
        return err, f"{mod.LENGTHS.size} MTU lengths × {mod.ACTIVATIONS.size} activations"

    return Row(id=f"muscle_{kind}",
               quantity=f"equilibrium fibre length and forces, {_MUSCLE_NAMES[kind]}",
               oracle="OpenSim 4.6 `equilibrateMuscles`", unit="relative",
               test="tests/muscles/test_opensim_muscles.py::test_matches_opensim",
               bound=bound, bound_literal=bound, measure=measure)


# bounds of test_matches_opensim's cases (checked against its parametrize mark below)
_MUSCLE_BOUNDS = {"thelen2003": 2.3e-7, "degroote2016": 1.6e-8, "millard2012": 1e-6,
                  "millard2012_damped": 1e-6, "thelen2003_defaults": 2.2e-7,
                  "degroote2016_defaults": 9.6e-9, "millard2012_defaults": 1e-6}


def _non_default(names: tuple[str, ...]) -> Callable[[Path], tuple[float, str]]:
    def measure(work: Path) -> tuple[float, str]:
        mod = test_module("io/test_osim_muscles.py")
        from carpus.muscles import MuscleTendonParameters

        osim = mod.osim.__wrapped__()
        path = mod.others_path.__wrapped__(osim, _TmpFactory(work))
        model = carpus.load_model(path)
        p = MuscleTendonParameters.from_model(model)
        lmt = mod._grid(p, 9)
        act = np.array([0.05, 0.2, 0.5, 0.8, 1.0])
        rigid = tuple(int(i) for i in np.flatnonzero(model.physiology.rigid_tendon))
        ref = mod._opensim_equilibrium(osim, path, lmt, act, controls=rigid)
        ours = mod._carpus_equilibrium(model, lmt, act)
        err_l = np.abs(ours[..., 0] - ref[..., 0]) / np.abs(ref[..., 0])
        err_f = np.abs(ours[..., 1:] - ref[..., 1:]) / np.maximum(np.abs(ref[..., 1:]),
                                                                  1e-3 * mod.F_MAX)
        per = {n: float(max(err_l[..., k].max(), err_f[..., k, :].max()))
               for k, n in enumerate(model.muscle_names) if n in names}
        return max(per.values()), ", ".join(f"{n} {e:.1e}" for n, e in per.items())

    return measure


# --- 2.-4. paths ---------------------------------------------------------------------

def _wrist_grid_rows() -> tuple[float, str]:
    mod = test_module("io/test_osim.py")
    _need("opensim")
    path = data_file("wrist.osim")
    model = _quiet_load(path)
    fe, dev = np.meshgrid(np.deg2rad(np.arange(-70, 71, 5)), np.deg2rad(np.arange(-20, 21, 5)))
    poses = np.tile(model.coordinate_default, (fe.size, 1))
    poses[:, model.coordinate("flexion")] = fe.ravel()
    poses[:, model.coordinate("deviation")] = dev.ravel()
    order, lengths, arms = mod.opensim_reference(path, model, poses, ["flexion", "deviation"])
    g = carpus.path_geometry(model, poses)
    cols = [model.coordinate("flexion"), model.coordinate("deviation")]
    dl = float(np.max(np.abs(g.length[:, order] - lengths)))
    da = float(np.max(np.abs(g.moment_arms[:, order][:, :, cols] - arms)))
    return max(dl, da), f"lengths {dl:.1e} m, moment arms {da:.1e} m; {len(poses)} poses"


def _mini_arm(_: Path) -> tuple[float, str]:
    mod = test_module("io/test_osim.py")
    _need("opensim")
    mini = carpus.compile(mod.read_osim(mod.FIXTURE))
    rng = np.random.default_rng(0)
    poses = np.tile(mini.coordinate_default, (40, 1))
    poses[:, 0] = rng.uniform(-1.1, 1.1, 40)
    poses[:, 1] = rng.uniform(-0.4, 0.4, 40)
    order, lengths, arms = mod.opensim_reference(mod.FIXTURE, mini, poses,
                                                 ["flexion", "thumb_abd"])
    g = carpus.path_geometry(mini, poses)
    dl = float(np.max(np.abs(g.length[:, order] - lengths)))
    da = float(np.max(np.abs(g.moment_arms[:, order][:, :, [0, 1]] - arms)))
    return max(dl, da), f"lengths {dl:.1e} m, moment arms {da:.1e} m; 40 poses"


def _mobl(arms: bool) -> Callable[[Path], tuple[float, str]]:
    def measure(_: Path) -> tuple[float, str]:
        mod = test_module("io/test_osim_mobl.py")
        _need("opensim")
        from carpus.io.osim import OsimWarning
        from carpus.spec import MovingPathPointSpec

        path = data_file("MOBL_ARMS_41.osim")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OsimWarning)
            spec = mod.read_osim(path)
        model = carpus.compile(spec)
        if not arms:
            poses = mod._poses(model, mod.N_LENGTH_POSES)
            ref, _ = mod._opensim(path, model, poses, with_arms=False)
            return (float(np.max(np.abs(carpus.length(model, poses) - ref))),
                    f"{model.n_muscles} muscles × {len(poses)} poses")
        poses = mod._poses(model, mod.N_ARM_POSES, seed=1)
        _, ref_arm = mod._opensim(path, model, poses, with_arms=True)
        g = carpus.path_geometry(model, poses)
        moving = {m.name for m in spec.muscles
                  if any(isinstance(p, MovingPathPointSpec) for p in m.path.points)}
        exact = [model.muscle(n) for n in model.muscle_names if n not in moving]
        return (float(np.max(np.abs(g.moment_arms[:, exact] - ref_arm[:, exact]))),
                f"{len(exact)} muscles without moving points, tori included, × {len(poses)} poses")

    return measure


def _arm26_wraps(names: tuple[str, ...]) -> Callable[[Path], tuple[float, str]]:
    def measure(_: Path) -> tuple[float, str]:
        mod = test_module("io/test_osim_wraps.py")
        _need("opensim")
        path = data_file("arm26.osim")
        model = mod.load(path)
        poses = mod.grid(model)
        lengths, arms = mod.opensim_paths(path, poses, list(names))
        g = carpus.path_geometry(model, poses)
        cols = [model.muscle(n) for n in names]
        dl = np.max(np.abs(g.length[:, cols] - lengths), axis=0)
        da = np.max(np.abs(g.moment_arms[:, cols] - arms), axis=(0, 2))
        per = ", ".join(f"{n} {max(a, b):.1e}" for n, a, b in zip(names, dl, da, strict=True))
        return float(max(dl.max(), da.max())), f"{len(poses)} poses; {per} m"

    return measure


def _export(case: str) -> Callable[[Path], tuple[float, str]]:
    def measure(work: Path) -> tuple[float, str]:
        mod = test_module("io/test_osim_write.py")
        _need("opensim")
        from carpus.models import model_spec

        if case == "monsabert":
            spec = mod.without_wraps(model_spec("monsabert2018"))
            path = mod.write(spec, work / "monsabert2018.osim")
            model, coords = carpus.compile(spec), ["flexion", "deviation"]
            poses = mod.wrist_grid(model)
            lengths, arms = mod.opensim_geometry(path, model, poses, coords)
        elif case == "monsabert_opensim_rules":
            spec = model_spec("monsabert2018", wrap_rule="opensim")
            path = mod.write(spec, work / "monsabert2018_wraps.osim")
            model, coords = carpus.compile(spec), ["flexion", "deviation"]
            poses = mod.wrist_grid(model)
            lengths, arms = mod.opensim_geometry(path, model, poses, coords)
        elif case == "wrist":
            first = mod.read(data_file("wrist.osim"))
            path = mod.write(first, work / "wrist_again.osim")
            model, coords = carpus.compile(first), ["flexion", "deviation"]
            poses = mod.wrist_grid(model)
            lengths, arms = mod.opensim_geometry(path, model, poses, coords)
        elif case == "arm26":
            spec = mod.read(data_file("arm26.osim"))
            path = mod.write(spec, work / "arm26_again.osim")
            model = carpus.compile(spec)
            lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
            a, b = np.meshgrid(np.linspace(lo[0], hi[0], 9), np.linspace(lo[1], hi[1], 9),
                               indexing="ij")
            poses = np.stack([a.ravel(), b.ravel()], axis=-1)
            coords = list(model.coordinate_names)
            lengths, arms = mod.opensim_geometry(path, model, poses, coords)
        else:
            raise ValueError(case)
        dl, da = mod.gap(model, poses, lengths, arms, coords)
        return max(dl, da), f"lengths {dl:.1e} m, moment arms {da:.1e} m; {len(poses)} poses"

    return measure


def _moving_points(work: Path) -> tuple[float, str]:
    """``test_moving_points_survive_a_round_trip_in_opensim``: OpenSim on the written file
    against OpenSim on the original."""
    mod = test_module("io/test_osim_write.py")
    _need("opensim")
    original = TESTS / "io" / "fixtures" / "moving_point.osim"
    spec = mod.read(original)
    path = mod.write(spec, work / "moving_again.osim")
    model = carpus.compile(spec)
    rng = np.random.default_rng(0)
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    poses = lo + (hi - lo) * rng.random((30, len(model.coordinate_names)))
    coords = list(model.coordinate_names)
    l0, r0 = mod.opensim_geometry(original, model, poses, coords)
    l1, r1 = mod.opensim_geometry(path, model, poses, coords)
    dl, da = float(np.max(np.abs(l1 - l0))), float(np.max(np.abs(r1 - r0)))
    return max(dl, da), f"lengths {dl:.1e} m, moment arms {da:.1e} m; {len(poses)} poses"


def _v3_upgrade(what: str) -> Callable[[Path], tuple[float, str]]:
    """``test_lengths_and_moment_arms_match_opensim`` of the 3.x upgrade, its three cases:
    ``what`` "geometry" (lengths and moment arms, TRI's sliding column aside) or "sliding"
    (that column against OpenSim's own -dL/dq)."""

    def measure(work: Path) -> tuple[float, str]:
        mod = test_module("io/test_osim_upgrade.py")
        _need("opensim")
        per = {}
        for case in mod.CASES:
            tmp = Path(tempfile.mkdtemp(prefix=case, dir=work))
            here = os.getcwd()
            os.chdir(tmp)  # OpenSim moves into the model's folder while it loads
            try:
                err = mod.upgrade_errors(tmp, case)
            finally:
                os.chdir(here)
            if what == "sliding":
                if "sliding" in err:
                    per[case] = err["sliding"]
            else:
                per[case] = max(err["length"], err["arms"])
        return max(per.values()), ", ".join(f"{k} {v:.1e} m" for k, v in per.items())

    return measure


def _scaling(work: Path) -> tuple[float, str]:
    """``test_wrist_matches_opensim_scale_tool``, both values of ``preserve``."""
    mod = test_module("models/test_scaling.py")
    _need("opensim")
    src = data_file("wrist.osim")
    worst, fibres = 0.0, 0.0
    for preserve in (True, False):
        theirs = carpus.compile(mod.read(mod.opensim_scaled(
            src, work / f"scaled_{preserve}.osim", mod.WRIST_FACTORS, preserve)))
        ours = carpus.compile(mod.scale(mod.read(src), mod.WRIST_FACTORS,
                                        preserve_mass_distribution=preserve))
        q = mod.grid(ours)
        g1, g2 = carpus.path_geometry(ours, q), carpus.path_geometry(theirs, q)
        worst = max(worst, float(np.max(np.abs(g1.length - g2.length))),
                    float(np.max(np.abs(g1.moment_arms - g2.moment_arms))))
        fibres = max(fibres,
                     float(np.max(np.abs(ours.optimal_fiber_length - theirs.optimal_fiber_length))),
                     float(np.max(np.abs(ours.tendon_slack_length - theirs.tendon_slack_length))))
    return worst, f"l_opt and l_ts {fibres:.1e} m (bound 1e-15 m); {len(q)} poses"


def _mujoco(_: Path) -> tuple[float, str]:
    mod = test_module("io/test_mjcf_write.py")
    _need("mujoco")
    worst, parts = 0.0, []
    for suffix in (None, "_flex", "_ext"):
        spec = mod.one_cylinder(suffix)
        model = carpus.compile(spec)
        rng = np.random.default_rng(1)
        lo, hi = np.deg2rad([-70.0, -20.0]), np.deg2rad([70.0, 20.0])
        poses = lo + (hi - lo) * rng.random((300, model.n_dof))
        lengths, arms = mod.mujoco_geometry(mod.mjcf_document(spec), model, poses)
        g = carpus.path_geometry(model, poses)
        e = float(max(np.max(np.abs(g.length - lengths)), np.max(np.abs(g.moment_arms - arms))))
        worst = max(worst, e)
        parts.append(f"{suffix or 'no wrap'} {e:.1e}")
    return worst, "300 poses each; " + ", ".join(parts) + " m"


# --- 5. static optimisation ----------------------------------------------------------

def _static_opt(work: Path) -> tuple[float, str]:
    mod = test_module("optimization/test_static_opensim.py")
    _need("opensim")
    import opensim as osim

    from carpus.dynamics.motion import motion_from_table
    from carpus.geometry.kinematics import expand_coordinates
    from carpus.io import read_table, table_from_arrays, write_table
    from carpus.optimization import StaticOptimizationProblem, static_optimization

    path = data_file("wrist_hand_wrist6.osim")
    model = _quiet_load(path)
    t = np.linspace(0.0, 1.0, 201)
    q = np.tile(model.coordinate_default, (len(t), 1))
    q[:, model.coordinate("flexion")] = np.deg2rad(70.0) * np.sin(2 * np.pi * t)
    q_all, _ = expand_coordinates(model, q)
    table = table_from_arrays(t, {n: np.rad2deg(q_all[:, i])
                                  for i, n in enumerate(model.all_coordinate_names)},
                              in_degrees=True, name="task")
    motion_path = write_table(table, work / "task.mot")
    reference = mod.run_opensim_so(osim, path, motion_path, work / "opensim_so")
    ours = static_optimization(StaticOptimizationProblem(
        model=model, motion=motion_from_table(model, read_table(motion_path)),
        objective="activation"))
    inner = (t >= 0.05) & (t <= 0.95)
    per = {}
    for name in reference.labels[1:]:
        ref = reference.column(name)
        got = ours.forces[:, model.muscle(name)]
        per[name] = float(np.abs(got - ref)[inner].max() / ref.max())
    worst = max(per, key=per.get)
    best = min(per, key=per.get)
    return per[worst], (f"{len(per)} muscles, {int(inner.sum())} frames; {best} {per[best]:.1e} "
                        f"… {worst} {per[worst]:.1e} of its peak")


# --- 6. forward dynamics -------------------------------------------------------------

def _fwd_module() -> ModuleType:
    return test_module("dynamics/test_forward_opensim.py")


def _skeleton(_: Path) -> tuple[float, str]:
    mod = _fwd_module()
    from dynamics.opensim_forward import opensim_forward

    wrist6 = data_file("wrist_hand_wrist6.osim")
    ref = opensim_forward(wrist6, excitations={}, remove_muscles=True,
                          q0_deg={"flexion": 30, "deviation": 10}, accuracy=1e-10)
    spec = carpus.read_osim(wrist6)
    spec.muscles = []
    model = carpus.compile(spec)
    q0 = np.array(model.coordinate_default)
    q0[model.coordinate("flexion")] = np.deg2rad(30)
    q0[model.coordinate("deviation")] = np.deg2rad(10)
    r = mod.simulate(model, None, (0.0, 1.0), carpus.State(q=q0, qdot=np.zeros(model.n_dof)),
                     settings=mod.TIGHT)
    err = float(np.abs(mod._flexion_deviation(model, r, ref.coordinate_names) - ref.q).max())
    return err, f"1 s from flexion 30°, deviation 10°; swing {np.ptp(ref.q[:, 1]):.0f}°"


def _muscle_driven(muscle_class: str) -> Callable[[Path], tuple[float, str]]:
    def measure(work: Path) -> tuple[float, str]:
        mod = _fwd_module()
        from dynamics.opensim_forward import opensim_forward

        ref = opensim_forward(data_file("wrist_hand_wrist6.osim"), excitations=mod.JOB,
                              accuracy=1e-8, muscle_class=muscle_class, workdir=work)
        model = carpus.load_model(str(ref.model_file))
        ctl = mod.ConstantControls(values=mod.JOB, default=0.01)
        errs = {}
        for s in (mod.TIGHT, mod.TIGHT_IMPLICIT):
            r = mod.simulate(model, ctl, (0.0, 1.0), settings=s)
            if not r.ok:
                raise RuntimeError(f"{muscle_class} {r.method}: {r.message}")
            errs[r.method] = float(np.abs(mod._flexion_deviation(model, r, ref.coordinate_names)
                                          - ref.q).max())
        return max(errs.values()), ", ".join(f"{k} {v:.1e}°" for k, v in errs.items())

    return measure


def _schutte(from_opensim_fibres: bool) -> Callable[[Path], tuple[float, str]]:
    def measure(_: Path) -> tuple[float, str]:
        mod = _fwd_module()
        from dynamics.opensim_forward import opensim_forward

        wrist6 = data_file("wrist_hand_wrist6.osim")
        ref = opensim_forward(wrist6, excitations=mod.JOB, accuracy=1e-8)
        model = carpus.load_model(str(wrist6))
        ctl = mod.ConstantControls(values=mod.JOB, default=0.01)
        x0 = None
        if from_opensim_fibres:
            x0 = carpus.State(q=np.array(model.coordinate_default), qdot=np.zeros(model.n_dof),
                              activation=ref.activation[0], fiber_length=ref.fiber_length[0])
        r = mod.simulate(model, ctl, (0.0, 1.0), x0, settings=mod.TIGHT)
        err = float(np.abs(mod._flexion_deviation(model, r, ref.coordinate_names) - ref.q).max())
        return err, "1 s, 0.2 on ECRB and FCU, 0.01 elsewhere"

    return measure


def _ramp(_: Path) -> tuple[float, str]:
    """The body of ``test_activation_dynamics_over_an_excitation_ramp``, both classes."""
    mod = _fwd_module()
    osim = mod.osim
    from dynamics.opensim_forward import write_muscle_variant

    wrist6 = data_file("wrist_hand_wrist6.osim")
    per = {}
    with tempfile.TemporaryDirectory() as tmp:
        for muscle_class in ("Thelen2003Muscle", "Millard2012EquilibriumMuscle"):
            path = write_muscle_variant(wrist6, muscle_class, Path(tmp) / f"{muscle_class}.osim")
            knots_t = [0.0, 0.10, 0.12, 0.4]
            knots_u = [0.01, 0.01, 0.6, 0.6]
            om = osim.Model(str(path))
            ctrl = osim.PrescribedController()
            muscles = [om.getMuscles().get(i) for i in range(om.getMuscles().getSize())]
            for mus in muscles:
                ctrl.addActuator(mus)
                if mus.getName() == "ECRB":
                    f = osim.PiecewiseLinearFunction()
                    for t, u in zip(knots_t, knots_u, strict=True):
                        f.addPoint(t, u)
                    ctrl.prescribeControlForActuator("ECRB", f)
                else:
                    ctrl.prescribeControlForActuator(mus.getName(), osim.Constant(0.01))
            om.addController(ctrl)
            state = om.initSystem()
            for mus in muscles:
                mus.setActivation(state, 0.01)
            om.equilibrateMuscles(state)
            manager = osim.Manager(om)
            manager.setIntegratorAccuracy(1e-10)
            manager.initialize(state)
            times = np.arange(1, 9) * 0.05
            ref_act = []
            for t in times:
                state = manager.integrate(float(t))
                om.realizeVelocity(state)
                ref_act.append([m.getActivation(state) for m in muscles])
            model = carpus.load_model(str(path))
            table = mod.TableControls(time=knots_t, values=np.array(knots_u)[:, None],
                                      names=("ECRB",), default=0.01)
            r = mod.simulate(model, table, (0.0, 0.4), settings=mod.TIGHT,
                             t_out=np.concatenate([[0], times]))
            per[muscle_class] = float(np.abs(r.activation[0, 1:] - np.array(ref_act)).max())
    return max(per.values()), ", ".join(f"{k.removesuffix('Muscle')} {v:.1e}"
                                        for k, v in per.items())


def _energy(_: Path) -> tuple[float, str]:
    mod = test_module("dynamics/test_forward.py")
    skeleton = mod.skeleton_only.__wrapped__()
    per = {}
    for name, settings in (("dopri5", mod.TIGHT), ("radau5", mod.TIGHT_IMPLICIT)):
        x0 = carpus.State(q=np.deg2rad([40.0, 10.0]), qdot=np.array([1.0, -2.0]))
        r = mod.simulate(skeleton, None, (0.0, 2.0), x0, settings=settings)
        e = mod._energy(skeleton, r.q[0], r.qdot[0])
        per[name] = float(np.abs(e - e[0]).max())
    return max(per.values()), "2 s swing; " + ", ".join(f"{k} {v:.1e} J" for k, v in per.items())


# --- 7. EMG-driven torque ------------------------------------------------------------

_CROSS: dict[str, Any] = {}


def _cross() -> tuple[ModuleType, dict[str, Any]]:
    mod = test_module("emg/test_emg_cross_model.py")
    if not _CROSS:
        data_file("wrist.osim")
        _CROSS.update(mod.cross.__wrapped__(DATA))  # the fixture's body, opensim_dir = DATA
    return mod, _CROSS


def _emg(what: str) -> Callable[[Path], tuple[float, str]]:
    def measure(_: Path) -> tuple[float, str]:
        mod, cross = _cross()
        model, trials = cross["model"], cross["trials"]
        held = [tr for i, tr in enumerate(trials) if i not in mod.CALIBRATION]
        evs = [model.evaluate(tr) for tr in held]
        if what == "r":
            return max(1.0 - ev.r for ev in evs), ", ".join(
                f"{tr.name} R {ev.r:.4f}" for tr, ev in zip(held, evs, strict=True))
        return max(ev.rmse for ev in evs), ", ".join(
            f"{tr.name} {ev.rmse:.3f} N m" for tr, ev in zip(held, evs, strict=True))

    return measure


# --- the table -------------------------------------------------------------------------

def rows() -> list[Row]:
    """Every agreement row, in the README's order."""
    out = [_muscle_row(k, b) for k, b in _MUSCLE_BOUNDS.items()]
    om = "tests/io/test_osim_muscles.py::test_non_default_muscles_match_opensim"
    out += [
        Row(id="muscle_osim_non_default", quantity="equilibrium fibre length and forces, "
            "Thelen2003 / Millard2012 (undamped, damped) with non-default properties read "
            "from an `.osim` file", oracle="OpenSim 4.6 `equilibrateMuscles`", unit="relative",
            test=om, bound=1e-6, bound_literal=1e-6,
            measure=_non_default(("thelen", "millard", "millard_damped"))),
        Row(id="muscle_osim_non_default_degroote", quantity="the same, DeGrooteFregly2016",
            oracle="OpenSim 4.6 `equilibrateMuscles`", unit="relative", test=om, bound=1.7e-8,
            bound_literal=1.7e-8, measure=_non_default(("degroote",))),
    ]
    io, wr = "tests/io/test_osim.py::", "tests/io/test_osim_write.py::"
    get = "OpenSim 4.6 `getLength`, `computeMomentArm`"
    out += [
        Row(id="paths_wrist_osim", quantity="`wrist.osim` lengths and moment arms (flexion, "
            "deviation), −70…70° × −20…20° step 5°, 25 muscles", oracle=get, unit="m",
            test=io + "test_wrist_osim_matches_opensim_on_the_issue_grid", bound=1e-10,
            bound_literal=1e-10, measure=lambda _: _wrist_grid_rows()),
        Row(id="paths_mini_arm", quantity="`mini_arm.osim` fixture (every joint type, a "
            "coupler, conditional points) lengths and moment arms", oracle=get, unit="m",
            test=io + "test_fixture_matches_opensim", bound=4e-10, bound_literal=4e-10,
            measure=_mini_arm),
        Row(id="paths_mobl_lengths", quantity="MoBL-ARMS 4.1 lengths, 50 muscles (11 tori, "
            "13 couplers), 100 random poses", oracle="OpenSim 4.6 `getLength`", unit="m",
            test="tests/io/test_osim_mobl.py::test_mobl_lengths_match_opensim_for_every_muscle",
            bound=5e-10, bound_literal=5e-10, measure=_mobl(False)),
        Row(id="paths_mobl_moment_arms", quantity="MoBL-ARMS 4.1 moment arms of the 33 "
            "muscles without moving points", oracle="OpenSim 4.6 `computeMomentArm`", unit="m",
            test="tests/io/test_osim_mobl.py::"
                 "test_mobl_moment_arms_match_opensim_where_its_formula_is_exact",
            bound=5e-13, bound_literal=5e-13, measure=_mobl(True)),
        Row(id="paths_arm26_cylinders", quantity="`arm26.osim` single-cylinder muscles "
            "(TRIlat, TRImed, BRA) and BICshort, 13 × 13 grid", oracle=get, unit="m",
            test="tests/io/test_osim_wraps.py::test_arm26_single_cylinder_muscles_match_opensim",
            bound=9e-15, bound_literal=9e-15,
            measure=_arm26_wraps(("TRIlat", "TRImed", "BRA", "BICshort"))),
        Row(id="paths_arm26_ellipsoids", quantity="`arm26.osim` BIClong (ellipsoid) and "
            "TRIlong (two cylinders and an ellipsoid)", oracle=get, unit="m",
            test="tests/io/test_osim_wraps.py::test_arm26_ellipsoid_muscles_match_opensim",
            bound=1e-14, bound_literal=1e-14, measure=_arm26_wraps(("BIClong", "TRIlong"))),
        Row(id="export_monsabert", quantity="`monsabert2018` written with `write_osim` "
            "(without wraps), loaded in OpenSim", oracle=get, unit="m",
            test=wr + "test_monsabert_without_wraps_matches_opensim", bound=1e-15,
            bound_literal=1e-15, measure=_export("monsabert")),
        Row(id="export_monsabert_opensim_rules", quantity="`monsabert2018` with "
            "`wrap_rule=\"opensim\"` (14 `WrapCylinder`s), written and loaded in OpenSim",
            oracle=get, unit="m",
            test=wr + "test_monsabert_with_opensim_rules_matches_its_export_in_opensim",
            bound=4e-13, bound_literal=4e-13, measure=_export("monsabert_opensim_rules")),
        Row(id="export_wrist_round_trip", quantity="`wrist.osim` read → written → loaded in "
            "OpenSim", oracle=get, unit="m", test=wr + "test_wrist_osim_round_trip",
            bound=1e-10, bound_literal=1e-10, measure=_export("wrist")),
        Row(id="export_arm26_round_trip", quantity="`arm26.osim` (cylinders, ellipsoids, "
            "quadrants, PathWrap ranges) read → written → loaded in OpenSim", oracle=get,
            unit="m", test=wr + "test_arm26_wraps_survive_a_round_trip_in_opensim",
            bound=1.5e-14, bound_literal=1.5e-14, measure=_export("arm26")),
        Row(id="export_moving_points_round_trip", quantity="`moving_point.osim` fixture "
            "read → written (as `MovingPathPoint`s) → loaded in OpenSim",
            oracle="OpenSim 4.6 on the original file", unit="m",
            test=wr + "test_moving_points_survive_a_round_trip_in_opensim", bound=2e-15,
            bound_literal=2e-15, measure=_moving_points),
        Row(id="osim_v3_upgrade", quantity="OpenSim 3.x files (Version 30000: `mini_arm`, "
            "its elbow reversed, a reversed chain) upgraded on read: lengths and moment arms "
            "(TRI's sliding column aside)",
            oracle="OpenSim 4.6 loading the same 3.x files", unit="m",
            test="tests/io/test_osim_upgrade.py::test_lengths_and_moment_arms_match_opensim",
            bound=5e-15, bound_literal=5e-15, measure=_v3_upgrade("geometry")),
        Row(id="osim_v3_upgrade_sliding", quantity="the same, TRI's moving insertion beside "
            "the elbow cylinder, about elbow_flex",
            oracle="OpenSim 4.6 −dL/dq over a slide coordinate", unit="m",
            test="tests/io/test_osim_upgrade.py::test_lengths_and_moment_arms_match_opensim",
            bound=1e-9, bound_literal=1e-9, measure=_v3_upgrade("sliding")),
        Row(id="scale_wrist", quantity="`scale(wrist.osim)` (per-body factors, mass "
            "distribution kept or not): lengths and moment arms on the grid",
            oracle="OpenSim 4.6 `Model::scale` (what ScaleTool calls)", unit="m",
            test="tests/models/test_scaling.py::test_wrist_matches_opensim_scale_tool",
            bound=1e-15, bound_literal=1e-15, measure=_scaling),
        Row(id="mujoco_tendons", quantity="`write_mjcf` export of `monsabert2018`, one "
            "cylinder per muscle (or none): tendon lengths and moment arms, FE −70…70°, "
            "RUD −20…20°", oracle="MuJoCo `mj_fwdPosition` (`ten_length`, `ten_J`)", unit="m",
            test="tests/io/test_mjcf_write.py::test_mujoco_agrees_with_carpus", bound=2e-15,
            bound_literal=2e-15, measure=_mujoco),
        Row(id="static_opt_wrist6", quantity="static optimisation, `wrist_hand_wrist6.osim` "
            "(6 muscles, Σa², 70° flexion sine, 201 frames), muscle forces over 5–95 %",
            oracle="OpenSim 4.6 StaticOptimization (convergence 1e-10)", unit="of peak",
            test="tests/optimization/test_static_opensim.py::"
                 "test_matches_opensim_static_optimization",
            bound=2e-3, bound_literal=2e-3, measure=_static_opt),
    ]
    fw = "tests/dynamics/test_forward_opensim.py::"
    man = "OpenSim 4.6 `Manager`"
    job = "0.2 on ECRB and FCU, 0.01 elsewhere, 1 s from rest"
    out += [
        Row(id="forward_skeleton", quantity="forward dynamics, `wrist_hand_wrist6.osim` "
            "skeleton swinging under gravity, flexion and deviation",
            oracle=man + " (accuracy 1e-10)", unit="deg",
            test=fw + "test_skeleton_matches_opensim_manager", bound=4e-5, bound_literal=4e-5,
            measure=_skeleton),
        Row(id="forward_thelen", quantity=f"forward dynamics, Thelen2003 variant ({job}), "
            "DP5 and Radau IIA", oracle=man + " (accuracy 1e-8)", unit="deg",
            test=fw + "test_muscle_driven_wrist_matches_opensim_manager", bound=5e-5,
            bound_literal=5e-5, measure=_muscle_driven("Thelen2003Muscle")),
        Row(id="forward_millard", quantity="forward dynamics, Millard2012 variant, the same "
            "job", oracle=man + " (accuracy 1e-8)", unit="deg",
            test=fw + "test_muscle_driven_wrist_matches_opensim_manager", bound=1.5e-5,
            bound_literal=1.5e-5, measure=_muscle_driven("Millard2012EquilibriumMuscle")),
        Row(id="forward_schutte", quantity="forward dynamics, the file's Schutte1993 muscles, "
            "the same job (OpenSim's equilibrium stops at 0.01 N)",
            oracle=man + " (accuracy 1e-8)", unit="deg",
            test=fw + "test_schutte_wrist_matches_opensim_manager", bound=0.01,
            bound_literal=0.01, measure=_schutte(False)),
        Row(id="forward_schutte_opensim_fibres", quantity="the same, from OpenSim's own "
            "initial fibre lengths", oracle=man + " (accuracy 1e-8)", unit="deg",
            test=fw + "test_schutte_wrist_matches_opensim_manager", bound=1.2e-4,
            bound_literal=1.2e-4, measure=_schutte(True)),
        Row(id="forward_activation_ramp", quantity="activations under an ECRB excitation "
            "ramp 0.01 → 0.6, Thelen2003 and Millard2012", oracle=man + " (accuracy 1e-10)",
            unit="", test=fw + "test_activation_dynamics_over_an_excitation_ramp", bound=9e-10,
            bound_literal=9e-10, measure=_ramp),
        Row(id="forward_energy", quantity="energy drift, Monsabert skeleton without muscles, "
            "DP5 and Radau IIA at rtol 1e-10", oracle="energy conservation (closed form)",
            unit="J", test="tests/dynamics/test_forward.py::"
                            "test_energy_is_conserved_without_muscles",
            bound=9e-10, bound_literal=9e-10, measure=_energy),
    ]
    cm = "tests/emg/test_emg_cross_model.py::test_held_out_torque_of_another_model_family"
    emg_oracle = ("torque OpenSim 4.6 made (Thelen2003 on `wrist.osim` paths, 40 ms delay, "
                  "2 % coloured noise, offset)")
    out += [
        Row(id="emg_cross_model_r", quantity="EMG-driven torque, calibrated on 2 trials: "
            "1 − R on the 2 held-out trials", oracle=emg_oracle, unit="", test=cm,
            bound=1.0 - 0.955, bound_literal=0.955, measure=_emg("r"), show_note=True),
        Row(id="emg_cross_model_rmse", quantity="the same: RMSE on the held-out trials "
            "(peak-to-peak 3.7 N m)", oracle=emg_oracle, unit="N m", test=cm, bound=0.5,
            bound_literal=0.5, measure=_emg("rmse"), show_note=True),
    ]
    return out


def measure_row(row: Row, work: Path) -> dict[str, Any]:
    """The stored record of one row: its description, and the figure or why it is missing."""
    rec: dict[str, Any] = {"id": row.id, "quantity": row.quantity, "oracle": row.oracle,
                           "unit": row.unit, "test": row.test, "bound": row.bound,
                           "bound_literal": row.bound_literal, "show_note": row.show_note}
    t0 = time.perf_counter()
    try:
        value, note = row.measure(work)
    except Unavailable as exc:
        rec["measured"] = skipped(str(exc))
        return rec
    except pytest.skip.Exception as exc:
        rec["measured"] = skipped(str(exc))
        return rec
    except Exception as exc:  # noqa: BLE001 - a row that fails is stored as failed, not lost
        rec["measured"] = {"status": "failed", "reason": f"{type(exc).__name__}: {exc}"}
        return rec
    rec["measured"] = float(value)
    rec["note"] = note
    rec["ratio_bound_over_measured"] = (row.bound / value if value > 0 else None)
    rec["seconds"] = round(time.perf_counter() - t0, 2)
    return rec


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="comma-separated row ids")
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    all_rows = rows()
    cases = {k: b for k, _, b in _safe_muscle_cases()}
    for k, b in cases.items():  # the bounds above are the test's own
        if _MUSCLE_BOUNDS.get(k) != b:
            raise SystemExit(f"test_matches_opensim's bound for {k} is {b}, here "
                             f"{_MUSCLE_BOUNDS.get(k)}: update _MUSCLE_BOUNDS")
    only = {s for s in args.only.split(",") if s}
    unknown = only - {r.id for r in all_rows}
    if unknown:
        raise SystemExit(f"unknown row ids: {sorted(unknown)}")
    old = {}
    if only and args.output.is_file():
        old = {r["id"]: r for r in json.loads(args.output.read_text())["rows"]}
    info = machine()
    cwd = os.getcwd()
    records = []
    with tempfile.TemporaryDirectory(prefix="carpus-agreement-") as tmp:
        os.chdir(tmp)  # OpenSim writes opensim.log into the working folder
        try:
            for row in all_rows:
                if only and row.id not in only:
                    if row.id in old:
                        records.append(old[row.id])
                    continue
                work = Path(tempfile.mkdtemp(prefix=row.id, dir=tmp))
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    rec = measure_row(row, work)
                rec["commit"] = info.get("commit")
                rec["src_modified_files"] = info.get("src_modified_files")
                m = rec["measured"]
                shown = (f"{m:.2e} {row.unit}".rstrip() if isinstance(m, float)
                         else f"skipped: {m['reason']}")
                print(f"{row.id:36s} {shown:24s} bound {row.bound:.1e}  "
                      f"{rec.get('seconds', 0):6.1f} s", flush=True)
                records.append(rec)
        finally:
            os.chdir(cwd)
    info["load_average_end"] = list(os.getloadavg())
    write_json({"benchmark": "agreement", "machine": info, "rows": records}, args.output)
    print(f"wrote {args.output}")
    return 0


def _safe_muscle_cases() -> list[tuple[str, Any, float]]:
    try:
        return _muscle_cases()
    except Unavailable:
        return []


if __name__ == "__main__":
    sys.exit(main())
