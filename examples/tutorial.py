# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Recording a mirror-neuron network like a cortex
#
# This tutorial rebuilds, at toy scale, the HM/SOM hierarchy of Elshaw, Weber, Zochios &
# Wermter (*A Mirror Neuron Inspired Hierarchical Network for Action Selection*) and probes
# it the way a neurophysiologist probes F5: record the units in several conditions, classify
# them (mirror, canonical, purely motor, visual), look at time courses and tuning curves,
# export the session to NWB for pynapple, and stimulate one population.
#
# - The **HM area** (a Helmholtz machine) is the F5 analogue, the **SOM area** (a
#   self-organising map) the F6 analogue.
# - A **trial** is one episode of a teacher's behaviour ('go', 'pick', 'lift') in the
#   PyBullet arena, run from a random start; a **subject** is one seed.
# - The model has **rates, not spikes**: every value below is an activation.
#
# It writes only into a temporary folder. Demonstrations and the teacher's docking learner
# are cached in `$MIRROR_ANALYSIS_CACHE` (default `~/.cache/mirror-analysis`): the first run
# trains the learner once, later runs read it back.

# %%
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pynapple as nap

import mirror_analysis as ma
import sim_bullet
from analyses.probing import select_trials
from mirror_analysis.model.config import HMConfig, SOMConfig, TrainingConfig
from mirror_analysis.model.perturb import Perturbation, Perturbed
from mirror_analysis.plots.views import plot_time_courses, plot_tuning_curves
from mirror_analysis.probing import views
from mirror_analysis.probing.formats.nwb import STEP_SECONDS
from mirror_analysis.probing.probes import CONDITIONS, Recording, condition_inputs, record
from mirror_analysis.probing.units.classes import classify_units
from mirror_analysis.probing.units.motor_fields import motor_receptive_fields
from mirror_analysis.probing.units.tables import class_proportions

workdir = tempfile.TemporaryDirectory(prefix="mirror-analysis-tutorial-")
out = Path(workdir.name)
print("cache folder:", sim_bullet.resolve_cache_dir(None))

# %% [markdown]
# ## 1. Record the teacher's demonstrations
#
# The teacher robot loops go -> pick -> lift in the arena (1 unit = 3 cm). One stream trains
# the network; a second stream, from another seed, gives held-out trials it never saw.
# Each row is one control step: the robot's state (`x, y, phi`), what it sees
# (`vision_x, vision_y, vision_phi`), the behaviour and the teacher's action.

# %%
train_demos = sim_bullet.record_demonstrations(6000, seed=1, progress=False)
heldout_demos = sim_bullet.record_demonstrations(1500, seed=2, progress=False)
heldout_demos.head()

# %% [markdown]
# ## 2. Train a quick network
#
# **This is a toy scale**: a 20 x 20 HM area and a 16 x 16 SOM area, trained on 20,000
# examples per layer, so that the notebook runs in seconds. The paper's network has a
# 32 x 32 HM area and a 24 x 24 SOM area, trained on 500,000 examples per layer;
# `mirror-analysis reproduce` trains it over seeds (subjects) and writes the report
# (`mirror-analysis reproduce --with-probing` adds every probing experiment). Numbers here
# illustrate the toolkit; they are not the paper's results.

# %%
config = ma.preset("quick").replace(
    hm=HMConfig(n_rows=20, n_cols=20),
    som=SOMConfig(n_rows=16, n_cols=16),
    training=TrainingConfig(hm_samples=20_000, som_samples=20_000),
)
net = ma.MirrorNetwork(config).fit(train_demos, progress=False)
print(f"HM area {net.hm.grid_shape}, SOM area {net.som.grid_shape}, seed {config.seed}")

# %% [markdown]
# ## 3. Record it
#
# The trials are the first 8 held-out episodes of each behaviour (as the project's probing
# experiments pick them). `record` drives the network through every trial step in each
# condition:
#
# | condition | input | the physiology analogue |
# |---|---|---|
# | `observation` | vision + the teacher's motor command | action observation |
# | `execution` | vision + the instruction (word) | execution |
# | `vision_only` | vision | scene / object presentation |
# | `motor_only` | the motor command | the observed action without the scene |
# | `language_only` | the instruction | execution in the dark |
# | `null` | nothing | the baseline (f(0) = 1/65) |

# %%
trials = select_trials(heldout_demos, episodes_per_behaviour=8)
rec = record(net, trials, CONDITIONS, seed=config.seed)
print(f"{trials['episode'].nunique()} trials, {len(trials)} steps")
print("recorded:", sorted(f"{c}/{p}" for c, p in rec.arrays))
rec.to_frame([("execution", "HM.r2")]).head()

# %% [markdown]
# ## 4. Classify the units
#
# Each HM unit is tested per behaviour x action cell, with the episodes as trials. It is
# *motor-related* when it responds in execution without vision (the instruction alone), or
# in execution with no visual response that could explain it. Then **mirror**: motor-related
# and modulated by the observation increment (observation minus vision only, the observed
# action's own part); **canonical**: motor-related, answers the scene but not the observed
# action; **purely motor**: neither; **visual**: a scene or observation response without a
# motor one; else **unmodulated**. The motor receptive fields (the generative weights onto
# each motor unit) add the `rf_<action>` columns.

# %%
classes = classify_units(rec, motor_rf=motor_receptive_fields(net))
field = classes[classes["definition"] == "field"]
class_proportions(field)

