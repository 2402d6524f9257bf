"""A synthetic participant with known ground truth (the stroke data are private).

Per trial: wrist flexion-extension ``θ(t) = 45° sin(2π f t)`` with f in 0.2–0.5 Hz;
flexor and extensor *drives* (required muscle activity, co-contraction plus a
phase-locked burst); two motor-unit pools (recruitment thresholds spread over the
drive range, rate coding 8 → 35 Hz, ISI jitter CV 0.15, Fuglevand et al. 1993
style) give discharge times and cumulative spike trains at 2048 Hz; those are
processed exactly like lab data (filter, normalise, resample) and drive the
ground-truth model, whose torque plus white noise is the "measured" torque.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from carpus.emg.forward import SubjectParameters, Trial, default_parameters, forward
from carpus.emg.mapping import TABLE_I, GroupMapping
from carpus.emg.mtu_kinematics import MTUKinematics, kinematics_from_model, write_muscle_analysis
from carpus.emg.neural import MotorUnitDischarges, write_discharges
from carpus.emg.processing import ProcessingSettings, envelope, normalisation_factors, resample
from carpus.emg.subject import reference_lengths
from carpus.io import ensure_writable_dir, table_from_arrays, write_json, write_table

__all__ = ["SyntheticSettings", "SyntheticSubject", "bipolar_emg", "ground_truth",
           "motor_unit_discharges", "synthetic_subject", "write_bipolar_subject", "write_subject"]


@dataclass(frozen=True, slots=True, kw_only=True)
class SyntheticSettings:
    """Settings of the synthetic participant ([DEFAULT] throughout).

    n_trials, frequencies (Hz, one per trial, cycled), n_cycles per trial,
    amplitude (rad), activity (per-trial drive scale, cycled), n_units per pool,
    emg_rate (Hz), model_rate (Hz), noise (N m, SD of the torque noise), seed.
    """

    n_trials: int = 6
    frequencies: tuple[float, ...] = (0.25, 0.3, 0.4, 0.5, 0.35, 0.2)
    n_cycles: int = 4
    amplitude: float = np.deg2rad(45.0)
    activity: tuple[float, ...] = (0.7, 0.8, 0.85, 1.0, 0.95, 0.75)
    n_units: int = 20
    emg_rate: float = 2048.0
    model_rate: float = 100.0
    noise: float = 0.05
    seed: int = 7


def ground_truth() -> SubjectParameters:
    """The synthetic participant's true parameters: the defaults with per-MTU changes."""
    p = default_parameters()
    return p.replace(c1=[-0.60, -0.55, -0.45, -0.65, -0.50, -0.40],
                     c2=[-0.30, -0.35, -0.40, -0.25, -0.30, -0.45],
                     shape=[-1.0, -1.2, -0.8, -1.5, -1.1, -0.9],
                     strength=[1.2, 1.2, 1.2, 0.9, 0.9, 0.9])


@dataclass(frozen=True, slots=True, kw_only=True)
class SyntheticSubject:
    """The generated participant: raw recordings, processed trials and the truth."""

    truth: SubjectParameters
    trials: tuple[Trial, ...]
    discharges: tuple[MotorUnitDischarges, ...]
    true_torque: tuple[np.ndarray, ...]
    emg_samples: tuple[int, ...]
    settings: SyntheticSettings


def motor_unit_discharges(drive: np.ndarray, fs: float, n_units: int, rng: np.random.Generator
                          ) -> tuple[np.ndarray, ...]:
    """Discharge times (s) of a pool following ``drive`` (n,) in [0, 1] sampled at ``fs``.

    Unit j is recruited at threshold ``0.02 + 0.5 (j/n)^1.5``, fires at
    ``8 + 27 (drive - thr)/(1 - thr)`` Hz (≤ 35 Hz) above it; a discharge occurs when
    the integrated rate crosses the next level of a jittered unit-mean renewal
    sequence (ISI CV 0.15).
    """
    dt = 1.0 / fs
    t = np.arange(drive.size) * dt
    out = []
    for j in range(n_units):
        thr = 0.02 + 0.5 * (j / n_units) ** 1.5
        rate = np.where(drive > thr, np.minimum(8.0 + 27.0 * (drive - thr) / (1.0 - thr), 35.0), 0.0)
        phase = np.cumsum(rate) * dt
        total = phase[-1]
        if total < 1.0:
            out.append(np.zeros(0))
            continue
        steps = np.clip(1.0 + 0.15 * rng.standard_normal(int(total * 1.5) + 10), 0.3, None)
        levels = rng.random() + np.cumsum(steps)
        levels = levels[levels < total]
        k = np.searchsorted(phase, levels)
        out.append(t[np.unique(k)])
    return tuple(out)


def _drives(t: np.ndarray, f: float, level: float) -> tuple[np.ndarray, np.ndarray]:
    ph = 2 * np.pi * f * t + 0.3
    flex = level * (0.04 + 0.20 * (0.5 * (1 + np.sin(ph))) ** 2)
    ext = level * (0.04 + 0.20 * (0.5 * (1 - np.sin(ph))) ** 2)
    return flex, ext


