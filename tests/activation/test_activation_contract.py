"""Contract over the concrete activation-side classes: frozen, slots, kw-only, broadcasting."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import carpus.activation as act
from carpus.dynamics import EdrichPassiveMoment

LAWS = [act.FirstOrderActivation(), act.DeGrooteActivation(), act.DeGrooteActivation(b=10.0),
        act.OpenSimFirstOrderActivation(), act.Schutte1993Activation()]
NONLINEARITIES = [
    act.LinearNonlinearity(), act.ExponentialNonlinearity(), act.PiecewiseNonlinearity()
]
CURVES = [act.RecruitmentCurve(), act.ForceFrequencyCurve()]
TRAINS = [
    act.ConstantTrain(pulse_width=2e-4),
    act.SquareBurstTrain(pulse_width=3e-4, burst_frequency=5.0),
    act.SampledTrain(times=(0.0, 0.5, 1.0), pulse_widths=(1e-4, 2e-4, 3e-4)),
]
OTHERS = [act.FatigueModel(), act.FESActivation(), act.CEINMSActivation(),
          act.StimulationProtocol.yao2012(), EdrichPassiveMoment.flexion_extension()]
ALL = LAWS + NONLINEARITIES + CURVES + TRAINS + OTHERS


def test_every_public_class_is_covered():
    public = {getattr(act, n) for n in act.__all__ if isinstance(getattr(act, n), type)}
    concrete = {c for c in public if dataclasses.is_dataclass(c) and not c.__name__.endswith(
        ("Trajectory", "Result", "Coefficients", "Row")) and c is not act.Stimulation}
    assert concrete <= {type(o) for o in ALL}


@pytest.mark.parametrize("obj", ALL, ids=lambda o: type(o).__name__)
def test_frozen_slotted_keyword_only(obj):
    cls = type(obj)
    params = cls.__dataclass_params__  # type: ignore[attr-defined]
    assert params.frozen and hasattr(cls, "__slots__")
    assert all(f.kw_only for f in dataclasses.fields(cls))
    first = dataclasses.fields(cls)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(obj, first, getattr(obj, first))
    assert dataclasses.replace(obj) == obj


@pytest.mark.parametrize("law", LAWS, ids=repr)
def test_laws_broadcast_and_batch_equals_loop(law):
    a = np.linspace(0, 1, 6).reshape(2, 3, 1)
    u = np.linspace(0, 1, 4)
    d = law.derivative(a, u)
    assert d.shape == (2, 3, 4)
    for i, j, k in np.ndindex(d.shape):
        assert d[i, j, k] == law.derivative(a[i, j, 0], u[k])


@pytest.mark.parametrize("f", NONLINEARITIES + CURVES + TRAINS, ids=lambda o: type(o).__name__)
def test_pointwise_maps_broadcast_and_batch_equals_loop(f):
    x = np.linspace(0, 1, 12).reshape(3, 4) * (6e-4 if f in CURVES[:1] else 1.0)
    if isinstance(f, act.ForceFrequencyCurve):
        x = x * 50
    y = f(x)
    assert y.shape == x.shape
    for idx in np.ndindex(x.shape):
        assert y[idx] == f(x[idx])
