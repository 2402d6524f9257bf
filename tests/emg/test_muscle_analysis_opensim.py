"""The MuscleAnalysis reader on files OpenSim's own AnalyzeTool wrote (not carpus's writer).

OpenSim 4.6 runs a MuscleAnalysis of ``wrist.osim`` over a motion that the test writes;
carpus reads ``*_MuscleAnalysis_Length.sto`` and ``*_MomentArm_flexion.sto`` and
compares them with its own lengths and moment arms of the same model and motion.
"""

from __future__ import annotations

import numpy as np
import pytest

import carpus
from carpus.emg.mtu_kinematics import read_muscle_analysis
from carpus.io.tables import table_from_arrays, write_table

osim = pytest.importorskip("opensim")


def test_reads_opensim_muscle_analysis_output(opensim_dir, tmp_path):
    src = str(opensim_dir / "wrist.osim")
    model = carpus.load_model(src)
    t = np.linspace(0.0, 1.0, 21)
    cols = {c: np.full_like(t, np.rad2deg(model.coordinate_default[model.coordinate(c)]))
            for c in model.coordinate_names}
    cols["flexion"] = 60.0 * np.sin(2 * np.pi * t)
    cols["deviation"] = 15.0 * np.cos(2 * np.pi * t) - 5.0
    motion = write_table(table_from_arrays(t, cols, name="motion", in_degrees=True),
                         tmp_path / "motion.mot")
    results = tmp_path / "results"
    results.mkdir()
    tool = osim.AnalyzeTool()
    tool.setName("trial")
    tool.setModelFilename(src)
    tool.setCoordinatesFileName(str(motion))
    tool.setLowpassCutoffFrequency(-1)
    tool.setInitialTime(0.0)
    tool.setFinalTime(1.0)
    tool.setResultsDir(str(results))
    analysis = osim.MuscleAnalysis()
    analysis.setComputeMoments(True)
    coords = osim.ArrayStr()
    coords.append("flexion")
    analysis.setCoordinates(coords)
    tool.getAnalysisSet().cloneAndAppend(analysis)
    tool.printToXML(str(tmp_path / "setup.xml"))
    assert osim.AnalyzeTool(str(tmp_path / "setup.xml")).run()

    kin = read_muscle_analysis(results / "trial_MuscleAnalysis_Length.sto",
                               results / "trial_MuscleAnalysis_MomentArm_flexion.sto")
    assert len(kin.muscles) == model.n_muscles and kin.length.shape == (t.size, 25)
    np.testing.assert_allclose(kin.time, t, rtol=0, atol=1e-12)
    q = np.zeros((t.size, model.n_dof))
    for c in model.coordinate_names:
        q[:, model.coordinate(c)] = np.deg2rad(cols[c])
    idx = [model.muscle(n) for n in kin.muscles]
    lengths = carpus.length(model, q)[:, idx]
    arms = carpus.moment_arms(model, q)[:, idx, model.coordinate("flexion")]
    # measured 5.0e-9 m for both: the 8 significant digits OpenSim prints in .sto files
    np.testing.assert_allclose(kin.length, lengths, rtol=0, atol=5e-8)
    np.testing.assert_allclose(kin.moment_arm, arms, rtol=0, atol=5e-8)
    assert np.ptp(kin.moment_arm, axis=0).max() > 5e-3  # the motion really moves the arms


def test_participant_with_opensim_muscle_names(opensim_dir, tmp_path):
    """A participant folder whose MuscleAnalysis files OpenSim wrote for wrist.osim (muscle
    names ``ECU_pre-surgery``, ``PL``): ``model_muscles`` maps the MTUs onto those columns,
    and the trial's kinematics are OpenSim's numbers (exactly as read from the files)."""
    import json

    from carpus.emg import load_subject

    src = str(opensim_dir / "wrist.osim")
    t = np.linspace(0.0, 1.0, 21)
    flexion = 50.0 * np.sin(2 * np.pi * t)
    motion = write_table(table_from_arrays(t, {"flexion": flexion, "deviation": 0.0 * t},
                                           name="motion", in_degrees=True),
                         tmp_path / "motion.mot")
    tool = osim.AnalyzeTool()
    tool.setName("trial1")
    tool.setModelFilename(src)
    tool.setCoordinatesFileName(str(motion))
    tool.setLowpassCutoffFrequency(-1)
    tool.setInitialTime(0.0)
    tool.setFinalTime(1.0)
    tool.setResultsDir(str(tmp_path))
    analysis = osim.MuscleAnalysis()
    analysis.setComputeMoments(True)
    coords = osim.ArrayStr()
    coords.append("flexion")
    analysis.setCoordinates(coords)
    tool.getAnalysisSet().cloneAndAppend(analysis)
    tool.printToXML(str(tmp_path / "setup.xml"))
    assert osim.AnalyzeTool(str(tmp_path / "setup.xml")).run()
    write_table(table_from_arrays(t, {"flexion": flexion}, name="angle", in_degrees=True),
                tmp_path / "trial1_angle.mot")
    write_table(table_from_arrays(t, {"torque": np.sin(2 * np.pi * t)}, name="torque",
                                  in_degrees=False), tmp_path / "trial1_torque.sto")
    write_table(table_from_arrays(t, {"CST_FLE": 0.2 + 0 * t, "CST_EXT": 0.1 + 0 * t},
                                  name="excitation", in_degrees=False),
                tmp_path / "trial1_excitation.sto")
    info = {"model_rate_hz": 20.0, "trials": ["trial1"],
            "groups": {"CST_FLE": ["FCR", "FCU", "FDSR"], "CST_EXT": ["ECRL", "ECRB", "ECU"]},
            "model_muscles": {"ECU": "ECU_pre-surgery", "FDSR": "PL"}}
    (tmp_path / "subject.json").write_text(json.dumps(info))
    trial = load_subject(tmp_path).trials[0]
    direct = read_muscle_analysis(tmp_path / "trial1_MuscleAnalysis_Length.sto",
                                  tmp_path / "trial1_MuscleAnalysis_MomentArm_flexion.sto",
                                  muscles=["ECRL", "ECRB", "ECU_pre-surgery", "FCR", "FCU", "PL"])
    np.testing.assert_array_equal(trial.kinematics.length, direct.length)
    np.testing.assert_array_equal(trial.kinematics.moment_arm, direct.moment_arm)
    assert trial.kinematics.muscles == ("ECRL", "ECRB", "ECU", "FCR", "FCU", "FDSR")
    assert np.all(trial.kinematics.select(["ECU"]).moment_arm < 0)  # an extensor, by OpenSim
