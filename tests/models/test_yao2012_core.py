"""Yao 2012 as a configuration of the forward-dynamics core, against the dedicated
right-hand side it replaced (a separate implementation, its trajectories stored in
``data/yao2012_dedicated_rhs.csv`` before it was removed)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import carpus
from carpus.activation import StimulationProtocol
from carpus.dynamics.multibody import mass_matrix
from carpus.models.yao2012 import Yao2012Parameters, yao2012_spec
from carpus.models.yao2012_tremor import simulate_yao2012

REFERENCE = Path(__file__).parent / "data" / "yao2012_dedicated_rhs.csv"


def _reference(case: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows = [line.split(",") for line in REFERENCE.read_text().splitlines()
            if line and not line.startswith(("#", "case"))]
    table = np.array([[float(v) for v in r[1:]] for r in rows if r[0] == case])
    return table[:, 0], table[:, 1:4], table[:, 4:8]


@pytest.mark.parametrize("fatigue", [0.0, 1.0], ids=["no-fatigue", "fatigue"])
def test_core_equals_the_dedicated_right_hand_side(fatigue):
    t, angles, fitness = _reference("tight_fatigue" if fatigue else "tight_no_fatigue")
    p = dataclasses.replace(Yao2012Parameters(), fatigue=fatigue)
    core = simulate_yao2012(p, StimulationProtocol.yao2012(duration=2.0), (0.0, 2.0),
                            rtol=1e-10, atol=1e-12, t_eval=t)
    # measured 6.4e-8 (no fatigue) and 6.2e-8 (fatigue) of the largest angle; fitness 1.1e-14
    assert np.abs(core.angles - angles).max() <= 6e-7 * np.abs(angles).max()
    np.testing.assert_allclose(core.fatigue, fitness, rtol=0, atol=1e-13)


def test_default_tolerances_give_the_results_before_the_core():
    """The CLI's tolerances (1e-6): the dedicated right-hand side's results, to 1e-6 of
    the largest angle."""
    t, angles, _ = _reference("default_5s")
    core = simulate_yao2012(None, StimulationProtocol.yao2012(duration=5.0), (0.0, 5.0))
    # measured 1.3e-7 over the paper's 5-s protocol
    assert np.abs(core.angles[::10] - angles).max() <= 1e-6 * np.abs(angles).max()
    np.testing.assert_allclose(core.time[::10], t, rtol=0, atol=1e-12)


def test_decoupled_skeleton_is_yaos_inertia():
    model = carpus.compile(yao2012_spec(skeleton="decoupled"))
    p = Yao2012Parameters()
    mm = mass_matrix(model, np.deg2rad([[30.0, 10.0, -20.0]]))[0]
    np.testing.assert_allclose(mm, np.diag(p.inertia()), rtol=0, atol=1e-15)


def test_a_run_continues_from_its_final_state_with_fatigue():
    """Two halves, the second from the first's final State (fitness included), equal one run."""
    from carpus.dynamics import integrators as I
    from carpus.dynamics.controls import FESControls
    from carpus.models.yao2012 import fes_activation

    p = Yao2012Parameters()
    model = carpus.compile(yao2012_spec(p, skeleton="decoupled"))
    prot = StimulationProtocol.yao2012(duration=2.0)
    ctl = FESControls(protocol=prot, fes=fes_activation(p), default=0.0)
    x0 = carpus.State(q=np.zeros(3), qdot=np.zeros(3), activation=np.zeros(4))
    tight = I.ExplicitSettings(rtol=1e-10, atol=1e-12)
    whole = carpus.simulate(model, ctl, (0.0, 2.0), x0, settings=tight)
    first = carpus.simulate(model, ctl, (0.0, 1.0), x0, settings=tight)
    assert first.fitness[0, -1].min() < 0.999  # fatigue is under way
    second = carpus.simulate(model, ctl, (1.0, 2.0), first.state(-1), settings=tight)
    np.testing.assert_allclose(second.q[0, -1], whole.q[0, -1], rtol=0, atol=1e-8)
    np.testing.assert_allclose(second.fitness[0, -1], whole.fitness[0, -1], rtol=0, atol=1e-10)


def test_large_damping_is_stiff_and_the_implicit_integrator_runs_it():
    """B = 3 N m s/rad on Yao's light rotors: DP5 stops ("stiff"), Radau IIA runs it and
    agrees with DP5 at a fixed step far below the stability limit (no error control)."""
    from carpus.errors import CarpusError

    p = dataclasses.replace(Yao2012Parameters(), B_FE=3.0, B_RUD=3.0, B_PS=3.0)
    prot = StimulationProtocol.yao2012(duration=0.1)
    with pytest.raises(CarpusError, match="stiff"):
        simulate_yao2012(p, prot, (0.0, 0.1))
    implicit = simulate_yao2012(p, prot, (0.0, 0.1), integrator="implicit", rtol=1e-8,
                                atol=1e-10)
    fixed = simulate_yao2012(p, prot, (0.0, 0.1), fixed_step=2e-6, max_step=2e-6)
    assert np.abs(fixed.angles).max() > 1e-3  # it moves
    # measured 2e-11 rad over 0.3 s
    np.testing.assert_allclose(implicit.angles, fixed.angles, rtol=0, atol=2e-10)
    with pytest.raises(carpus.SpecError, match="integrator 'radau'"):
        simulate_yao2012(p, prot, (0.0, 0.1), integrator="radau")
