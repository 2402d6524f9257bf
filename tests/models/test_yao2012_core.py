"""Yao 2012 as a configuration of the forward-dynamics core, against its own right-hand side."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import carpus
from carpus.activation import StimulationProtocol
from carpus.dynamics.multibody import mass_matrix
from carpus.dynamics.simulate import simulate as yao_rhs_simulate
from carpus.models.yao2012 import Yao2012Parameters, simulate_yao2012, yao2012_spec


@pytest.mark.parametrize("fatigue", [0.0, 1.0], ids=["no-fatigue", "fatigue"])
def test_core_equals_the_dedicated_right_hand_side(fatigue):
    p = dataclasses.replace(Yao2012Parameters(), fatigue=fatigue)
    prot = StimulationProtocol.yao2012(duration=2.0)
    ref = yao_rhs_simulate(p, prot, (0.0, 2.0), rtol=1e-10, atol=1e-12)
    core = simulate_yao2012(p, prot, (0.0, 2.0), rtol=1e-10, atol=1e-12)
    scale = np.abs(ref.angles).max()
    # measured 6e-8 (no fatigue) and 7e-8 (fatigue) of the largest angle over 5 s
    assert np.abs(core.angles - ref.angles).max() <= 1e-6 * scale
    np.testing.assert_allclose(core.activations, ref.activations, rtol=0, atol=1e-9)
    np.testing.assert_allclose(core.fatigue, ref.fatigue, rtol=0, atol=1e-9)
    np.testing.assert_allclose(core.forces, ref.forces, rtol=0, atol=1e-5 * ref.forces.max())
    np.testing.assert_allclose(core.pulse_width, ref.pulse_width, rtol=0, atol=0)


def test_default_tolerances_give_todays_results():
    """The CLI's tolerances (1e-6): today's results, to 1e-6 of the largest angle."""
    prot = StimulationProtocol.yao2012(duration=5.0)
    ref = yao_rhs_simulate(Yao2012Parameters(), prot, (0.0, 5.0))
    core = simulate_yao2012(None, prot, (0.0, 5.0))
    # measured 1.2e-7 over the paper's 5-s protocol
    assert np.abs(core.angles - ref.angles).max() <= 1e-6 * np.abs(ref.angles).max()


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