def synthetic_subject(settings: SyntheticSettings | None = None,
                      truth: SubjectParameters | None = None) -> SyntheticSubject:
    """Generate the participant (deterministic for a given seed)."""
    from carpus.models import load_model

    s = settings or SyntheticSettings()
    truth = truth or ground_truth()
    rng = np.random.default_rng(s.seed)
    model = load_model("monsabert2018")
    groups = tuple(TABLE_I)
    proc = ProcessingSettings(rate=s.model_rate)
    raw = []
    for k in range(s.n_trials):
        f = s.frequencies[k % len(s.frequencies)]
        level = s.activity[k % len(s.activity)]
        duration = s.n_cycles / f
        n_emg = int(round(duration * s.emg_rate))
        t_emg = np.arange(n_emg) / s.emg_rate
        flex, ext = _drives(t_emg, f, level)
        dis = MotorUnitDischarges(units={
            "CST_FLE": motor_unit_discharges(flex, s.emg_rate, s.n_units, rng),
            "CST_EXT": motor_unit_discharges(ext, s.emg_rate, s.n_units, rng)})
        cst = np.stack([dis.cst(g, s.emg_rate, n_emg) for g in groups], axis=1)
        n = int(np.floor(duration * s.model_rate - 1e-9))
        t = np.arange(n) / s.model_rate
        env = resample(t_emg, envelope(cst, s.emg_rate, proc), t)
        raw.append((f, n_emg, t, env, dis))
    peak = normalisation_factors({str(i): r[3] for i, r in enumerate(raw)}, groups)
    trials, true_tq = [], []
    for k, (f, n_emg, t, env, dis) in enumerate(raw):
        theta = s.amplitude * np.sin(2 * np.pi * f * t)
        kin = kinematics_from_model(model, t, theta, reference_length=reference_lengths())
        tr = Trial(name=f"trial{k + 1}", time=t, groups=groups,
                   excitation=np.clip(env / peak, 0.0, 1.0), kinematics=kin)
        tau = forward(truth, tr, stiffness=False).torque
        true_tq.append(tau)
        measured = tau + s.noise * rng.standard_normal(tau.size)
        trials.append(Trial(name=tr.name, time=t, groups=groups, excitation=tr.excitation,
                            kinematics=kin, torque=measured))
    return SyntheticSubject(truth=truth, trials=tuple(trials), discharges=tuple(r[4] for r in raw),
                            true_torque=tuple(true_tq), emg_samples=tuple(r[1] for r in raw),
                            settings=s)


def write_subject(subject: SyntheticSubject, folder: str | Path, *, muscle_analysis: bool = True
                  ) -> list[Path]:
    """Write the lab-like files of :mod:`carpus.emg.subject` (plus ``truth.json``).

    Everything is computed before the first file is written; each file is atomic.
    """
    from carpus.emg.forward import save_parameters

    folder = ensure_writable_dir(Path(folder))
    s = subject.settings
    info = {
        "format": "carpus.emg.subject/1", "participant": "synthetic",
        "description": "carpus synthetic participant (ground truth in truth.json)",
        "emg_rate_hz": s.emg_rate, "model_rate_hz": s.model_rate, "coordinate": "flexion",
        "model": "monsabert2018", "posture_rad": {"deviation": 0.0}, "torque_sign": 1.0,
        "groups": GroupMapping().to_dict(),
        "trials": [{"name": tr.name, "emg_samples": n, "emg_t0": 0.0,
                    "frequency_hz": s.frequencies[k % len(s.frequencies)]}
                   for k, (tr, n) in enumerate(zip(subject.trials, subject.emg_samples,
                                                   strict=True))],
    }
    written: list[Path] = []
    for tr, dis in zip(subject.trials, subject.discharges, strict=True):
        stem = folder / tr.name
        written.append(write_discharges(dis, stem.with_name(tr.name + "_discharges.csv")))
        written.append(write_table(table_from_arrays(tr.time, {"torque": tr.torque}, name="torque",
                                                     in_degrees=False),
                                   stem.with_name(tr.name + "_torque.sto")))
        ang = tr.kinematics.angle
        written.append(write_table(table_from_arrays(tr.time, {"flexion": np.rad2deg(ang)},
                                                     name="Coordinates", in_degrees=True),
                                   stem.with_name(tr.name + "_angle.mot")))
        if muscle_analysis:
            kin: MTUKinematics = tr.kinematics
            written.extend(write_muscle_analysis(kin, stem.with_name(tr.name + "_MuscleAnalysis")))
    written.append(save_parameters(subject.truth, folder / "truth.json"))
    written.append(write_json(info, folder / "subject.json"))
    return written


