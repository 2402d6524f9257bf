# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # EMG-driven torque estimation (the CEINMS pipeline), from HD-EMG to torque
#
# Two cumulative spike trains (CSTs) of motor-unit discharges, one per muscle group
# (CST_FLE → FCR, FCU, FDSR; CST_EXT → ECRL, ECRB, ECU), drive six Hill muscle-tendon
# units about wrist flexion-extension: 2-Hz low-pass → normalisation → CEINMS activation
# → Hill MTU → torque. The model is calibrated on some trials and scored on held-out ones
# by the Pearson R and RMSE of the cycle-averaged torque; the stroke study reports
# R = 0.89-0.99 across participants. This tutorial
#
# 1. makes a synthetic participant whose true parameters are known,
# 2. calibrates on two trials and scores the held-out ones against the paper's R range,
#    and the calibrated parameters against the truth,
# 3. decomposes a short synthetic HD-EMG recording into motor units and checks the
#    decomposed CST against the true one (the front end that gives the CSTs).
#
# Run it as a script (`python docs/tutorials/emg_driven_ceinms.py`, a few seconds) or
# open it as a notebook with jupytext. Figures go to `tutorial_figures/`.

# %%
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # scripts and tests; in a notebook the figures show inline as well
import matplotlib.pyplot as plt
import numpy as np

import carpus.emg.hdemg as hd
from carpus import emg
from carpus.emg.synthetic import SyntheticSettings, synthetic_subject
from carpus.plot.report import paper_values

FIGURES = Path("tutorial_figures")
FIGURES.mkdir(exist_ok=True)
PAPER = paper_values()["emg"]  # the R range of the stroke study, with its source

# %% [markdown]
# ## 1. A synthetic participant
#
# Four trials of sinusoidal flexion-extension (±45°) at different frequencies and
# activity levels, 4 cycles each; the torque is the true model's plus 0.05 N m noise.

# %%
subject = synthetic_subject(SyntheticSettings(n_trials=4, n_cycles=4,
                                              frequencies=(0.5, 0.4, 0.6, 0.45)))
for tr in subject.trials:
    print(f"{tr.name}: {tr.time[-1]:.1f} s, torque {tr.torque.min():6.2f} .. {tr.torque.max():5.2f} N m")

# %% [markdown]
# ## 2. Calibrate on two trials, score the held-out ones
#
# The fast optimiser (Levenberg-Marquardt from the default MoBL-ARMS-based parameters)
# with a small budget; `fit` then `evaluate` each trial. The participant's mean uses the
# held-out trials only.

# %%
calibration = ("trial3", "trial4")
model = emg.EMGDrivenModel(parameters=emg.default_parameters(), n_starts=1, max_evaluations=20)
model.fit([subject.trials[2], subject.trials[3]])
evaluations = [model.evaluate(tr) for tr in subject.trials]
summary = emg.participant_summary(evaluations, calibration_trials=calibration)
lo, hi = PAPER["r_range"]
for e in evaluations:
    role = "calibration" if e.name in calibration else "held out"
    print(f"{e.name} ({role:11s}): R = {e.r:.4f}, RMSE = {e.rmse:.3f} N m over {e.n_cycles} cycles")
print(f"held-out mean R = {summary['r_mean']:.4f} (paper: {lo}-{hi} per participant), "
      f"RMSE = {summary['rmse_mean_Nm']:.3f} N m")

# %% [markdown]
# The synthetic torque comes from the same model family as the one calibrated, so the
# held-out R comes out near 1, above the paper's range (real torque has unmodelled
# contributions). The truth is known here, so the calibrated parameters can be checked
# too: the strength coefficients (the MTUs' F_max scale) against the true ones.

# %%
truth = subject.truth
fitted = model.parameters_
strength_ratio = np.asarray(fitted.muscles.strength) / np.asarray(truth.muscles.strength)
strength_error = np.abs(strength_ratio - 1.0)
print("strength coefficient, fitted / true:", dict(zip(fitted.muscles.names, np.round(strength_ratio, 3).tolist())))