# %% [markdown]
# ## 5. Look at a time course and a tuning curve
#
# The mean activity of each class, aligned to the onset of a behaviour and to changes of the
# teacher's action, in observation and in execution (a PSTH of rates: a mean of
# activations, not a spike count).

# %%
courses = views.time_courses(rec, field)
fig = plot_time_courses(courses)

# %% [markdown]
# A tuning curve: each unit's mean activation to the scene (`vision_only`, `HM.r`) per bin
# of the robot's distance `x` from the front wall, in 10 equal bins over the range the
# trials cover (an empty bin would be NaN). Drawn for the four units with the deepest tuning.

# %%
edges = views.bin_edges(trials["x"].to_numpy(), 10)
tuning = views.tuning_curves(rec, feature="x", condition="vision_only", probe="HM.r", bins=edges)
depth = tuning.groupby("unit")["value"].agg(lambda v: v.max() - v.min())
fig = plot_tuning_curves(tuning[tuning["unit"].isin(depth.nlargest(4).index)])

# %% [markdown]
# ## 6. Export to NWB and open it with pynapple
#
# `to_nwb` writes one NWB 2 file per subject: one time series per probe (the HM area's
# `HM_r`, `HM_r1`, `HM_r2`, the SOM's `SOM_distance`, ...), the robot's position and
# heading, a `trials` table (one row per presented step, with its condition, behaviour and
# actions) and the unit classes in `HM_units`.

# %%
nwb_path = rec.to_nwb(out / "tutorial.nwb", units=field, overwrite=True)
# pynapple warns "Some starts and ends are equal. Removing 1 microsecond!": NWB intervals
# are half-open, [start, stop), so consecutive trial steps touch; pynapple's intervals are
# closed, so it ends each one 1 microsecond early to keep them apart. No sample lies in
# that last microsecond of a step, so nothing is lost: the warning is silenced here.
warnings.filterwarnings("ignore", message="Some starts and ends are equal", category=UserWarning)
nwb = nap.load_file(nwb_path)
print(nwb)

# %%
hm_r = nwb["HM_r"]  # recognition-pass activations: observation, vision only, motor only
print(hm_r)

# %%
nwb_trials = nwb["trials"]
print(nwb_trials)

# %% [markdown]
# The same tuning curve computed by pynapple from the file: `HM_r` against the `x` column of
# the position, over the trial steps of condition `vision_only`, with the same bin edges.

# %%
vision_only = nwb_trials[nwb_trials["condition"] == "vision_only"]
tc_pynapple = nap.compute_tuning_curves(
    hm_r, nwb["position"]["x"], bins=edges, epochs=vision_only, fs=1 / STEP_SECONDS
)  # fs: one sample per control step
tc_toolkit = tuning.pivot(index="unit", columns="bin", values="value").to_numpy()
print("pynapple equals the toolkit:", np.allclose(tc_pynapple.values, tc_toolkit, equal_nan=True))

# %% [markdown]
# The file also gives the recording back exactly, for the toolkit's own analyses.

# %%
back = Recording.from_nwb(nwb_path)
same = back.trials.equals(rec.trials) and all(
    np.array_equal(back.arrays[key], rec.arrays[key]) for key in rec.arrays
)
print("read back exactly:", same)
nwb.close()

# %% [markdown]
# ## 7. Stimulate the mirror units
#
# An electrode-like stimulation: a current of 1.0 (net-input units) is injected into the
# mirror units' net input, *before* the HM transfer function f, so their output stays in
# (0, 1); f(0) = 1/65, and a resting unit reaches 0.5 at a current of log(64) / 2 = 2.08.
# It is applied at both performance steps: step 1 (`HM.r1`, which can act only through the
# SOM winner, the loop) and step 2 (`HM.r2`, the direct path to the motor output), as a
# tonic electrode would. The weights are never changed. We count the execution steps whose
# produced action changes. `mirror_analysis.probing.stimulation` builds the same perturbations
# (`stimulation("HM.both", units, 1.0)`) and measures dose-response curves.

# %%
counts = field["cls"].value_counts()
if counts.get("mirror", 0) > 0:
    target = "mirror"
else:
    target = str(counts.idxmax())
    print(f"this toy network has no mirror units: stimulating the largest class, {target!r}")
units = np.sort(field.loc[field["cls"] == target, "unit"].to_numpy())
stimulated = Perturbed(
    net,
    [
        Perturbation("HM.r1", units, "current", 1.0),
        Perturbation("HM.r2", units, "current", 1.0),
    ],
)
vision, _, language = condition_inputs(net, trials, "execution")
intact_actions = np.asarray(net.perform(vision, language).action)
stimulated_actions = np.asarray(stimulated.perform(vision, language).action)
changed = np.mean(intact_actions != stimulated_actions)
print(f"{len(units)} {target} units driven; the action changes on {changed:.1%} of steps")
pd.crosstab(
    pd.Series(intact_actions, name="intact"), pd.Series(stimulated_actions, name="stimulated")
)

# %% [markdown]
# ## Where next
#
# - `docs/probes.md`: every probing analysis (selectivity maps, population analyses,
#   stimulation, lesions, the claims tested over seeds) and `docs/probe_views.md`.
# - `mirror-analysis reproduce --with-probing`: the paper-scale network over seeds.

# %%
workdir.cleanup()
