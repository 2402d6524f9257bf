# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # FES-induced tremor: forward simulation of the Yao 2012 wrist
#
# Yao, Zhang & Hayashibe 2012 (EMBC, pp. 4823-4826) stimulate ECRB and FCU with 20-Hz
# FES pulses in anti-phase 5-Hz bursts (ECRB 300 µs, FCU 400 µs) and simulate the 3-DoF
# wrist's tremor (Figs. 3-4). This tutorial runs the paper's protocol, measures the
# tremor, sets it beside the paper's figures (their axis ranges and the 5-Hz burst
# frequency: the paper prints no other numbers) and runs small batches over the damping,
# whose value the paper's text lost.
#
# Run it as a script (`python docs/tutorials/tremor_yao2012.py`, a few seconds) or open
# it as a notebook with jupytext. Figures go to `tutorial_figures/`.

# %%
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # scripts and tests; in a notebook the figures show inline as well
import matplotlib.pyplot as plt
import numpy as np

from carpus.activation import StimulationProtocol
from carpus.dynamics.tremor import tremor_metrics
from carpus.models.yao2012 import Yao2012Parameters
from carpus.models.yao2012_tremor import simulate_yao2012
from carpus.plot.report import paper_values

FIGURES = Path("tutorial_figures")
FIGURES.mkdir(exist_ok=True)
PAPER = paper_values()["yao2012"]  # Figs. 3-4 axis ranges and the burst frequency, with the source
params = Yao2012Parameters()  # every default named, with its unit and status
protocol = StimulationProtocol.yao2012()  # ECRB 300 us / FCU 400 us, anti-phase 5-Hz bursts
DURATION = 2.0  # s (the paper shows 5 s; 2 s keep the tutorial quick)

# %% [markdown]
# ## The paper's protocol, with carpus's defaults and with more damping
#
# `simulate_yao2012` returns a `TremorResult`: angles, velocities and accelerations
# (rad), activations, fatigue, pulse widths (s) and forces (N) on a 1-ms grid. Yao's
# passive-moment constants and damping were lost in the PDF extraction; carpus's
# defaults (fits to Monsabert 2018's passive curves, B = 0.03 N m s/rad guessed) are much
# softer than whatever produced Figs. 3-4 (docs/tremor.md). A batch runs the defaults
# and a damping of 1 N m s/rad on every DoF (an illustration, not a value recovered from
# the paper) in one call.

# %%
DAMPED = {"B_FE": 1.0, "B_RUD": 1.0, "B_PS": 1.0}  # N m s/rad
batch = simulate_yao2012(params, protocol, (0.0, DURATION), batch=[{}, DAMPED])
runs = {"defaults (B = 0.03)": batch.member(0), "B = 1 N m s/rad": batch.member(1)}
summary = {}
for label, traj in runs.items():
    metrics = tremor_metrics(traj).summary()
    deg = np.rad2deg(traj.angles)
    late = traj.time >= 0.05
    summary[label] = {"metrics": metrics, "angle_range_deg": (float(deg.min()), float(deg.max())),
                      "peak_acc_deg_s2": float(np.abs(np.rad2deg(traj.accelerations[late])).max())}
    print(label)
    for j, c in enumerate(traj.coordinate_names):
        m = metrics[c]
        print(f"  {c:9s}: {m['dominant_frequency_hz']:5.2f} Hz, RMS {m['rms_deg']:5.2f} deg, "
              f"range {deg[:, j].min():6.1f} .. {deg[:, j].max():5.1f} deg, "
              f"RMS acceleration {m['rms_acc_deg_s2']:7.0f} deg/s^2")