# %%
fig, axes = plt.subplots(1, len(evaluations), figsize=(12, 3), sharey=True)
x = np.linspace(0, 100, 101)
for ax, e in zip(axes, evaluations, strict=True):
    role = "calibration" if e.name in calibration else "held out"
    ax.fill_between(x, e.measured_mean - e.measured_sd, e.measured_mean + e.measured_sd,
                    color="k", alpha=0.15, label="measured ± SD over cycles")
    ax.plot(x, e.measured_mean, "k-", lw=2.5, label="measured (cycle mean)")
    ax.plot(x, e.estimated_mean, "C1--", lw=1.5, label="estimated (cycle mean)")
    ax.set_title(f"{e.name} ({role}): R {e.r:.3f}", fontsize=9)
    ax.set_xlabel("% of cycle")
axes[0].set_ylabel("FE torque (N m)")
axes[0].legend(fontsize=7)
fig.suptitle(f"EMG-driven torque; the stroke study's R range: {lo}-{hi}", fontsize=10)
fig.tight_layout()
fig.savefig(FIGURES / "emg_torque_vs_measured.png", dpi=100)

# %% [markdown]
# ## 3. The HD-EMG front end: decomposition into motor units
#
# In the study the CSTs come from two 64-channel HD-EMG grids decomposed into motor
# units. Here a 4-s synthetic recording (one 32-channel grid, the generator's ground truth
# known) is decomposed; the CST of the decomposed units, low-passed at 2 Hz as the
# pipeline does, is compared with the CST of the true discharges.

# %%
syn = hd.generate(hd.GeneratorSettings(duration=4.0, groups=("CST_FLE",), layout="GR10MM0804",
                                       n_units=12, level=0.5, amplitude=200e-6, seed=3))
with warnings.catch_warnings():
    warnings.simplefilter("ignore", hd.NoMotorUnitsWarning)
    dec = hd.decompose(syn.recording, hd.DecompositionSettings(iterations=30))
fs = syn.recording.sample_rate
n = syn.recording.data.shape[0]
match = hd.match_units(syn.discharges.units["CST_FLE"], [u.times for u in dec.grid_units("CST_FLE")], fs)
true_env = emg.envelope(syn.discharges.cst("CST_FLE", fs, n), fs)  # 2-Hz low-passed CSTs
dec_env = emg.envelope(dec.cst("CST_FLE"), fs)
keep = slice(int(0.5 * fs), n - int(0.5 * fs))  # the filter's end effects left out
cst_r = emg.pearson_r(true_env[keep], dec_env[keep])
roa = match.roa[np.arange(len(dec.units)), match.true_index]
print(f"{len(dec.units)} units decomposed, {match.n_matched} matched to true units "
      f"(RoA {np.round(roa, 3).tolist()}); decomposed vs true CST envelope: R = {cst_r:.3f}")

# %%
t = np.arange(n) / fs
fig, ax = plt.subplots(figsize=(7, 3))
ax.plot(t, true_env / true_env[keep].max(), "k-", lw=2.5, label=f"true discharges ({len(syn.active_units('CST_FLE'))} active units)")
ax.plot(t, dec_env / dec_env[keep].max(), "C1--", label=f"decomposed ({len(dec.units)} units)")
ax.axvspan(0, 0.5, color="0.9")
ax.axvspan(t[-1] - 0.5, t[-1], color="0.9", label="filter end effects (not scored)")
ax.set_xlabel("time (s)")
ax.set_ylabel("CST envelope (normalised)")
ax.set_title(f"HD-EMG decomposition: CST of decomposed vs true units, R = {cst_r:.3f}", fontsize=9)
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(FIGURES / "emg_hdemg_cst.png", dpi=100)
plt.close("all")

# %%
RESULTS = {"r": {e.name: float(e.r) for e in evaluations}, "rmse_Nm": {e.name: float(e.rmse) for e in evaluations},
           "held_out_r_mean": summary["r_mean"], "held_out_trials": summary["trials"],
           "strength_relative_error": [float(v) for v in strength_error],
           "hdemg": {"n_units": len(dec.units), "n_matched": match.n_matched,
                     "min_roa": float(roa.min()) if roa.size else None, "cst_r": float(cst_r)}}
