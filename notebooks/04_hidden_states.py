# %% [markdown]
# # Hidden states of the first DyKAN layer, by manipulation (the paper's Fig. 5)
#
# The paper (V-B) maps the first DyKAN hidden layer's states of the actor and both critics
# while a skill runs, 20,000 per manipulation, to 2-D with t-SNE: the manipulations form
# separate clusters, though no subtask id is in S.
#
# Here: each skill in `RUNS` plays skill episodes of each of its manipulations (its mean
# action, as the planner runs it; MJX on an accelerator, else C MuJoCo), the states S
# it meets are kept per manipulation (`HIKER_NB_SAMPLES`; default the paper's 20,000 on an
# accelerator, 1,000 on CPU), normalised as in its training, and passed through each
# network's first hidden layer; t-SNE (scikit-learn) maps them to 2-D.
#
# The shipped skills (`hiker_jax/checkpoints/hiker/skill1`, `skill2`) are exported: they
# hold the actor only. The critics live in a training run's checkpoint
# (`RUN/checkpoints/<iteration>/`): set `HIKER_NB_RUNS` to run directories (`:` between
# them) to draw them too.

# %%
import os

import jax

if os.path.basename(os.getcwd()) == "notebooks" and os.path.isdir("../hiker_jax"):
    os.chdir("..")  # Jupyter starts in notebooks/
SMALL = os.environ.get("HIKER_NB_SMALL") == "1"
FIGURES = os.environ.get("HIKER_FIGURES", "docs/figures")
RUNS = os.environ.get("HIKER_NB_RUNS", os.pathsep.join(
    ["hiker_jax/checkpoints/hiker/skill1", "hiker_jax/checkpoints/hiker/skill2"])).split(os.pathsep)
ACCELERATOR = jax.default_backend() != "cpu"
BACKEND = "mjx" if ACCELERATOR else "mujoco"
SAMPLES = 60 if SMALL else int(os.environ.get("HIKER_NB_SAMPLES", 20_000 if ACCELERATOR else 1_000))
WORLDS = 2 if SMALL else (256 if ACCELERATOR else 16)  # episodes per manipulation and round
STEPS = 40 if SMALL else None  # decisions per episode (None: to the cap)
SEED = 0

# %%
from functools import partial

import numpy as np
from sklearn.metrics import silhouette_score

from hiker_jax import analysis, plots

panels, notes = {}, []
for path in RUNS:
    nets = analysis.load_networks(path)
    model = analysis.chain_label(nets.config.to_dict())
    obs, label = analysis.collect_skill_states(nets.policy, SAMPLES, WORLDS, noise_cm=nets.config.noise_cm,
                                               backend=BACKEND, seed=SEED, steps=STEPS)
    counts = {int(s): int((label == s).sum()) for s in np.unique(label)}
    x = nets.normalize(obs)
    print(f"{model} ({path}, {nets.config.name}, iteration {nets.policy.step}): states per manipulation {counts}")
    print(f"  silhouette of the manipulations in S itself:   {silhouette_score(np.asarray(x), label):+.3f}")
    for role in analysis.ROLES:
        column = analysis.ROLE_LABELS[role]
        if role not in nets.networks:
            panels[(model, column)] = None
            notes.append(f"{model}: no {column} in {path} (an exported policy holds the actor only)")
            continue
        network, variables = nets.networks[role]
        h = np.asarray(jax.jit(partial(analysis.first_hidden, network))(variables, x))
        print(f"  silhouette in the {column}'s first hidden layer ({h.shape[1]} units): "
              f"{silhouette_score(h, label):+.3f}")
        panels[(model, column)] = (analysis.tsne(h, seed=SEED), label)
print("\n".join(notes))

# %% [markdown]
# The silhouette score (scikit-learn, in the original space, not the 2-D map) is +1 for
# perfectly separated manipulations, 0 for overlapping ones; S itself is the baseline a
# layer that separates the manipulations better than its input would beat.

# %%
# A network no run has is left out; one only some have is an empty panel.
present = {column for (_, column), value in panels.items() if value is not None}
fig = plots.plot_tsne({k: v for k, v in panels.items() if k[1] in present},
                      missing="not in an exported policy\n(set HIKER_NB_RUNS to a run directory)")
if present != set(analysis.ROLE_LABELS.values()):
    fig.suptitle("critics: not in the runs given (exported policies hold the actor only)", fontsize=9, y=1.02)
plots.show(fig, f"{FIGURES}/fig5_tsne.png")
