"""EMG-driven calibration scored on torque that another model family made (needs ``opensim``).

The synthetic participant of :mod:`carpus.emg.synthetic` gives the excitations (the two
CST envelopes) and the wrist flexion angle of four trials; its own "measured" torque,
which carpus's ``forward()`` made, is thrown away. The torque that replaces it is
computed by OpenSim 4.6, with nothing of carpus in the loop:

* MTU lengths and flexion moment arms: ``wrist.osim`` (Gonzalez et al. 1997 paths),
  ``Muscle.getLength`` and ``Muscle.computeMomentArm`` at every frame's flexion angle
  (deviation 0). The six MTUs are ECRL, ECRB, ECU (``ECU_pre-surgery``), FCR, FCU and,
  in the FDSR slot of carpus's Table-I mapping, ``PL`` (a central wrist flexor;
  wrist.osim's FDSR crosses the fingers).
* Activation: the (Table-I) excitation delayed by 40 ms, then OpenSim's
  ``MuscleFirstOrderActivationDynamicModel`` (Thelen 2003's first-order dynamics,
  τ_act 15 ms, τ_deact 50 ms, OpenSim 4.6 defaults), its ``calcDerivative`` integrated
  by RK4 at 100 Hz. carpus's model keeps its own CEINMS filter with a 15 ms delay, so
  25 ms of the delay and the whole first-order shape are unmodelled.
* Tendon force: ``Thelen2003Muscle`` (elastic tendon, wrist.osim's F_max, l_opt, l_ts
  and pennation, OpenSim's default curves) on a one-DoF slider per muscle, the slider
  set to the MTU length and its speed to the MTU lengthening speed at each frame, then
  ``Model.equilibrateMuscles``. Static equilibrium per frame (Thelen2003's
  equilibrium uses the MTU speed, so force-velocity is in it; the fibre state is not
  integrated through time), which is cheap (0.1 s per trial) and a different muscle
  formulation from carpus's CEINMS curves.
* Torque = Σ r F, plus coloured noise (white noise through a 4 Hz 2nd-order
  Butterworth, zero phase, SD 2 % of the trial's peak-to-peak torque) and a constant
  offset of +2 % of the peak-to-peak torque (about 0.07 N m).

carpus's CEINMS-type :class:`~carpus.emg.EMGDrivenModel` starts from wrist.osim's MTU
parameters with CEINMS curves and CEINMS default activation (C1 = C2 = -0.5, A = -1.5),
is calibrated on trials 3 and 4 (default free parameters, delay not free) and scored on
the held-out trials 1 and 2 (cycle averages, spec 2.9).

Measured (OpenSim 4.6, seed 11): objective 0.097 → 0.0058 (the start's strengths
scaled by the torque gain 1.06, ``strength_scale="torque"``); held-out R 0.9954 and
0.9976, RMSE 0.125 and 0.091 N m on peak-to-peak torques of 3.7 N m (2.5-3.4 %); the
calibration trials reach R 0.998-0.999. Against the noise-free OpenSim torque the
held-out prediction scores R 0.9958 and 0.9970, while the noise-free torque itself
scores R 0.9991 and 0.9993 against the measured one: most of the held-out 1 - R is
the model mismatch, not the noise. Calibrating on trials 1-2 instead gives held-out
R 0.9972 and 0.9906 (RMSE 0.10 and 0.24 N m). About 25 s, most of it OpenSim's moment
arms (8 s) and the fit (15-19 s).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from emg_helpers import small_subject
from scipy.signal import butter, filtfilt

from carpus.emg import EMGDrivenModel, GroupMapping, MTUKinematics, Trial, default_parameters
from carpus.emg.evaluation import evaluate_trial
from carpus.emg.mapping import MTU_NAMES

osim = pytest.importorskip("opensim", reason="opensim is not installed")

#: carpus MTU → wrist.osim muscle whose path and parameters it takes.
WRIST_MUSCLES = {"ECRL": "ECRL", "ECRB": "ECRB", "ECU": "ECU_pre-surgery", "FCR": "FCR",
                 "FCU": "FCU", "FDSR": "PL"}
DELAY = 0.040          # s, excitation → activation delay of the "participant"
NOISE = 0.02           # SD of the coloured noise, fraction of peak-to-peak torque
NOISE_CUTOFF = 4.0     # Hz
OFFSET = 0.02          # constant torque offset, fraction of peak-to-peak torque
CALIBRATION = (2, 3)   # trial indices used for calibration; the others are held out
SEED = 11
#: wrist.osim's (F_max N, l_opt m, l_ts m, φ0 rad) of one muscle.
MuscleParams = tuple[float, float, float, float]


def _wrist_kinematics(path: Path, angles: Sequence[np.ndarray]
                      ) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[MuscleParams]]:
    """OpenSim MTU lengths (m) and flexion moment arms (m), each (n_t, 6), per trial,
    and the wrist.osim (F_max, l_opt, l_ts, φ0) of the six muscles."""
    model = osim.Model(str(path))
    state = model.initSystem()
    cs, ms = model.getCoordinateSet(), model.getMuscles()
    flexion, deviation = cs.get("flexion"), cs.get("deviation")
    muscles = [ms.get(WRIST_MUSCLES[m]) for m in MTU_NAMES]
    params = [(m.getMaxIsometricForce(), m.getOptimalFiberLength(), m.getTendonSlackLength(),
               m.getPennationAngleAtOptimalFiberLength()) for m in muscles]
    out = []
    for th in angles:
        L = np.empty((th.size, len(muscles)))
        R = np.empty_like(L)
        for k, value in enumerate(th):
            flexion.setValue(state, float(value), False)
            deviation.setValue(state, 0.0, False)
            model.assemble(state)
            model.realizePosition(state)
            for i, mus in enumerate(muscles):
                L[k, i] = mus.getLength(state)
                R[k, i] = mus.computeMomentArm(state, flexion)
        out.append((L, R))
    return out, params


class _ThelenSliders:
    """Six OpenSim ``Thelen2003Muscle``s, each between ground and a body on its own slider."""

    def __init__(self, params: Sequence[MuscleParams]) -> None:
        model = osim.Model()
        model.setGravity(osim.Vec3(0))
        self.muscles = []
        for k, (name, (f_max, l_opt, l_ts, phi)) in enumerate(zip(MTU_NAMES, params,
                                                                  strict=True)):
            body = osim.Body(f"b{k}", 1.0, osim.Vec3(0), osim.Inertia(1))
            model.addBody(body)
            model.addJoint(osim.SliderJoint(f"s{k}", model.getGround(), osim.Vec3(0),
                                            osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0)))
            mus = osim.Thelen2003Muscle(name, f_max, l_opt, l_ts, phi)
            mus.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
            mus.addNewPathPoint("insertion", body, osim.Vec3(0))
            model.addForce(mus)
            self.muscles.append(mus)
        self.state = model.initSystem()
        self.model = model
        self.coords = [model.getCoordinateSet().get(k) for k in range(len(MTU_NAMES))]
        self.activation_models = [m.getActivationModel() for m in self.muscles]

    def activation(self, excitation: np.ndarray, fs: float) -> np.ndarray:
        """(n_t, 6) activation: the excitation delayed by ``DELAY``, then OpenSim's
        first-order activation derivative integrated by RK4 (excitation linear in between)."""
        n, n_mus = excitation.shape
        t = np.arange(n) / fs
        u = np.stack([np.interp(t - DELAY, t, excitation[:, i]) for i in range(n_mus)], axis=1)
        a = np.empty_like(u)
        a[0] = u[0]
        h = 1.0 / fs
        for i in range(n_mus):
            d = self.activation_models[i].calcDerivative
            for k in range(n - 1):
                u0, u1 = u[k, i], u[k + 1, i]
                um = 0.5 * (u0 + u1)
                x = a[k, i]
                k1 = d(x, u0)
                k2 = d(x + 0.5 * h * k1, um)
                k3 = d(x + 0.5 * h * k2, um)
                k4 = d(x + h * k3, u1)
                a[k + 1, i] = x + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        return a

    def tendon_force(self, length: np.ndarray, speed: np.ndarray, activation: np.ndarray
                     ) -> np.ndarray:
        """(n_t, 6) N: OpenSim's equilibrium tendon force at each frame's l_MT, v_MT, a."""
        st, F = self.state, np.empty_like(length)
        for k in range(length.shape[0]):
            for i, (c, m) in enumerate(zip(self.coords, self.muscles, strict=True)):
                c.setValue(st, float(length[k, i]), False)
                c.setSpeedValue(st, float(speed[k, i]))
                m.setActivation(st, float(activation[k, i]))
            self.model.assemble(st)
            self.model.equilibrateMuscles(st)
            self.model.realizeDynamics(st)
            F[k] = [m.getTendonForce(st) for m in self.muscles]
        return F


@pytest.fixture(scope="module")
def cross(opensim_dir: Path) -> dict[str, Any]:
    sub = small_subject()
    mapping = GroupMapping()
    kin, params = _wrist_kinematics(opensim_dir / "wrist.osim",
                                    [np.asarray(tr.kinematics.angle) for tr in sub.trials])
    sliders = _ThelenSliders(params)
    rng = np.random.default_rng(SEED)
    trials, clean, forces = [], [], []
    for tr, (L, R) in zip(sub.trials, kin, strict=True):
        V = np.gradient(L, tr.time, axis=0)
        a = sliders.activation(tr.muscle_excitation(mapping, MTU_NAMES), tr.sample_rate)
        F = sliders.tendon_force(L, V, a)
        tau = (R * F).sum(axis=1)
        b, c = butter(2, NOISE_CUTOFF / (0.5 * tr.sample_rate))
        w = filtfilt(b, c, rng.standard_normal(tau.size))
        span = float(np.ptp(tau))
        measured = tau + NOISE * span * w / w.std() + OFFSET * span
        mk = MTUKinematics(time=tr.time, muscles=MTU_NAMES, length=L, velocity=V, moment_arm=R,
                           angle=tr.kinematics.angle)
        trials.append(Trial(name=tr.name, time=tr.time, groups=tr.groups,
                            excitation=tr.excitation, kinematics=mk, torque=measured))
        clean.append(tau)
        forces.append((F, a, R))
    p = np.array(params)
    init = default_parameters().replace(max_isometric_force=p[:, 0], optimal_fiber_length=p[:, 1],
                                        tendon_slack_length=p[:, 2], pennation_angle=p[:, 3])
    model = EMGDrivenModel(parameters=init, n_starts=1).fit([trials[i] for i in CALIBRATION])
    return {"trials": trials, "clean": clean, "forces": forces, "params": params,
            "model": model}


def test_the_opensim_participant_is_physical(cross: dict[str, Any]) -> None:
    """OpenSim's forces are finite and within F_max; flexor arms +, extensor arms − at
    neutral; the activation lags the excitation (delay + first-order dynamics)."""
    fmax = np.array([p[0] for p in cross["params"]])
    for F, a, R in cross["forces"]:
        assert np.all(np.isfinite(F)) and np.all(F >= 0.0)
        assert np.all(F <= 1.6 * fmax)  # measured peak 0.96 F_max (trial4)
        assert np.all(R[:, 3:] > 0) and np.all(R[:, :3] < 0)
        assert 0.0 < a.min() and a.max() <= 1.0
    # the torque is not carpus's own: it keeps a visible flexion-extension swing
    for tau in cross["clean"]:
        assert tau.max() > 1.0 and tau.min() < -1.5  # measured 1.46..1.94 and -2.1..-2.7 N m


def test_held_out_torque_of_another_model_family(cross: dict[str, Any]) -> None:
    """Held-out R and RMSE on OpenSim-made torque: high, but not the same-model 1.000.

    Measured: R 0.9954 (trial1), 0.9976 (trial2); RMSE 0.125, 0.091 N m (peak-to-peak
    3.68 and 3.70 N m). Bounds: R >= 0.955 (1 - R ten times the measured worst), R <=
    0.9995 (1 - R a fifth of the measured best: the model mismatch stays visible),
    RMSE within [0.02, 0.5] N m.
    """
    model, trials = cross["model"], cross["trials"]
    assert model.objective_ < 0.25 * model.initial_objective_  # measured 0.097 -> 0.0058
    held = [tr for i, tr in enumerate(trials) if i not in CALIBRATION]
    for tr in held:
        ev = model.evaluate(tr)
        assert ev.n_cycles >= 2
        assert 0.955 <= ev.r <= 0.9995, f"{tr.name}: R {ev.r:.4f}"
        assert 0.02 <= ev.rmse <= 0.5, f"{tr.name}: RMSE {ev.rmse:.3f} N m"
        assert ev.rmse < 0.1 * np.ptp(tr.torque)  # measured 2.5-3.4 % of the range


def test_the_held_out_error_is_the_model_mismatch_not_the_noise(cross: dict[str, Any]
                                                               ) -> None:
    """Against the noise-free OpenSim torque the prediction scores about as on the
    measured one, while a perfect model would score R >= 0.998 on the measured torque.

    Measured (held-out trials 1, 2): prediction vs noise-free torque R 0.9958, 0.9970
    (RMSE 0.166, 0.139 N m, the offset included); noise-free vs measured ("perfect
    model", the noise ceiling) R 0.9991, 0.9993. On the calibration trials the fitted
    objective (0.0058) is below a perfect model's (0.0140): the fit absorbs part of the
    offset and of the slow noise there.
    """
    model, trials, clean = cross["model"], cross["trials"], cross["clean"]
    floor = 0.0
    for i, (tr, tau) in enumerate(zip(trials, clean, strict=True)):
        if i in CALIBRATION:
            floor += float(np.sum((tr.torque - tau) ** 2) / (np.var(tr.torque) * tau.size))
            continue
        pred = model.predict(tr, stiffness=False).torque
        mismatch = evaluate_trial(tr.time, tau, pred)
        ceiling = evaluate_trial(tr.time, tr.torque, tau)
        assert ceiling.r >= 0.998, f"{tr.name}: noise ceiling R {ceiling.r:.4f}"
        assert 0.95 <= mismatch.r <= 0.9995, f"{tr.name}: R vs noise-free {mismatch.r:.4f}"
        assert 1.0 - mismatch.r > 2.0 * (1.0 - ceiling.r)  # measured 4.3x and 4.7x
    assert 0.1 * floor < model.objective_ < 2.0 * floor  # measured 0.0058 / 0.0140 = 0.41
