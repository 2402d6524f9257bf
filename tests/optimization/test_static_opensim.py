"""carpus static optimisation against OpenSim's StaticOptimization (wrist_hand_wrist6.osim)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import carpus
from carpus.dynamics.motion import motion_from_table
from carpus.geometry.kinematics import expand_coordinates
from carpus.io import read_table, table_from_arrays, write_table
from carpus.io.osim import OsimWarning
from carpus.optimization import StaticOptimizationProblem, static_optimization


def run_opensim_so(osim, model_path, motion_path, out_dir):
    so = osim.StaticOptimization()
    so.setUseModelForceSet(True)
    so.setActivationExponent(2)
    so.setUseMusclePhysiology(False)
    so.setConvergenceCriterion(1e-10)  # OpenSim's default 1e-4 leaves errors of several %
    so.setMaxIterations(1000)
    so.setStartTime(0.0)
    so.setEndTime(1.0)
    tool = osim.AnalyzeTool()
    tool.setModelFilename(str(model_path))
    tool.getAnalysisSet().cloneAndAppend(so)
    tool.setName("so")
    tool.setCoordinatesFileName(str(motion_path))
    tool.setInitialTime(0.0)
    tool.setFinalTime(1.0)
    tool.setLowpassCutoffFrequency(-1)
    tool.setResultsDir(str(out_dir))
    setup = out_dir / "setup.xml"
    out_dir.mkdir(parents=True, exist_ok=True)
    tool.printToXML(str(setup))
    osim.AnalyzeTool(str(setup)).run()
    return read_table(out_dir / "so_StaticOptimization_force.sto")


def test_matches_opensim_static_optimization(opensim_dir, tmp_path, monkeypatch):
    osim = pytest.importorskip("opensim")
    monkeypatch.chdir(tmp_path)  # OpenSim writes opensim.log into the working folder
    path = opensim_dir / "wrist_hand_wrist6.osim"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        model = carpus.load_model(str(path))
    t = np.linspace(0.0, 1.0, 201)
    q = np.tile(model.coordinate_default, (len(t), 1))
    q[:, model.coordinate("flexion")] = np.deg2rad(70.0) * np.sin(2 * np.pi * t)
    q_all, _ = expand_coordinates(model, q)  # OpenSim needs the coupled coordinates in the file
    table = table_from_arrays(t, {n: np.rad2deg(q_all[:, i]) for i, n in enumerate(model.all_coordinate_names)},
                              in_degrees=True, name="task")
    motion_path = write_table(table, tmp_path / "task.mot")
    reference = run_opensim_so(osim, path, motion_path, tmp_path / "opensim")
    ours = static_optimization(StaticOptimizationProblem(
        model=model, motion=motion_from_table(model, read_table(motion_path)), objective="activation"))
    assert ours.balance == "generalized" and np.all(ours.solved)
    # End frames differ by the splines' end conditions (OpenSim: GCV quintic; carpus: cubic).
    inner = (t >= 0.05) & (t <= 0.95)
    for name in reference.labels[1:]:
        ref = reference.column(name)
        got = ours.forces[:, model.muscle(name)]
        # measured 0.9e-4 (FCR) ... 3.3e-4 (ECU) of each muscle's peak over 5-95 %
        assert np.abs(got - ref)[inner].max() <= 2e-3 * ref.max(), name
