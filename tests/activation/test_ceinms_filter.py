"""CEINMS recursive EMG filter, electromechanical delay and activation nonlinearities (spec 2.2)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from carpus.activation import (
    CEINMSActivation,
    ExcitationClippedWarning,
    ExponentialNonlinearity,
    LinearNonlinearity,
    PiecewiseNonlinearity,
    recursive_filter,
)
from carpus.errors import CarpusError, SpecError

SHAPES_EXP = [-2.999, -2.0, -1.0, -0.5, -1e-3]
SHAPES_PW = [1e-3, 0.03, 0.06, 0.1, 0.12]


def ceinms_reference(e, c1, c2, shape):
    """A line-by-line transcription of CEINMS's ExponentialActivation update/push cycle."""
    beta1, beta2 = c1 + c2, c1 * c2
    alpha = 1 + beta1 + beta2
    n1 = n2 = p1 = p2 = 0.0
    count = 0
    out_u, out_a = [], []
    for x in e:
        if count == 2:
            n1 = (p2 + p1) / 2
            n2 = n1
        u = alpha * x - beta1 * n1 - beta2 * n2
        out_u.append(u)
        out_a.append((np.exp(shape * u) - 1) / (np.exp(shape) - 1))
        n2, n1, p2, p1 = n1, u, p1, x
        count += 1
    return np.array(out_u), np.array(out_a)


