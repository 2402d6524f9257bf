"""OpenSim 4.6 forward-dynamics reference runs: they are what the doc says.

The doc is docs/forward_opensim_reference.md.

The runs of ``tests/dynamics/opensim_forward.py`` are the oracle for carpus's forward
dynamics on ``wrist_hand_wrist6.osim``; these tests check the oracle itself against
OpenSim's own behaviour and against physics (energy conservation without muscles,
convergence in the integrator accuracy), never against carpus. 10 s on this machine (12 s of
CPU; 33 s of wall time when other jobs load both cores).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from carpus.errors import CarpusError, UnknownNameError

pytest.importorskip("opensim")

from dynamics.opensim_forward import (  # noqa: E402  (after the skip)
    MUSCLE_CLASSES,
    OpenSimRun,
    opensim_forward,
    write_muscle_variant,
)

EXCITATIONS = {"ECRB": 0.2, "FCU": 0.2}  # the others get default_excitation = 0.01
MODEL = "wrist_hand_wrist6.osim"


@pytest.fixture(scope="module")
def model_path(opensim_dir: Path) -> Path:
    path = opensim_dir / MODEL
    if not path.is_file():
        pytest.skip(f"{path} not found")
    return path


@pytest.fixture(scope="module")
def in_tmp(tmp_path_factory: pytest.TempPathFactory):
    """Run from an empty folder, to see that no opensim.log is left in it."""
    folder = tmp_path_factory.mktemp("opensim_forward_cwd")
    old = Path.cwd()
    os.chdir(folder)
    try:
        yield folder
    finally:
        os.chdir(old)


@pytest.fixture(scope="module")
def reference(model_path: Path, in_tmp: Path) -> OpenSimRun:
    return opensim_forward(model_path, excitations=EXCITATIONS, accuracy=1e-8)


def test_reference_run_is_what_the_doc_records(reference: OpenSimRun, in_tmp: Path):
    assert reference.coordinate_names == ("deviation", "flexion")
    assert reference.muscle_names == ("FCR", "FCU", "ECU_pre-surgery", "ECRB", "ECRL", "PL")
    assert set(reference.muscle_class) == {"Schutte1993Muscle_Deprecated"}
    assert reference.t.shape == (1001,) and reference.t[-1] == 1.0
    assert reference.q.shape == reference.qdot.shape == (1001, 2)
    # docs/forward_opensim_reference.md, final states (deg): measured values, to 1e-5 deg
    # (the run is deterministic; 1e-5 leaves room for another BLAS or compiler).
    expected = {0.25: (20.872496, -22.003899), 0.5: (15.926594, -18.198318),
                1.0: (16.822302, -19.722282)}
    for t, (dev, flex) in expected.items():
        got = reference.at(t)
        assert got["deviation"] == pytest.approx(dev, abs=1e-5), t
        assert got["flexion"] == pytest.approx(flex, abs=1e-5), t
    assert reference.n_steps > 100 and reference.wall_time_s > 0.0
    assert reference.model_file.name == MODEL  # the file's own muscles: the file itself is run
    assert not (in_tmp / "opensim.log").exists()


def test_activations_start_at_the_excitations_and_muscles_in_equilibrium(reference: OpenSimRun):
    want = np.array([EXCITATIONS.get(n, 0.01) for n in reference.muscle_names])
    np.testing.assert_array_equal(reference.excitation, want)
    np.testing.assert_array_equal(reference.activation[0], want)
    # Schutte1993 activation dynamics vanish at a = u: the activation stays put
    # (measured: exactly constant).
    assert np.abs(reference.activation - want).max() <= 1e-12
    # Equilibrated fibres: the tendon force is continuous from t = 0 (no initial
    # transient): FCU and ECRB, the active muscles, change by < 0.01 N in the first
    # millisecond (measured 0.0013 N).
    active = [reference.muscle_names.index(n) for n in EXCITATIONS]
    first_ms = reference.tendon_force[1, active] - reference.tendon_force[0, active]
    assert np.abs(first_ms).max() < 0.01
    assert np.all(np.isfinite(reference.fiber_length))
    assert np.all(np.isnan(reference.potential_energy))  # Schutte1993: not implemented in OpenSim


def test_excitations_are_not_clamped_by_opensim(model_path: Path, tmp_path: Path):
    """OpenSim 4.6 passes controls outside [min_control, max_control] = [0.01, 1] unchanged.

    ``Muscle::getExcitation`` returns the raw control, and Schutte1993's activation
    follows it (an activation started at 1.5 stays there, one at -0.3 too, measured
    exactly); Thelen2003's activation state leaves [0, 1] too.
    """
    exc = {"ECRB": 1.5, "FCU": -0.3, "PL": 0.0}
    run = opensim_forward(model_path, excitations=exc, duration=0.05)
    idx = {n: run.muscle_names.index(n) for n in exc}
    for name, value in exc.items():
        assert run.excitation[idx[name]] == value
        assert np.abs(run.activation[:, idx[name]] - value).max() <= 1e-12
    assert run.tendon_force[-1, idx["FCU"]] == 0.0  # a negative activation pulls nothing here
    thelen = opensim_forward(model_path, excitations=exc, duration=0.05,
                             muscle_class="Thelen2003Muscle", workdir=tmp_path)
    assert thelen.excitation[idx["ECRB"]] == 1.5
    assert thelen.activation[-1, idx["ECRB"]] > 1.0 and thelen.activation[-1, idx["FCU"]] < 0.0


def test_accuracy_1e8_agrees_with_1e10(model_path: Path, reference: OpenSimRun):
    """The 0.05-deg target for carpus is meaningful: OpenSim at 1e-8 is converged.

    Measured: max |q(1e-8) - q(1e-10)| = 1.3e-5 deg over the 1 s (431 vs 1230 steps).
    """
    fine = opensim_forward(model_path, excitations=EXCITATIONS, accuracy=1e-10)
    assert fine.n_steps > reference.n_steps
    assert np.abs(fine.q - reference.q).max() < 1.5e-4  # well under the 0.005 deg asked


def test_resampling_matches_an_exact_end_state(model_path: Path, reference: OpenSimRun):
    """The Hermite resampling at 0.5 s equals a run that ends at 0.5 s (no interpolation).

    Measured: 3.6e-9 deg (both runs at accuracy 1e-8; their last steps differ).
    """
    half = opensim_forward(model_path, excitations=EXCITATIONS, duration=0.5)
    assert np.abs(half.q[-1] - reference.q[500]).max() < 4e-8
    assert np.abs(half.q - reference.q[:501]).max() < 4e-8


def test_pure_multibody_run_conserves_opensim_energy(model_path: Path, tmp_path: Path):
    """No muscles, the hand swinging under gravity from flexion 30 deg, deviation 10 deg.

    Measured at accuracy 1e-8: |E(t) - E(0)| <= 1.46e-8 J over 1 s, with a kinetic
    energy up to 0.0312 J (150 steps); 3.3e-7 J at 1e-6, 9.5e-11 J at 1e-10.
    """
    run = opensim_forward(model_path, excitations={}, remove_muscles=True,
                          q0_deg={"flexion": 30.0, "deviation": 10.0}, workdir=tmp_path)
    assert run.muscle_names == () and run.model_file.parent == tmp_path
    np.testing.assert_allclose(run.q[0], [10.0, 30.0], atol=1e-12)
    np.testing.assert_allclose(run.qdot[0], [0.0, 0.0], atol=1e-12)
    assert run.kinetic_energy[0] == 0.0 and run.kinetic_energy.max() > 0.03
    energy = run.total_energy
    assert np.all(np.isfinite(energy))
    assert np.abs(energy - energy[0]).max() < 1.5e-7
    assert run.q[:, 1].min() < 0.0  # it swings through the neutral pose (min -18.9 deg)


def test_pure_multibody_run_with_initial_speeds(model_path: Path, tmp_path: Path):
    """qdot0_deg sets the free speeds; the coupled speeds follow the couplers (energy kept)."""
    run = opensim_forward(model_path, excitations={}, remove_muscles=True, duration=0.2,
                          q0_deg={"flexion": 30.0, "deviation": 10.0},
                          qdot0_deg={"flexion": 100.0, "deviation": -50.0}, workdir=tmp_path)
    np.testing.assert_allclose(run.qdot[0], [-50.0, 100.0], atol=1e-12)
    energy = run.total_energy
    assert np.abs(energy - energy[0]).max() < 1.5e-7  # measured 1.2e-8 J over 1 s


@pytest.mark.parametrize("muscle_class", MUSCLE_CLASSES)
def test_variant_files_load_in_opensim_with_the_class(model_path: Path, tmp_path: Path,
                                                      muscle_class: str):
    import opensim as osim

    out = write_muscle_variant(model_path, muscle_class, tmp_path / f"{muscle_class}.osim")
    assert out.is_file()
    osim.Logger.removeFileSink()
    original, variant = osim.Model(str(model_path)), osim.Model(str(out))
    om, vm = original.getMuscles(), variant.getMuscles()
    assert vm.getSize() == om.getSize() == 6
    for i in range(om.getSize()):
        a, b = om.get(i), vm.get(i)
        assert b.getName() == a.getName() and b.getConcreteClassName() == muscle_class
        for getter in ("getMaxIsometricForce", "getOptimalFiberLength", "getTendonSlackLength",
                       "getPennationAngleAtOptimalFiberLength", "getMaxContractionVelocity",
                       "getMinControl", "getMaxControl"):
            assert getattr(b, getter)() == getattr(a, getter)(), (a.getName(), getter)
        pa, pb = a.getGeometryPath().getPathPointSet(), b.getGeometryPath().getPathPointSet()
        assert [pb.get(j).getConcreteClassName() for j in range(pb.getSize())] == \
            [pa.get(j).getConcreteClassName() for j in range(pa.getSize())]
    # The same paths: equal lengths at a pose where FCU's conditional points switch.
    sa, sb = original.initSystem(), variant.initSystem()
    for model, state in ((original, sa), (variant, sb)):
        model.getCoordinateSet().get("flexion").setValue(state, 0.7, False)
        model.realizePosition(state)
    for i in range(om.getSize()):
        assert vm.get(i).getLength(sb) == pytest.approx(om.get(i).getLength(sa), abs=1e-6)
    # And it runs: opensim_forward writes and runs the same kind of file.
    run = opensim_forward(model_path, excitations=EXCITATIONS, duration=0.02,
                          muscle_class=muscle_class, workdir=tmp_path)
    assert run.model_file.parent == tmp_path and set(run.muscle_class) == {muscle_class}
    want = [EXCITATIONS.get(n, 0.01) for n in run.muscle_names]
    np.testing.assert_allclose(run.activation[0], want)


def test_named_errors(model_path: Path):
    with pytest.raises(UnknownNameError, match="ECRX"):
        opensim_forward(model_path, excitations={"ECRX": 0.2}, duration=0.01)
    with pytest.raises(UnknownNameError, match="pro_sup"):
        opensim_forward(model_path, excitations={}, q0_deg={"pro_sup": 10.0}, duration=0.01)
    with pytest.raises(UnknownNameError, match="RK4"):
        opensim_forward(model_path, excitations={}, integrator="RK4", duration=0.01)
    with pytest.raises(CarpusError, match="duration"):
        opensim_forward(model_path, excitations={}, duration=-1.0)
    with pytest.raises(CarpusError, match="report_interval"):
        opensim_forward(model_path, excitations={}, duration=0.01, report_interval=0.003)
    with pytest.raises(CarpusError, match="not finite"):
        opensim_forward(model_path, excitations={"FCU": float("nan")}, duration=0.01)
    with pytest.raises(CarpusError, match="muscle_class"):
        opensim_forward(model_path, excitations={}, muscle_class="Hill", duration=0.01)
    with pytest.raises(CarpusError, match="remove_muscles"):
        opensim_forward(model_path, excitations={"FCU": 0.2}, remove_muscles=True, duration=0.01)