def bipolar_emg(time: np.ndarray, excitation: np.ndarray, rate: float, rng: np.random.Generator,
                *, amplitude: float = 1e-3, floor: float = 0.01, noise: float = 5e-6
                ) -> tuple[np.ndarray, np.ndarray]:
    """Raw bipolar EMG whose amplitude follows ``excitation``: a modulated noise carrier.

    ``emg_g(t) = amplitude (e_g(t) + floor) c_g(t) + noise w_g(t)``, with ``c_g`` white
    Gaussian noise band-passed 20-450 Hz (4th-order Butterworth, zero-phase) and scaled to
    unit RMS (the interference pattern of many motor-unit potentials, Basmajian & De Luca
    1985), ``e_g`` the excitation interpolated linearly onto the EMG grid, and ``w_g``
    white amplifier noise. Everything here is a carpus choice [DEFAULT].

    Parameters
    ----------
    time : (n,) s, the model grid of ``excitation``.
    excitation : (n, n_groups) in [0, 1].
    rate : Hz, the EMG rate; the record has ``n × rate / model rate`` samples, from
        ``time[0]``.
    rng : random generator.
    amplitude : V, RMS of the carrier at excitation 1.  floor : resting excitation
        (baseline activity).  noise : V, RMS of the amplifier noise.

    Returns
    -------
    (t_emg (m,) s, emg (m, n_groups) V).
    """
    from scipy.signal import butter, sosfiltfilt

    fs_model = (time.size - 1) / (time[-1] - time[0])
    m = int(round(time.size * rate / fs_model))
    t_emg = time[0] + np.arange(m) / rate
    sos = butter(4, (20.0, 450.0), btype="bandpass", fs=rate, output="sos")
    carrier = sosfiltfilt(sos, rng.standard_normal((m, excitation.shape[1])), axis=0)
    carrier /= np.sqrt(np.mean(carrier ** 2, axis=0))
    e = np.stack([np.interp(t_emg, time, excitation[:, j]) for j in range(excitation.shape[1])],
                 axis=1)
    return t_emg, amplitude * (e + floor) * carrier + noise * rng.standard_normal(carrier.shape)


def write_bipolar_subject(subject: SyntheticSubject, folder: str | Path, *, rate: float = 2000.0,
                          seed: int = 5, mvc: bool = False) -> list[Path]:
    """The synthetic participant as a bipolar-EMG lab would export it: one C3D per trial.

    Each ``<trial>.c3d`` holds the raw EMG of the two groups (:func:`bipolar_emg` of the
    trial's excitation; channels ``EMG_FLE``, ``EMG_EXT`` in V), the measured torque
    (``Torque``, N m, + flexion) and the flexion angle (``Flexion``, deg), all at ``rate``.
    ``subject.json`` has a ``"c3d"`` section naming them (default filter chain,
    normalisation to the trials' maximum, or, with ``mvc``, to ``mvc.c3d``: both groups at
    excitation 1 for 2 s). No MuscleAnalysis files: the kinematics come from the model.
    """
    from carpus.emg.c3d import write_c3d_analogs

    folder = ensure_writable_dir(Path(folder))
    rng = np.random.default_rng(seed)
    groups = tuple(TABLE_I)
    labels = {g: f"EMG_{g.removeprefix('CST_')}" for g in groups}
    files: list[tuple[Path, dict[str, np.ndarray]]] = []
    for tr in subject.trials:
        t_emg, emg = bipolar_emg(tr.time, tr.excitation, rate, rng)
        ch = {labels[g]: emg[:, j] for j, g in enumerate(groups)}
        ch["Torque"] = np.interp(t_emg, tr.time, tr.torque)
        ch["Flexion"] = np.rad2deg(np.interp(t_emg, tr.time, tr.kinematics.angle))
        files.append((folder / f"{tr.name}.c3d", ch))
    if mvc:
        t = np.arange(201) / 100.0
        t_emg, emg = bipolar_emg(t, np.ones((t.size, len(groups))), rate, rng)
        files.append((folder / "mvc.c3d", {labels[g]: emg[:, j] for j, g in enumerate(groups)}))
    section: dict[str, object] = {"channels": labels, "band_hz": [20.0, 450.0],
                                  "lowpass_hz": 6.0, "zero_phase": True,
                                  "normalisation": "mvc" if mvc else "max",
                                  "torque_channel": "Torque", "torque_scale": 1.0,
                                  "angle_channel": "Flexion", "angle_unit": "deg"}
    if mvc:
        section["mvc_trials"] = ["mvc.c3d"]
    info = {
        "format": "carpus.emg.subject/1", "participant": "synthetic-bipolar",
        "description": "carpus synthetic participant, bipolar EMG in C3D files (truth in "
                       "truth.json)",
        "model_rate_hz": subject.settings.model_rate, "coordinate": "flexion",
        "model": "monsabert2018", "posture_rad": {"deviation": 0.0}, "torque_sign": 1.0,
        "groups": GroupMapping().to_dict(), "c3d": section,
        "trials": [{"name": tr.name, "c3d": f"{tr.name}.c3d"} for tr in subject.trials],
    }
    from carpus.emg.forward import save_parameters

    written = []
    for path, ch in files:
        units = ["V" if k.startswith("EMG_") else "N.m" if k == "Torque" else "deg" for k in ch]
        written.append(write_c3d_analogs(path, rate, ch, units=units))
    written.append(save_parameters(subject.truth, folder / "truth.json"))
    written.append(write_json(info, folder / "subject.json"))
    return written