def test_filter_and_nonlinearity_match_the_ceinms_code():
    rng = np.random.default_rng(3)
    e = rng.uniform(0, 1, 250)
    nonlinearity = ExponentialNonlinearity(shape=-1.7)
    model = CEINMSActivation(c1=-0.7, c2=-0.3, delay=0.0, nonlinearity=nonlinearity)
    res = model.compute(e, 100.0)
    u_ref, a_ref = ceinms_reference(e, -0.7, -0.3, -1.7)
    np.testing.assert_allclose(res.neural_activation, u_ref, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(res.activation, a_ref, rtol=1e-12, atol=1e-15)
    alpha, beta1, beta2 = model.coefficients
    assert alpha == pytest.approx(1 + beta1 + beta2) and beta2 == pytest.approx(0.21)


@pytest.mark.parametrize("c1,c2", [(-0.5, -0.5), (-0.95, -0.05), (-0.2, -0.9), (0.3, -0.6)])
def test_unit_static_gain_and_exact_constant_after_initialisation(c1, c2):
    e = np.full((40, 2), [0.3, 0.8])
    u = recursive_filter(e, c1, c2)
    # CEINMS's initialisation puts both past states at the mean of e(0), e(1): a constant
    # input is reproduced exactly from the third sample on.
    np.testing.assert_allclose(u[2:], e[2:], rtol=1e-14)
    alpha = 1 + (c1 + c2) + c1 * c2
    np.testing.assert_allclose(u[0], alpha * e[0], rtol=1e-14)


def test_step_response_settles_to_the_step():
    e = np.r_[np.zeros(10), np.ones(300)]
    u = recursive_filter(e, -0.9, -0.8)
    assert u[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(u[10:]) >= -1e-15)  # real poles: no overshoot


@pytest.mark.parametrize("delay, fs, shift",
                         [(0.03, 100.0, 3), (0.015, 2000.0, 30), (0.0, 100.0, 0)])
def test_delay_shifts_by_exactly_d(delay, fs, shift):
    rng = np.random.default_rng(0)
    e = rng.uniform(0, 1, (120, 3))
    base = CEINMSActivation(delay=0.0).compute(e, fs)
    late = CEINMSActivation(delay=delay).compute(e, fs)
    assert late.delay_samples == pytest.approx(shift)
    np.testing.assert_array_equal(late.neural_activation[shift:],
                                  base.neural_activation[: 120 - shift])
    np.testing.assert_array_equal(late.activation[shift:], base.activation[: 120 - shift])
    np.testing.assert_array_equal(late.activation[:shift], 0.0)


def test_fractional_delay_interpolates_between_samples():
    rng = np.random.default_rng(0)
    e = rng.uniform(0, 1, (50, 2))
    u = CEINMSActivation(delay=0.0).compute(e, 100.0).neural_activation
    half = CEINMSActivation(delay=0.015).compute(e, 100.0)  # 1.5 samples
    np.testing.assert_allclose(half.neural_activation[2:], 0.5 * (u[1:-1] + u[:-2]), rtol=1e-14)


def test_channels_are_independent_batch_equals_loop():
    rng = np.random.default_rng(5)
    e = rng.uniform(0, 1, (80, 2, 3))
    model = CEINMSActivation(nonlinearity=PiecewiseNonlinearity(shape=0.1))
    batch = model.compute(e, 100.0).activation
    assert batch.shape == e.shape
    for i in range(2):
        for j in range(3):
            one = model.compute(e[:, i, j], 100.0).activation
            np.testing.assert_array_equal(batch[:, i, j], one)


@pytest.mark.parametrize("shape", SHAPES_EXP)
def test_exponential_nonlinearity_end_points(shape):
    f = ExponentialNonlinearity(shape=shape)
    assert f(0.0) == 0.0
    assert f(1.0) == pytest.approx(1.0, rel=1e-14)
    u = np.linspace(0, 1, 101)
    assert np.all(np.diff(f(u)) > 0)
    assert np.all(f(u) >= u - 1e-15)  # A < 0: concave, above the identity


def test_exponential_tends_to_linear_and_scales():
    u = np.linspace(0, 1, 11)
    np.testing.assert_allclose(ExponentialNonlinearity(shape=-1e-6)(u), u, atol=1e-6)
    np.testing.assert_allclose(ExponentialNonlinearity(shape=-1.0, scale=0.5)(u),
                               0.5 * ExponentialNonlinearity(shape=-1.0)(u))
    np.testing.assert_allclose(LinearNonlinearity()(u), u)


@pytest.mark.parametrize("shape", SHAPES_PW)
def test_piecewise_nonlinearity_end_points_and_continuity(shape):
    f = PiecewiseNonlinearity(shape=shape)
    k = f.coefficients()
    assert f(0.0) == 0.0
    assert f(1.0) == pytest.approx(1.0, rel=1e-14)
    assert k.u0 == pytest.approx(0.3085 - shape * 0.7071)
    # value and slope continuous at u0
    low = k.alpha * np.log1p(k.beta * k.u0)
    assert low == pytest.approx(k.a0, rel=1e-12)
    assert k.alpha * k.beta / (k.beta * k.u0 + 1) == pytest.approx(k.slope, rel=1e-10)
    u = np.linspace(0, 1, 1001)
    a = f(u)
    assert np.all(np.diff(a) > 0)
    h = 1e-7
    left = (f(k.u0) - f(k.u0 - h)) / h
    right = (f(k.u0 + h) - f(k.u0)) / h
    assert left == pytest.approx(right, abs=1e-5)  # no kink at u0


def test_bad_parameters_raise_naming_class_field_and_value():
    for bad in (1.0, 0.0, -3.0, np.nan):
        value = r"1\.0" if bad == 1 else ""
        with pytest.raises(SpecError, match=r"ExponentialNonlinearity\.shape .*" + value):
            ExponentialNonlinearity(shape=bad)
    for bad in (0.0, 0.13, -0.1):
        with pytest.raises(SpecError, match=r"PiecewiseNonlinearity\.shape"):
            PiecewiseNonlinearity(shape=bad)
    for field in ("c1", "c2"):
        for bad in (1.0, -1.0, 1.5):
            with pytest.raises(SpecError, match=rf"CEINMSActivation\.{field}"):
                CEINMSActivation(**{field: bad})
    with pytest.raises(SpecError, match=r"CEINMSActivation\.delay"):
        CEINMSActivation(delay=-0.01)
    with pytest.raises(SpecError, match="nonlinearity"):
        CEINMSActivation(nonlinearity=lambda u: u)  # type: ignore[arg-type]
    with pytest.raises(dataclasses.FrozenInstanceError):
        CEINMSActivation().c1 = 0.1  # type: ignore[misc]


def test_nan_emg_raises_naming_channel_and_sample():
    e = np.full((20, 3), 0.2)
    e[7, 2] = np.nan
    with pytest.raises(CarpusError, match=r"channel \(2,\), sample 7 \(t = 0\.07 s\)"):
        CEINMSActivation().compute(e, 100.0)
    with pytest.raises(CarpusError, match="channel 'FCU', sample 7"):
        CEINMSActivation().compute(e, 100.0, channel_names=["ECRB", "FCR", "FCU"])


def test_out_of_range_excitation_is_clipped_with_a_warning_or_raises_in_strict_mode():
    e = np.full((20, 2), 0.5)
    e[4, 0] = 1.3
    e[9, 1] = -0.2
    with pytest.warns(ExcitationClippedWarning, match="2 excitation sample"):
        res = CEINMSActivation().compute(e, 100.0)
    assert res.n_clipped == 2
    assert res.excitation[4, 0] == 1.0 and res.excitation[9, 1] == 0.0
    clipped = CEINMSActivation().compute(np.clip(e, 0, 1), 100.0)
    np.testing.assert_array_equal(res.activation, clipped.activation)
    with pytest.raises(CarpusError, match="strict"):
        CEINMSActivation(strict=True).compute(e, 100.0)
    with pytest.raises(CarpusError, match="sample_rate"):
        CEINMSActivation().compute(e, 0.0)
