"""Sliding (metre) coordinates are never converted as if they were degrees."""

from __future__ import annotations

import numpy as np
import pytest

import carpus
from carpus.dynamics.motion import motion_from_table
from carpus.io import table_from_arrays
from carpus.spec import CoordinateSpec, HingeSpec, ModelSpec, MuscleSpec, PathPointSpec, PointPathSpec, SegmentSpec


def slider_model():
    return carpus.compile(ModelSpec(
        name="slider",
        coordinates=[CoordinateSpec("turn"), CoordinateSpec("slide", (-0.1, 0.1), kind="translational")],
        segments=[SegmentSpec("base"),
                  SegmentSpec("tip", "base", [HingeSpec("slide", (1.0, 0.0, 0.0), kind="translation"),
                                              HingeSpec("turn", (0.0, 0.0, 1.0))])],
        muscles=[MuscleSpec("m", PointPathSpec([PathPointSpec("base", (0.0, 0.1, 0.0)),
                                                PathPointSpec("tip", (0.05, 0.0, 0.0))]), 10.0, 0.05, 0.1)],
    ))


def test_tables_in_degrees_convert_only_rotational_columns():
    model = slider_model()
    t = np.linspace(0, 1, 5)
    table = table_from_arrays(t, {"turn": 30 + 0 * t, "slide": 0.02 + 0 * t}, in_degrees=True)
    motion = motion_from_table(model, table)
    np.testing.assert_allclose(motion.q[:, 0], np.deg2rad(30))
    np.testing.assert_allclose(motion.q[:, 1], 0.02)


def test_display_units_and_the_cli(tmp_path, capsys):
    import json

    from carpus.cli.basics import inspection as _inspection

    model = slider_model()
    assert model.coordinate_rotational.tolist() == [True, False]
    np.testing.assert_allclose(model.to_display([np.pi, 0.03]), [180.0, 0.03])
    info = _inspection(model)
    assert [c["unit"] for c in info["coordinates"]] == ["deg", "m"]
    assert info["coordinates"][1]["range"] == [-0.1, 0.1]
    json.dumps(info)


def test_unknown_kind_is_an_error():
    spec = ModelSpec(name="x", coordinates=[CoordinateSpec("a", kind="spiral")], segments=[SegmentSpec("s")])
    with pytest.raises(carpus.SpecError, match="coordinate 'a': kind must be 'rotational' or 'translational'"):
        carpus.compile(spec)
