"""docs/emg.md's file-format reference: its example files are read by carpus's readers,
and every key of the declared schemas is documented there."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from carpus.emg import load_parameters, load_subject
from carpus.emg.calibration import BoundsDocument, read_bounds
from carpus.emg.subject import C3DSection, SubjectFile, TrialEntry
from carpus.io.validate import ParametersDocument, _MuscleParameters, load_json, validated

DOC = Path(__file__).resolve().parents[2] / "docs" / "emg.md"
EXAMPLE = re.compile(r"<!-- example: (?P<name>[^ ]+) -->\s*```[a-z]*\n(?P<body>.*?)```", re.DOTALL)


def _examples() -> dict[str, str]:
    return {m["name"]: m["body"] for m in EXAMPLE.finditer(DOC.read_text(encoding="utf-8"))}


def test_the_example_participant_is_read(tmp_path: Path) -> None:
    ex = _examples()
    assert len(ex) >= 12, sorted(ex)
    for name, body in ex.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(body, encoding="utf-8")
    sub = load_subject(tmp_path)
    assert sub.name == "P01" and [t.name for t in sub.trials] == ["trial1", "trial2"]
    t1, t2 = sub.trials
    # trial1: the excitation file as given, the MuscleAnalysis lengths and arms as given
    np.testing.assert_allclose(t1.excitation[:, 0], [0.10, 0.15, 0.20, 0.25, 0.30])
    np.testing.assert_allclose(t1.kinematics.select(["FCU"]).length[:, 0],
                               [0.3148, 0.3130, 0.3112, 0.3093, 0.3073])
    assert np.all(t1.kinematics.select(["ECRL", "ECRB", "ECU"]).moment_arm < 0)  # extensors
    np.testing.assert_allclose(t1.kinematics.angle, np.deg2rad([0, 5, 10, 15, 20]))
    np.testing.assert_allclose(t1.torque, [-0.20, -0.10, 0.05, 0.20, 0.30])
    # trial2: discharges → CST → normalised to its maximum; kinematics from the model
    assert t2.excitation.max() == pytest.approx(1.0) and t2.kinematics.angle[-1] == -0.20
    # the C3D participant's subject.json passes the schema
    doc = validated(SubjectFile, load_json(tmp_path / "c3d" / "subject.json"),
                    tmp_path / "c3d" / "subject.json")
    doc.check_c3d(tmp_path / "c3d" / "subject.json")
    assert doc.c3d is not None and doc.c3d.settings().normalisation == "mvc"
    assert doc.c3d.torque_scale == 0.001 and doc.torque_sign == -1.0
    # parameters and bounds
    p = load_parameters(tmp_path / "p0.json")
    assert p.names == ("ECRL", "ECRB", "ECU", "FCR", "FCU", "FDSR")
    b = read_bounds(tmp_path / "bounds.toml")
    assert b.strength == (0.3, 3.0) and b.relative == ("tendon_slack_length",)
    assert b.optimal_fiber_length == (0.03, 0.12)


@pytest.mark.parametrize("schema", [SubjectFile, TrialEntry, C3DSection, BoundsDocument,
                                    ParametersDocument, _MuscleParameters])
def test_every_key_is_documented(schema: type) -> None:
    text = DOC.read_text(encoding="utf-8")
    prefix = {TrialEntry: "trials[].", C3DSection: "c3d."}.get(schema, "")
    missing = [k for k in schema.model_fields if f"`{prefix}{k}`" not in text]
    assert not missing, f"{schema.__name__}: undocumented keys {missing}"
