# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Static optimisation with joint-reaction limits (Monsabert et al. 2018)
#
# Goislard de Monsabert et al. 2018 (Ann Biomed Eng 46:71) estimate the forces of seven
# wrist muscles during a 1-s flexion-extension task (70° sin 2πt) by static optimisation:
# per frame, minimise Σ(f/PCSA)² subject to the moment balance, 0 ≤ f ≤ σ_max·PCSA and
# limits on the direction of the joint-reaction force (JRF). This tutorial
#
# 1. checks the model's geometry against the extremes the paper reports (Results),
# 2. solves the task in both postures and sets the peak forces beside Figs. 6-7,
# 3. compares two datasets: the model's PCSAs against `examples/data/pcsa.csv`.
#
# Run it as a script (`python docs/tutorials/static_opt_monsabert2018.py`, a few
# seconds) or open it as a notebook with jupytext. Figures go to `tutorial_figures/`.

# %%
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # scripts and tests; in a notebook the figures show inline as well
import matplotlib.pyplot as plt
import numpy as np

import carpus
from carpus.dynamics.gravity import gravity_vector
from carpus.dynamics.motion import sine_motion
from carpus.geometry.sweep import sweep_coordinate
from carpus.io.validate import read_pcsa_csv
from carpus.models.variants import with_pcsa
from carpus.optimization import JointReactionLimits, StaticOptimizationProblem, static_optimization
from carpus.optimization.compare import compare_forces
from carpus.plot.report import paper_values

FIGURES = Path("tutorial_figures")
FIGURES.mkdir(exist_ok=True)
PAPER = paper_values()["monsabert2018"]  # the numbers the paper prints, with their source
model = carpus.load_model("monsabert2018")
print(model.muscle_names, model.coordinate_names)

# %% [markdown]
# ## 1. Geometry against the paper's extremes
#
# Excursion = max − min of the muscle-tendon length over FE −50…50° (RUD −15…15°);
# FE moment arms: the extremes of |r| over the range; RUD: the smallest and largest
# per-muscle peak |r|.

# %%
fe = sweep_coordinate(model, "flexion", np.deg2rad(np.arange(-50.0, 50.5, 0.5)))
rud = sweep_coordinate(model, "deviation", np.deg2rad(np.arange(-15.0, 15.5, 0.5)))
names = model.muscle_names
ours_mm = {
    "fe_excursion": fe.total_excursion() * 1e3,
    "fe_moment_arm": (np.abs(fe.moment_arms[:, :, 0]).min(axis=0), np.abs(fe.moment_arms[:, :, 0]).max(axis=0)),
    "rud_excursion": rud.total_excursion() * 1e3,
    "rud_moment_arm": np.abs(rud.moment_arms[:, :, 1]).max(axis=0) * 1e3,
}
geometry = {}
for key, ref in PAPER["geometry_mm"].items():
    quantity, end = key.rsplit("_", 1)
    values = ours_mm[quantity]
    if quantity == "fe_moment_arm":  # smallest |r| anywhere, largest |r| anywhere
        values = values[0] * 1e3 if end == "min" else values[1] * 1e3
    i = int(np.argmin(values) if end == "min" else np.argmax(values))
    geometry[key] = {"paper": (ref["muscle"], ref["value"]), "carpus": (names[i], round(float(values[i]), 1))}
    print(f"{ref['what']:45s} paper {ref['muscle']:4s} {ref['value']:5.1f} mm   "
          f"carpus {names[i]:4s} {values[i]:5.1f} mm")

# %%
fig, ax = plt.subplots(figsize=(7, 3.5))
keys = list(geometry)
x = np.arange(len(keys))
ax.bar(x - 0.2, [geometry[k]["paper"][1] for k in keys], 0.4, label="Monsabert 2018 (Results)")
ax.bar(x + 0.2, [geometry[k]["carpus"][1] for k in keys], 0.4, label="carpus")
ax.set_xticks(x, [f"{k}\n{geometry[k]['paper'][0]}/{geometry[k]['carpus'][0]}" for k in keys],
              fontsize=6, rotation=30)
ax.set_ylabel("mm")
ax.set_title("Geometry extremes: paper vs carpus (muscle: paper/carpus)")
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(FIGURES / "static_opt_geometry.png", dpi=100)

# %% [markdown]
# ## 2. The task in both postures, with the JRF limits
#
# Gravity acts on the hand palm-down or thumb-up; the JRF direction limits are the
# paper's (α 30° dorsal / 60° palmar, β 85° radial / 30° ulnar). One convex QP per frame
# at 100 Hz.

