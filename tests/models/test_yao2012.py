"""The built-in Yao 2012 model: parameters equal the shipped table, geometry and gravity."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import carpus
from carpus.activation.parameters import yao2012_parameters
from carpus.dynamics import EdrichPassiveMoment, gravity_moments, passive_moments
from carpus.errors import SpecError, UnknownNameError
from carpus.models.yao2012 import (
    COORDINATES,
    MUSCLES,
    Yao2012Parameters,
    moment_arm_matrix,
    parameter_info,
    with_overrides,
    yao2012_spec,
)


@pytest.fixture(scope="module")
def yao():
    return carpus.load_model("yao2012")


def test_defaults_equal_the_parameter_table():
    rows = yao2012_parameters()
    p = Yao2012Parameters()
    checked = 0
    for f in dataclasses.fields(p):
        if f.name in rows and len(rows[f.name].values) == 1:
            assert getattr(p, f.name) == pytest.approx(rows[f.name].values[0], rel=1e-12), f.name
            checked += 1
    assert checked >= 30
    for dof in ("FE", "RUD", "PS"):
        ks = [getattr(p, f"k{i}_{dof}") for i in range(1, 6)]
        assert ks == list(rows[f"k1..k5_{dof}"].values)
    assert (p.fv_a, p.fv_b, p.fv_c, p.fv_d) == rows["fv_a,fv_b,fv_c,fv_d"].values
    assert p.B_FE == p.B_RUD == p.B_PS == rows["B"].values[0]
    np.testing.assert_array_equal(p.moment_arms(), moment_arm_matrix())
    info = parameter_info()
    assert info["J_FE"]["status"] == "paper" and info["B_FE"]["unit"] == "N m s/rad"


def test_model_coordinates_muscles_and_constant_moment_arms(yao):
    assert yao.coordinate_names == COORDINATES
    assert yao.muscle_names == MUSCLES
    np.testing.assert_allclose(yao.max_isometric_force, [122.9, 117.0, 59.7, 102.6])
    np.testing.assert_allclose(yao.optimal_fiber_length, [0.0585, 0.0622, 0.0628, 0.0509])
    q = np.random.default_rng(1).uniform(-0.8, 0.8, (20, 3))
    r = carpus.moment_arms(yao, q)
    np.testing.assert_allclose(r, np.broadcast_to(moment_arm_matrix().T, r.shape), atol=1e-15)
    lopt = yao.optimal_fiber_length
    np.testing.assert_allclose(carpus.length(yao, np.zeros(3)) / lopt, [1.067, 0.981, 1.072, 0.911])
    # ECRB extends and deviates radially, FCU flexes and deviates ulnarly; both pronate.
    R = moment_arm_matrix()
    assert R[0, 0] < 0 and R[1, 0] < 0 and R[2, 0] > 0
    assert R[0, 3] > 0 and R[1, 3] > 0 and R[2, 3] > 0


def test_passive_moments_and_thumb_up_gravity(yao):
    assert all(isinstance(p, EdrichPassiveMoment) for p in yao.passive_moments)
    q = np.deg2rad([[20.0, -10.0, 5.0]])
    expected = [EdrichPassiveMoment.yao2012(d, coordinate=c).moment(q[0, j])
                for j, (d, c) in enumerate(zip(("FE", "RUD", "PS"), COORDINATES))]
    np.testing.assert_allclose(passive_moments(yao, q)[0], expected)
    p = Yao2012Parameters()
    for th in np.deg2rad([-20.0, 0.0, 15.0, 30.0]):
        g = gravity_moments(yao, [0.0, th, 0.0])
        assert g[1] == pytest.approx(p.m * p.g * p.d * np.cos(th), rel=1e-12)
        assert abs(g[0]) < 1e-12


def test_monsabert_moment_arm_option():
    m = carpus.load_model("yao2012", moment_arms="monsabert2018")
    mons = carpus.load_model("monsabert2018")
    q2 = np.deg2rad(np.stack(np.meshgrid(np.arange(-50, 51, 10), [-10, 0, 15],
                                         indexing="ij"), -1).reshape(-1, 2))
    q3 = np.concatenate([q2, np.zeros((len(q2), 1))], axis=1)
    r = carpus.moment_arms(m, q3)
    ref = carpus.moment_arms(mons, q2)
    for i, name in enumerate(MUSCLES):
        err = np.abs(r[:, i, :2] - ref[:, mons.muscle(name), :])
        # a smooth polynomial fit of wrapped paths: 2.5 mm at worst, 0.5 mm rms
        assert err.max() < 2.5e-3 and np.sqrt(np.mean(err**2)) < 5e-4, name
    np.testing.assert_allclose(r[:, :, 2], np.broadcast_to(moment_arm_matrix()[2], r[:, :, 2].shape))


def test_overrides_check_names_and_values():
    p = with_overrides(Yao2012Parameters(), {"B_FE": 1.0, "eps_FL": 0.5})
    assert p.B_FE == 1.0 and p.eps_FL == 0.5
    with pytest.raises(UnknownNameError, match="unknown Yao 2012 parameter 'B_XX'.*B_FE"):
        with_overrides(Yao2012Parameters(), {"B_XX": 1.0})
    with pytest.raises(SpecError, match="J_FE must be > 0"):
        Yao2012Parameters(J_FE=0.0)
    with pytest.raises(SpecError, match="PWs must be > PWd"):
        Yao2012Parameters(PWd=6e-4)
    with pytest.raises(SpecError, match="moment_arms"):
        yao2012_spec(moment_arms="bogus")  # type: ignore[arg-type]
    assert "yao2012" in carpus.available_models()


def test_wrist_osim_moment_arms_reproduce_the_shipped_matrix_at_neutral(opensim_dir):
    """The shipped 3x4 matrix was computed with OpenSim on wrist.osim at neutral (spec 1.2)."""
    import numpy as np

    import carpus
    from carpus.models.yao2012 import Yao2012Parameters, yao2012_model

    model = yao2012_model(moment_arms=str(opensim_dir / "wrist.osim"))
    table = Yao2012Parameters().moment_arms()  # (3 DoF, 4 muscles)
    arms = carpus.moment_arms(model, np.zeros(3))  # (4 muscles, 3 DoF)
    assert np.abs(arms.T - table).max() < 1.5e-3  # a degree-4 fit of the geometry
    bent = carpus.moment_arms(model, np.deg2rad([40.0, 0.0, 0.0]))
    assert np.abs(bent - arms).max() > 1e-3  # posture dependent
