# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Forward dynamics of an OpenSim model (`carpus.simulate`)
#
# `carpus.simulate(model, controls, t_span)` integrates the skeleton and the muscles
# (activation dynamics, elastic tendons as the `.osim` classes say) of any model with
# mass. This tutorial runs `wrist_hand_wrist6.osim` (a 0.45-kg hand, flexion and
# deviation free, six Schutte1993 muscles) under constant excitations (ECRB and FCU 0.2,
# the others 0.01) and compares it with OpenSim 4.6's own `Manager` run of the same job
# (docs/forward_opensim_reference.md: accuracy 1e-8, checked by
# tests/dynamics/test_opensim_forward_reference.py). No paper gives numbers for this
# job; OpenSim is the reference. Then it runs a small batch over ECRB's excitation and the
# built-in `monsabert2018` model under a controls table.
#
# It needs the OpenSim models in `../shared/data/opensim/` (a checkout beside
# `shared/`). Run it as a script (`python docs/tutorials/forward_opensim_model.py`, a
# few seconds) or open it as a notebook with jupytext. Figures go to
# `tutorial_figures/`.

# %%
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # scripts and tests; in a notebook the figures show inline as well
import matplotlib.pyplot as plt
import numpy as np

import carpus
from carpus.dynamics.controls import ConstantControls, TableControls
from carpus.dynamics.integrators import ExplicitSettings
from carpus.io import read_table

FIGURES = Path("tutorial_figures")
FIGURES.mkdir(exist_ok=True)
MODEL_FILE = Path("../shared/data/opensim/wrist_hand_wrist6.osim")
#: OpenSim 4.6 Manager, the file's Schutte1993 muscles, accuracy 1e-8: (deviation,
#: flexion) in degrees at t = 0.25 s and 0.5 s (docs/forward_opensim_reference.md).
OPENSIM_DEG = {0.25: (20.872496, -22.003899), 0.5: (15.926594, -18.198318)}

# %% [markdown]
# ## One run against OpenSim

# %%
model = carpus.load_model(MODEL_FILE)
print(model.coordinate_names, model.muscle_names)
controls = ConstantControls(values={"ECRB": 0.2, "FCU": 0.2}, default=0.01)
sim = carpus.simulate(model, controls, (0.0, 0.5), settings=ExplicitSettings(rtol=1e-8))
print(f"status {sim.message[0]}, {int(sim.n_steps[0])} steps")
dev, flex = model.coordinate("deviation"), model.coordinate("flexion")
q_deg = np.rad2deg(sim.q[0])
errors = {}
for t_ref, (d_ref, f_ref) in OPENSIM_DEG.items():
    k = int(np.argmin(np.abs(sim.t - t_ref)))
    errors[t_ref] = (q_deg[k, dev] - d_ref, q_deg[k, flex] - f_ref)
    print(f"t = {t_ref:4.2f} s: deviation {q_deg[k, dev]:9.5f} (OpenSim {d_ref:9.5f}), "
          f"flexion {q_deg[k, flex]:9.5f} (OpenSim {f_ref:9.5f}) deg")
max_error_deg = float(np.max(np.abs(list(errors.values()))))
print(f"largest difference from OpenSim: {max_error_deg:.2e} deg")

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
for j, name in ((dev, "deviation"), (flex, "flexion")):
    line, = axes[0].plot(sim.t, q_deg[:, j], label=f"{name} (carpus)")
    ref = [OPENSIM_DEG[t][0 if name == "deviation" else 1] for t in OPENSIM_DEG]
    axes[0].plot(list(OPENSIM_DEG), ref, "o", mfc="none", ms=9, color=line.get_color(),
                 label=f"{name} (OpenSim 4.6)")
axes[0].set_xlabel("time (s)")
axes[0].set_ylabel("angle (deg)")
axes[0].set_title("wrist_hand_wrist6.osim, ECRB = FCU = 0.2", fontsize=9)
axes[0].legend(fontsize=7)
for i, m in enumerate(sim.muscle_names):
    axes[1].plot(sim.t, sim.tendon_force[0, :, i], label=m)
axes[1].set_xlabel("time (s)")
axes[1].set_ylabel("tendon force (N)")
axes[1].legend(fontsize=7, ncol=2)
fig.tight_layout()
fig.savefig(FIGURES / "forward_vs_opensim.png", dpi=100)

# %% [markdown]
# ## A batch: three ECRB excitations in one call
#
# A sequence of controls makes a batch: the members share the compiled model and run in
# threads. More ECRB extends the wrist further (flexion < 0).

# %%
levels = (0.1, 0.2, 0.4)
batch = carpus.simulate([model] * 3, [ConstantControls(values={"ECRB": a, "FCU": 0.2}, default=0.01)
                                      for a in levels], (0.0, 0.5), settings=ExplicitSettings(rtol=1e-6))
final_flexion = np.rad2deg(batch.q[:, -1, flex])
for a, f in zip(levels, final_flexion, strict=True):
    print(f"ECRB excitation {a:.1f}: flexion at 0.5 s {f:7.2f} deg")

# %% [markdown]
# ## The built-in Monsabert wrist under a controls table
#
# `examples/data/controls.sto` ramps ECRB and FCU from 0.01 to 0.3 over 1 s. The built-in
# models have no fibre rule in their data, so they run with rigid tendons (here with
# Thelen 2003 curves).

# %%
mons = carpus.load_model("monsabert2018")
table = read_table("examples/data/controls.sto")
columns = [j for j, label in enumerate(table.labels) if label != "time"]
ramp = TableControls(time=table.data[:, table.labels.index("time")], values=table.data[:, columns],
                     names=tuple(table.labels[j] for j in columns), source="examples/data/controls.sto")
run = carpus.simulate(mons, ramp, (0.0, 0.5), curves="thelen2003")
mons_deg = np.rad2deg(run.q[0])

fig, ax = plt.subplots(figsize=(6, 3))
for j, c in enumerate(mons.coordinate_names):
    ax.plot(run.t, mons_deg[:, j], label=c)
ax.set_xlabel("time (s)")
ax.set_ylabel("angle (deg)")
ax.set_title("monsabert2018 under examples/data/controls.sto", fontsize=9)
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(FIGURES / "forward_monsabert_controls.png", dpi=100)
plt.close("all")

# %%
RESULTS = {"max_error_vs_opensim_deg": max_error_deg, "final_flexion_by_ecrb_deg": final_flexion.tolist(),
           "monsabert_final_deg": mons_deg[-1].tolist(), "status": [int(s) for s in batch.status]}