# %% [markdown]
# ## Against Figs. 3 and 4
#
# The shaded bands are the ranges of the paper's plotted axes (Fig. 3: −20…50°; Fig. 4:
# −300…400 deg/s²); the paper's traces lie inside them. The first 50 ms are left out of
# the acceleration panels: the onset of the first pulse makes a spike there that would
# set the scale. With the defaults the angles leave Fig. 3's axis and the accelerations
# are ~50× Fig. 4's; more damping brings both towards the paper's ranges (docs/tremor.md:
# about 3 N m s/rad reaches Fig. 4's). The frequency (5 Hz, the bursts') agrees in both.

# %%
lo, hi = PAPER["fig3_angle_axis_deg"]
alo, ahi = PAPER["fig4_acceleration_axis_deg_s2"]
fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
for col, (label, traj) in enumerate(runs.items()):
    t, late = traj.time, traj.time >= 0.05
    ax = axes[:, col]
    for i, m in enumerate(traj.muscle_names):
        ax[0].plot(t, traj.pulse_width[:, i] * 1e6, label=m)
    ax[0].set_ylabel("pulse width (µs)")
    ax[0].set_ylim(-20, 560)  # room for the legend above the bursts
    ax[0].legend(fontsize=7, loc="upper right", ncol=4)
    ax[0].set_title(f"{label}: compare Yao 2012 Figs. 3-4", fontsize=10)
    ax[1].axhspan(lo, hi, color="0.9", label="Fig. 3 axis range")
    ax[2].axhspan(alo, ahi, color="0.9", label="Fig. 4 axis range")
    for j, c in enumerate(traj.coordinate_names):
        ax[1].plot(t, np.rad2deg(traj.angles[:, j]), label=c)
        ax[2].plot(t[late], np.rad2deg(traj.accelerations[late, j]), label=c, lw=0.8)
    ax[1].set_ylabel("angle (deg)")
    ax[2].set_ylabel("angular acceleration (deg/s²)")
    ax[2].set_xlabel("time (s)")
    for a in ax[1:]:
        a.legend(fontsize=7, loc="lower left", ncol=4, framealpha=0.8)
fig.tight_layout()
fig.savefig(FIGURES / "tremor_vs_yao2012.png", dpi=100)

for label, row in summary.items():
    a0, a1 = row["angle_range_deg"]
    print(f"{label}: angles {a0:.1f} .. {a1:.1f} deg (Fig. 3 axis {lo:g} .. {hi:g}); peak |acceleration| "
          f"after 50 ms {row['peak_acc_deg_s2']:.0f} deg/s^2 (Fig. 4 axis {alo:g} .. {ahi:g})")

# %% [markdown]
# ## The amplitude against the FE damping
#
# Three values of `B_FE` in one batch call (members sharing their muscle paths run
# together): the tremor stays at the paper's 5 Hz and its amplitude falls as the damping
# grows.

# %%
dampings = (0.3, 1.0, 3.0)  # N m s/rad
sweep = tremor_metrics(simulate_yao2012(params, protocol, (0.0, DURATION),
                                        batch=[{"B_FE": b} for b in dampings]))
rms_fe = np.rad2deg(sweep.rms[:, 0])
for b, r, f in zip(dampings, rms_fe, sweep.dominant_frequency[:, 0], strict=True):
    print(f"B_FE = {b:3.1f} N m s/rad: FE RMS {r:5.2f} deg at {f:.2f} Hz")

fig, ax = plt.subplots(figsize=(5, 3))
ax.semilogx(dampings, rms_fe, "o-")
ax.set_xlabel("B_FE (N m s/rad)")
ax.set_ylabel("FE tremor RMS (deg)")
ax.set_title(f"Damping sweep (the paper's bursts: {PAPER['tremor_frequency_hz']:g} Hz)", fontsize=9)
fig.tight_layout()
fig.savefig(FIGURES / "tremor_damping.png", dpi=100)
plt.close("all")

# %%
RESULTS = {"runs": summary, "rms_fe_by_damping_deg": dict(zip(dampings, map(float, rms_fe), strict=True)),
           "dominant_frequency_by_damping_hz": [float(f) for f in sweep.dominant_frequency[:, 0]]}