# %%
motion = sine_motion(model)  # 70 deg sin(2 pi t), 1 s at 100 Hz
angle = np.rad2deg(motion.q[:, model.coordinate("flexion")])
results = {}
for posture in ("palm-down", "thumb-up"):
    problem = StaticOptimizationProblem(model=model, motion=motion, gravity=gravity_vector(model, posture),
                                        jrf=JointReactionLimits.monsabert2018())
    results[posture] = static_optimization(problem)
    print(f"{posture}: {int(results[posture].solved.sum())} of {len(motion.t)} frames solved")

peaks = {}
for posture, items in PAPER["peak_forces_N"].items():
    res = results[posture]
    for item in items:
        j = res.muscle_names.index(item["muscle"])
        f = res.forces[:, j]
        if " at " not in item["what"]:  # a peak: carpus's peak, wherever it falls
            value, when = float(np.nanmax(f)), float(res.t[np.nanargmax(f)])
        else:  # the paper's value at a given instant
            k = int(np.argmin(np.abs(res.t - item["time_s"])))
            value, when = float(f[k]), float(res.t[k])
        peaks[(posture, item["muscle"])] = (item["value"], value, when)
        print(f"{posture:9s} {item['what']:32s} paper {item['value']:5.1f} N   carpus {value:6.1f} N "
              f"(t = {when:.2f} s, {value / item['value']:.2f}x)")

# %% [markdown]
# The pattern is the paper's: the extensors carry the palm-down load over most of the
# cycle and peak at 0.75 s, and FCU co-contracts around 0.75 s only because of the JRF
# limit. The magnitudes are within a factor of 3 of Figs. 6-7 except FCR (about 4): the
# binding 60° limit sits on a knife edge, where 2 mm of wrap-cylinder position moves FCU
# from 148 N to 28 N (docs/static_opt.md, spec §3.12.7). The ★ markers show the paper's
# values.

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
for ax, (posture, res) in zip(axes, results.items(), strict=True):
    for j, m in enumerate(res.muscle_names):
        line, = ax.plot(res.t, np.round(res.forces[:, j], 3), label=m)  # rounded: no 1e-10 N jitter
        for item in PAPER["peak_forces_N"][posture]:
            if item["muscle"] == m:
                t_ref = item["time_s"] if item["time_s"] is not None else peaks[(posture, m)][2]
                ax.plot(t_ref, item["value"], marker="*", ms=12, color=line.get_color(), mec="k",
                        linestyle="none")
    ax.set_title(f"{posture}, JRF limits on (★ = Monsabert 2018 Figs. 6-7)", fontsize=9)
    ax.set_xlabel("time (s)")
axes[0].set_ylabel("muscle force (N)")
axes[1].legend(fontsize=7, ncol=2)
fig.tight_layout()
fig.savefig(FIGURES / "static_opt_forces_vs_paper.png", dpi=100)

# %% [markdown]
# ## 3. Comparing datasets: PCSAs
#
# `examples/data/pcsa.csv` holds the model's own PCSAs × 1.1 (a "10 % stronger
# participant", an illustration). With the stress objective Σ(f/PCSA)², scaling every
# PCSA by the same factor c scales the objective by 1/c² and the upper bounds by c, so
# the optimum is the same forces wherever the upper bounds are inactive: the difference
# should be solver noise. (The `carpus compare-datasets` command does the same from the
# shell and writes the figures and `comparison.json`.)

# %%
pcsa = read_pcsa_csv("examples/data/pcsa.csv", model.muscle_names)
stronger = with_pcsa(model, pcsa)
base = results["palm-down"]
variant = static_optimization(StaticOptimizationProblem(
    model=stronger, motion=motion, gravity=gravity_vector(stronger, "palm-down"),
    jrf=JointReactionLimits.monsabert2018()))
cmp = compare_forces(base, variant)
largest_difference_n = float(np.nanmax(np.abs(cmp.difference)))
print(f"largest force difference, PCSA x 1.1 vs the model's: {largest_difference_n:.2e} N "
      f"({cmp.largest[0]} at {cmp.largest[1]:.2f} s)")

# %%
fig, ax = plt.subplots(figsize=(6, 3))
for j, m in enumerate(cmp.muscle_names):
    ax.plot(cmp.t, cmp.difference[:, j], label=m)
ax.set_xlabel("time (s)")
ax.set_ylabel("force difference (N)")
ax.set_title("PCSA x 1.1 minus the model's PCSAs (palm-down): ~0, as expected", fontsize=9)
ax.legend(fontsize=7, ncol=4)
fig.tight_layout()
fig.savefig(FIGURES / "static_opt_pcsa_comparison.png", dpi=100)
plt.close("all")

# %%
RESULTS = {"geometry": geometry, "peaks": peaks, "largest_pcsa_difference_N": largest_difference_n,
           "solved": {p: int(r.solved.sum()) for p, r in results.items()}, "n_frames": len(motion.t)}
