"""Contract over every curve and muscle class: broadcasting, batch = loop, frozen, bounds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from muscle_helpers import FAMILIES, mtu_grid, wrist_params

from carpus.errors import SpecError
from carpus.muscles import (
    AbstractCurve,
    AbstractMuscleSolver,
    CurveSet,
    EquilibriumTendonSolver,
    MuscleStiffness,
    MuscleTendonResult,
    RigidTendonSolver,
    ceinms_curves,
    curve_set,
    degroote2016_curves,
    millard2012_curves,
)
from carpus.muscles import curves as C

SETS = [curve_set(f) for f in FAMILIES] + [ceinms_curves("ceinms2"),
                                            degroote2016_curves("opensim"),
                                            millard2012_curves("damped")]
CURVES = [getattr(cs, f) for cs in SETS for f in
          ("active_force_length", "passive_force_length", "force_velocity", "tendon_force_strain")]
CURVES.append(C.MillardForceVelocityInverse())  # a curve outside every CurveSet
CURVES.append(C.SimmSplineCurve(x=(0.0, 0.5, 1.0, 1.5), y=(0.0, 0.2, 1.0, 0.3), floor=0.0))
CURVE_CLASSES = sorted({type(c) for c in CURVES}, key=lambda t: t.__name__)
MODELS = [RigidTendonSolver(), EquilibriumTendonSolver(), EquilibriumTendonSolver(velocity="zero")]


def test_every_curve_class_is_covered():
    exported = [getattr(C, n) for n in C.__all__]
    concrete = {c for c in exported if isinstance(c, type) and issubclass(c, AbstractCurve)
                and c is not AbstractCurve}
    assert concrete == set(CURVE_CLASSES)


@pytest.mark.parametrize("curve", CURVES, ids=lambda c: type(c).__name__)
def test_curve_broadcasting_batch_equals_loop(curve):
    x = np.linspace(-0.5, 1.7, 24).reshape(2, 3, 4)
    v, d = curve.evaluate(x)
    assert v.shape == d.shape == x.shape and v.dtype == np.float64
    loop_v = np.array([curve.value(float(t)) for t in x.ravel()]).reshape(x.shape)
    np.testing.assert_array_equal(v, loop_v)
    assert np.shape(curve.value(0.5)) == ()
    np.testing.assert_array_equal(curve.derivative(x), d)


@pytest.mark.parametrize("cls", CURVE_CLASSES, ids=lambda c: c.__name__)
def test_curve_frozen_and_slotted(cls):
    inst = next(c for c in CURVES if type(c) is cls)
    f = dataclasses.fields(inst)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(inst, f, 1.0)
    assert not hasattr(inst, "__dict__")
    assert inst == dataclasses.replace(inst)


def test_records_frozen():
    p = wrist_params()
    st = RigidTendonSolver().solve(p, mtu_grid(p, 2), 0.0, 0.5)
    for rec in (p, st, SETS[0], MODELS[1]):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(rec, dataclasses.fields(rec)[0].name, None)
    assert not st.fiber_length.flags.writeable
    assert isinstance(st, MuscleTendonResult) and isinstance(SETS[0], CurveSet)
    assert MuscleStiffness.__dataclass_params__.frozen


def test_curve_set_validates():
    with pytest.raises(SpecError, match="CurveSet: force_velocity must be an AbstractCurve"):
        dataclasses.replace(SETS[0], force_velocity=lambda v: v)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: repr(m))
@pytest.mark.parametrize("family", FAMILIES)
def test_model_broadcasting_batch_equals_loop(model, family):
    assert isinstance(model, AbstractMuscleSolver)
    p = wrist_params(family)
    lmt = mtu_grid(p, 4)  # (4, 3)
    v = np.linspace(-0.05, 0.05, 4)[:, None] * np.ones(3)
    a = np.linspace(0.1, 0.9, 2)[:, None, None]  # (2, 1, 1) -> (2, 4, 3)
    st = model.solve(p, lmt, v, a)
    assert st.fiber_length.shape == (2, 4, 3)
    for f in dataclasses.fields(st):
        assert getattr(st, f.name).shape == (2, 4, 3)
    for i in range(2):
        for j in range(4):
            one = model.solve(p, lmt[j], v[j], float(a[i, 0, 0]))
            for f in dataclasses.fields(st):
                np.testing.assert_array_equal(getattr(st, f.name)[i, j], getattr(one, f.name))
    # a scalar activation and a single pose broadcast too
    assert model.solve(p, lmt[0], 0.0, 0.5).tendon_force.shape == (3,)


def test_equilibrium_deterministic():
    p = wrist_params("degroote2016")
    lmt = mtu_grid(p, 50)
    a = EquilibriumTendonSolver().solve(p, lmt, 0.0, 0.5)
    b = EquilibriumTendonSolver().solve(p, lmt, 0.0, 0.5)
    np.testing.assert_array_equal(a.fiber_length, b.fiber_length)
