"""Participant folders: synth → files → load reproduces the trials; bad inputs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from emg_helpers import small_subject

from carpus.emg import (
    EMGDrivenModel,
    FlatExcitationWarning,
    SamplingRateWarning,
    load_subject,
    write_subject,
)
from carpus.errors import CarpusError
from carpus.io import read_table, table_from_arrays, write_table


@pytest.fixture()
def folder(tmp_path):
    write_subject(small_subject(), tmp_path / "s")
    return tmp_path / "s"


def test_round_trip_through_lab_files(folder):
    sub = small_subject()
    loaded = load_subject(folder)
    assert [t.name for t in loaded.trials] == ["trial1", "trial2", "trial3", "trial4"]
    for a, b in zip(sub.trials, loaded.trials, strict=True):
        np.testing.assert_allclose(b.excitation, a.excitation, atol=1e-12)
        np.testing.assert_allclose(b.torque, a.torque, atol=1e-12)
        np.testing.assert_allclose(b.kinematics.length, a.kinematics.length, atol=1e-12)
    assert max(t.excitation.max() for t in loaded.trials) == pytest.approx(1.0)


def test_unequal_length_is_refused(folder):
    ang = read_table(folder / "trial2_angle.mot")
    short = table_from_arrays(ang.time[:-50], {"flexion": ang.column("flexion")[:-50]},
                              in_degrees=True)
    write_table(short, folder / "trial2_angle.mot")
    with pytest.raises(CarpusError, match="trial2 angle.*unequal length"):
        load_subject(folder)


def test_rate_mismatch_is_resampled_with_a_warning(folder):
    tq = read_table(folder / "trial1_torque.sto")
    t = np.arange(0, tq.time[-1] + 1e-9, 0.002)
    write_table(table_from_arrays(t, {"torque": np.interp(t, tq.time, tq.column("torque"))}),
                folder / "trial1_torque.sto")
    with pytest.warns(SamplingRateWarning, match="500 Hz, resampled to 100 Hz"):
        sub = load_subject(folder)
    np.testing.assert_allclose(sub.trials[0].torque, tq.column("torque"), atol=1e-9)


def test_flat_group_is_reported_and_refused_for_calibration(folder):
    path = folder / "trial3_discharges.csv"
    lines = [l for l in path.read_text().splitlines() if not l.startswith("CST_EXT")]
    path.write_text("\n".join(lines) + "\n")
    with pytest.warns(FlatExcitationWarning, match="trial3: no activity in group.*CST_EXT"):
        sub = load_subject(folder)
    assert sub.trial("3").flat_groups == ("CST_EXT",)
    with pytest.raises(CarpusError, match="trial3: group.*CST_EXT have no activity"):
        EMGDrivenModel(parameters=small_subject().truth).fit([sub.trial("3")])


def test_spike_outside_trial_and_missing_folder(folder, tmp_path):
    path = folder / "trial1_discharges.csv"
    path.write_text(path.read_text() + "CST_FLE,0,999.0\n")
    with pytest.raises(CarpusError, match="outside the trial"):
        load_subject(folder)
    with pytest.raises(CarpusError, match="no subject.json"):
        load_subject(tmp_path)
    info = json.loads((folder / "subject.json").read_text())
    assert info["groups"]["CST_FLE"] == ["FCR", "FCU", "FDSR"]


def _use_model(folder, model, model_muscles=None):
    """Point subject.json at ``model`` and drop the MuscleAnalysis files (so the model is used)."""
    for p in folder.glob("*_MuscleAnalysis_*.sto"):
        p.unlink()
    info = json.loads((folder / "subject.json").read_text())
    info["model"] = str(model)
    if model_muscles is not None:
        info["model_muscles"] = model_muscles
    (folder / "subject.json").write_text(json.dumps(info))


def test_an_opensim_model_gives_the_mtu_kinematics(folder, opensim_dir, monkeypatch):
    """wrist.osim's FE moment arms at the recorded angles, as OpenSim computes them."""
    osim = pytest.importorskip("opensim")
    monkeypatch.chdir(folder)
    path = opensim_dir / "wrist.osim"
    _use_model(folder, path, {"ECU": "ECU_pre-surgery"})
    trial = load_subject(folder).trials[0]
    kin = trial.kinematics
    assert kin.muscles == ("ECRL", "ECRB", "ECU", "FCR", "FCU", "FDSR")
    om = osim.Model(str(path))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    for k in np.linspace(0, len(kin.time) - 1, 5).astype(int):
        cs.get("flexion").setValue(state, float(kin.angle[k]), False)
        cs.get("deviation").setValue(state, 0.0, False)
        om.assemble(state)
        om.realizePosition(state)
        for i, name in enumerate(("ECRL", "ECRB", "ECU_pre-surgery", "FCR", "FCU", "FDSR")):
            r = ms.get(name).computeMomentArm(state, cs.get("flexion"))
            assert kin.moment_arm[k, i] == pytest.approx(r, abs=1e-7)


@pytest.mark.parametrize(("mapping", "message"), [
    (None, r"no muscle for MTU\(s\) ECU \('ECU'\); map them with model_muscles"),
    ({"ECX": "FCR"}, "unknown MTU"),
    ({"ECU": 3}, r"field model_muscles.ECU: Input should be a valid string; got 3"),
])
def test_model_muscles_errors_name_the_file_and_field(folder, opensim_dir, mapping, message):
    _use_model(folder, opensim_dir / "wrist.osim", mapping)
    with pytest.raises(CarpusError, match=message) as err:
        load_subject(folder)
    assert "subject.json" in str(err.value)


def test_a_relative_model_path_is_relative_to_the_participant_folder(folder, opensim_dir, monkeypatch,
                                                                      tmp_path):
    import shutil

    shutil.copy(opensim_dir / "wrist.osim", folder / "wrist.osim")
    _use_model(folder, "wrist.osim", {"ECU": "ECU_pre-surgery"})
    monkeypatch.chdir(tmp_path)  # elsewhere
    assert load_subject(folder).trials[0].kinematics.muscles[2] == "ECU"
    _use_model(folder, "missing.osim")
    with pytest.raises(CarpusError, match=r"subject.json: model: no such file"):
        load_subject(folder)
