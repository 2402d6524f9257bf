"""The CLI's shared angle-range check (``carpus.cli.parsing.check_angles_in_range``)."""

from __future__ import annotations

import io

import numpy as np
import pytest

import carpus
from carpus.cli.parsing import RANGE_TOLERANCE, check_angles_in_range, parse_range_deg
from carpus.errors import CarpusError


@pytest.fixture(scope="module")
def model():
    return carpus.load_model("monsabert2018")  # flexion -90..90 deg, deviation -30..40 deg


def test_within_range_says_nothing(model):
    out = io.StringIO()
    q = np.deg2rad([[-90.0, 40.0], [0.0, -30.0]])
    assert check_angles_in_range(model, q, source="x", stream=out) is None
    assert out.getvalue() == ""
    # a degree value rounded at the range end is not outside (1e-9 rad tolerance)
    edge = model.coordinate_range[0, 1] + 0.5 * RANGE_TOLERANCE
    assert check_angles_in_range(model, np.array([edge, 0.0]), stream=out) is None


def test_the_issue_example_is_one_line_naming_values_and_range(model):
    """``moment-arms monsabert2018 --range -170:170:5`` (issue 16)."""
    out = io.StringIO()
    fe = parse_range_deg("-170:170:5")
    msg = check_angles_in_range(model, fe[:, None], source="--range", coordinates=["flexion"], stream=out)
    assert msg == "--range: flexion -170..170 deg (32 of 69 values) is outside its range -90..90 deg"
    # 32 = 16 values below -90 (-170..-95) and 16 above 90
    assert int(np.sum(np.abs(np.rad2deg(fe)) > 90 + 1e-7)) == 32
    assert out.getvalue() == f"carpus: warning: {msg} (--strict makes this an error)\n"


def test_several_coordinates_still_one_line_and_strict_raises(model):
    out = io.StringIO()
    q = np.deg2rad([100.0, -35.0])
    msg = check_angles_in_range(model, q, source="--pose", stream=out)
    assert msg == ("--pose: flexion 100 deg is outside its range -90..90 deg; "
                   "deviation -35 deg is outside its range -30..40 deg")
    assert out.getvalue().count("\n") == 1
    with pytest.raises(CarpusError, match=r"^--pose: flexion 100 deg .* \(--strict\)$"):
        check_angles_in_range(model, q, strict=True, source="--pose", stream=out)


def test_sliding_coordinates_are_in_metres():
    """A translational coordinate is reported in m, not degrees."""
    from carpus.spec import CoordinateSpec, HingeSpec, ModelSpec, SegmentSpec

    spec = ModelSpec(name="slider", coordinates=[CoordinateSpec("s", (-0.05, 0.05), kind="translational")],
                     segments=[SegmentSpec("ground"),
                               SegmentSpec("cart", "ground", [HingeSpec("s", (1.0, 0.0, 0.0), kind="translation")],
                                           mass=1.0, inertia=((1e-3, 0, 0), (0, 1e-3, 0), (0, 0, 1e-3)))])
    m = carpus.compile(spec)
    msg = check_angles_in_range(m, np.array([0.06]), source="--pose", stream=io.StringIO())
    assert msg == "--pose: s 0.06 m is outside its range -0.05..0.05 m"


def test_shape_mismatch_and_nan_handling(model):
    with pytest.raises(CarpusError, match=r"expected poses with 2 values \(flexion, deviation\)"):
        check_angles_in_range(model, np.zeros(3))
    # non-finite values are the readers' business, not reported as out of range
    assert check_angles_in_range(model, np.array([np.nan, 0.0]), stream=io.StringIO()) is None
