"""One cylinder spec, :class:`~carpus.spec.WrapCylinderSpec`, with a ``rule`` field:
``"carpus"`` (the exact wrap, in ``ModelSpec.wrap_cylinders``) or ``"opensim"`` (OpenSim's
rules, in ``ModelSpec.osim_wrap_objects``). Both rules are checked against the closed form
of a planar wrap; the readers and writers are tested by ``tests/io/test_osim*.py``."""

from __future__ import annotations

import math

import numpy as np
import pytest

import carpus
from carpus.errors import SpecError
from carpus.models.opensim_rules import opensim_cylinder
from carpus.spec import (
    CoordinateSpec,
    HingeSpec,
    ModelSpec,
    MuscleSpec,
    OsimPathWrapSpec,
    PathPointSpec,
    PointPathSpec,
    SegmentSpec,
    WrapCylinderSpec,
    WrapSpec,
)

R = 0.01  # m, cylinder radius
D = 0.05  # m, distance of both path ends from the axis
CARPUS = WrapCylinderSpec("c", "a", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), R, (0.0, -1.0, 0.0))


def _spec(cylinder: WrapCylinderSpec) -> ModelSpec:
    """A path from (-D, 0, 0) to (D, 0, 0) about a z cylinder at the origin, passing -y."""
    carpus_rule = cylinder.rule == "carpus"
    path = PointPathSpec(
        [PathPointSpec("a", (-D, 0.0, 0.0)), PathPointSpec("b", (D, 0.0, 0.0))],
        wraps=[WrapSpec(0, [cylinder.name])] if carpus_rule else [],
        osim_wraps=[] if carpus_rule else [OsimPathWrapSpec(cylinder.name)])
    return ModelSpec(
        name="planar_wrap", coordinates=[CoordinateSpec("q")],
        segments=[SegmentSpec("a"), SegmentSpec("b", "a", [HingeSpec("q", (0.0, 0.0, 1.0))])],
        muscles=[MuscleSpec("m", path, 10.0, 0.05, 0.1)],
        wrap_cylinders=[cylinder] if carpus_rule else [],
        osim_wrap_objects=[] if carpus_rule else [cylinder])


def test_both_rules_give_the_closed_form_of_a_planar_wrap():
    """Two tangents sqrt(D^2 - R^2) and the arc R (pi - 2 acos(R / D)) between them."""
    exact = 2 * math.sqrt(D * D - R * R) + R * (math.pi - 2 * math.acos(R / D))
    for cylinder in (CARPUS, opensim_cylinder(CARPUS)):
        length = carpus.length(carpus.compile(_spec(cylinder)), np.zeros(1))[0]
        # measured: 0 (carpus), 1.4e-17 (opensim); the bound is 10x the larger
        assert abs(length - exact) < 1.4e-16, (cylinder.rule, length, exact)


def test_opensim_cylinder_restates_a_carpus_one_by_the_opensim_rule():
    c = opensim_cylinder(CARPUS)
    assert (c.rule, c.name, c.segment, c.radius, c.quadrant) == ("opensim", "c", "a", R, "+x")
    assert c.point is None and c.axis is None and c.side is None
    np.testing.assert_allclose(np.asarray(c.rotation)[:, 2], CARPUS.axis)  # wrap-frame z = axis
    np.testing.assert_allclose(np.asarray(c.rotation)[:, 0], CARPUS.side)  # +x = the side


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(rule="exact"), "wrap cylinder 'w': rule must be one of carpus, opensim; got 'exact'"),
    (dict(point=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), radius=R),
     "wrap cylinder 'w': rule 'carpus' needs side"),
    (dict(point=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), radius=R, side=(1.0, 0.0, 0.0),
          length=0.1), "wrap cylinder 'w': length does not apply to rule 'carpus'"),
    (dict(rule="opensim", radius=R), "wrap cylinder 'w': rule 'opensim' needs length"),
    (dict(rule="opensim", radius=R, length=0.1, point=(0.0, 0.0, 0.0), side=(1.0, 0.0, 0.0)),
     "wrap cylinder 'w': point, side do not apply to rule 'opensim'"),
])
def test_a_cylinder_with_fields_of_the_wrong_rule_is_refused(kwargs, message):
    with pytest.raises(SpecError, match=f"^{message}$"):
        WrapCylinderSpec("w", "a", **kwargs)


def test_a_cylinder_in_the_list_of_the_other_rule_is_refused():
    wrong = _spec(CARPUS)
    wrong.wrap_cylinders[0].rule = "opensim"  # edited after construction
    with pytest.raises(SpecError, match="wrap cylinder 'c': wrap_cylinders holds rule 'carpus' "
                       "cylinders; got rule 'opensim'"):
        carpus.compile(wrong)
    other = _spec(opensim_cylinder(CARPUS))
    other.osim_wrap_objects[0].rule = "carpus"
    with pytest.raises(SpecError, match="OpenSim wrap object 'c': a cylinder here must have rule "
                       "'opensim'; got 'carpus'"):
        carpus.compile(other)
