"""The EMG-driven pipeline (``carpus emg calibrate`` / ``predict``) on MoBL-ARMS's wrist
muscles, their lengths and moment arms computed from the ``.osim`` file, as in the
HD-EMG stroke paper.

The participant is ``carpus emg synth``'s, its MuscleAnalysis files removed and its
``subject.json`` pointed at a MoBL-ARMS 4.1 file (elbow at 90 deg, forearm neutral). To
keep the test short the file is MoBL-ARMS with only the pipeline's six muscles (FCR, FCU,
FDSR, ECRL, ECRB, ECU; written here with the opensim API: the other 44 muscles and the
non-muscle forces removed, the skeleton, couplers and wrap objects as they are) and the
model grid is 25 Hz.

The independent truth: the lengths and moment arms the pipeline used equal OpenSim 4.6's
(``getLength``, ``computeMomentArm`` about flexion, the couplers evaluated as OpenSim
evaluates them) at the trial's angles. Measured: moment arms within 4.7e-15 m, length
excursions within 3.9e-16 m (the pipeline shifts absolute lengths to its reference length
at neutral); the held-out trial's torque R = 0.9999.
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import typer

from carpus.cli.emg import register
from carpus.emg.subject import load_subject

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from opensim_couplers import coupler_table, set_coupled  # noqa: E402

MTUS = ("FCR", "FCU", "FDSR", "ECRL", "ECRB", "ECU")
POSTURE = {"deviation": 0.0, "elbow_flexion": np.pi / 2, "pro_sup": 0.0}


def _app():
    app = typer.Typer()

    @app.callback()
    def main() -> None:  # keeps "emg" a sub-command
        """test app"""

    register(app)
    return app


def _wrist_muscles_only(osim, src: Path, dst: Path) -> None:
    om = osim.Model(str(src))
    forces = om.updForceSet()
    for i in reversed(range(forces.getSize())):
        f = forces.get(i)
        if osim.Muscle.safeDownCast(f) is None or f.getName() not in MTUS:
            forces.remove(i)
    om.finalizeConnections()
    om.printToXML(str(dst))


@pytest.fixture(scope="module")
def mobl_subject(opensim_dir, tmp_path_factory):
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("error")
    src = opensim_dir / "MOBL_ARMS_41.osim"
    if not src.exists():
        pytest.skip(f"{src} not present")
    tmp = tmp_path_factory.mktemp("emg_mobl")
    model_path = tmp / "mobl_wrist.osim"
    _wrist_muscles_only(osim, src, model_path)
    d = tmp / "subj"
    app = _app()
    app(args=["emg", "synth", "-o", str(d), "--n-trials", "2", "--cycles", "2"],
        standalone_mode=False)
    for f in d.glob("*_MuscleAnalysis_*.sto"):
        f.unlink()  # kinematics from the model file
    info = json.loads((d / "subject.json").read_text())
    info.update(model="../mobl_wrist.osim", posture_rad=POSTURE, model_rate_hz=25.0)
    (d / "subject.json").write_text(json.dumps(info, indent=1))
    params = tmp / "p.json"
    out = tmp / "pred"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the file's ligaments; resampling to 25 Hz
        app(args=["emg", "calibrate", str(d), "--trials", "2", "--max-evaluations", "200",
                  "-o", str(params)], standalone_mode=False)
        app(args=["emg", "predict", str(d), "--params", str(params), "-o", str(out)],
            standalone_mode=False)
    return osim, model_path, d, params, out


def test_emg_pipeline_on_mobl_wrist_muscles(mobl_subject):
    _, _, _, params, out = mobl_subject
    info = json.loads(params.read_text())
    assert info["calibration"]["objective"] < info["calibration"]["initial_objective"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["participant_average"]["trials"] == ["trial1"]  # held out
    assert summary["participant_average"]["r_mean"] > 0.99  # measured 0.9999
    assert (out / "trial1_estimation.sto").exists() and (out / "trial1_cycles.png").exists()


def test_emg_kinematics_on_mobl_are_opensims(mobl_subject):
    osim, model_path, d, _, _ = mobl_subject
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = load_subject(d, ["trial1"])
    (trial,) = [t for t in subject.trials if t.name == "trial1"]
    kin = trial.kinematics
    assert set(kin.muscles) == set(MTUS)
    om = osim.Model(str(model_path))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    couplers = coupler_table(osim, om)
    free = {cs.get(i).getName(): cs.get(i).getDefaultValue() for i in range(cs.getSize())}
    every = slice(None, None, 5)
    lengths, arms = [], []
    for angle in kin.angle[every]:
        values = {n: v for n, v in free.items() if n in {"elv_angle", "shoulder_elv", "shoulder_rot",
                                                           "elbow_flexion", "pro_sup", "deviation",
                                                           "flexion"}}
        values.update(POSTURE, flexion=float(angle))
        for n, v in values.items():
            cs.get(n).setValue(state, float(v), False)
        set_coupled(osim, cs, state, couplers, dict(values))
        om.realizePosition(state)
        lengths.append([ms.get(m).getLength(state) for m in kin.muscles])
        arms.append([ms.get(m).computeMomentArm(state, cs.get("flexion")) for m in kin.muscles])
    lengths, arms = np.array(lengths), np.array(arms)
    np.testing.assert_allclose(kin.moment_arm[every], arms, rtol=0, atol=5e-14)  # measured 4.7e-15 m
    got = kin.length[every]
    # excursions: the pipeline shifts the lengths to its reference length at neutral
    np.testing.assert_allclose(got - got[0], lengths - lengths[0], rtol=0, atol=5e-15)  # 3.9e-16 m
