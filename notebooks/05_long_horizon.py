# %% [markdown]
# # Long-horizon success (the paper's Fig. 6) from evaluate.py's JSON
#
# Fig. 6: success rate per evaluation case (case c needs the last c manipulations) and
# observation-noise level, 1,000 episodes per cell, methods side by side. `evaluate.py
# --json` writes exactly these cells; this notebook draws them with the same function as
# `evaluate.py --png` (`hiker_jax.plots.plot_heatmap`). Drawn here: the three methods on MJX
# (GPU), joined from 19 runs by `evaluate.py --merge`. Set `HIKER_NB_EVAL` to other JSON
# files (separated by `:`); their cells are drawn together, one panel per method. The C
# MuJoCo table (CPU) is `results/cpu-2026-12-24/fig6_hiker_ftplanner_cpu_1000.json.gz`,
# `results/cpu-2026-12-18/fig6_roman_cpu_1000.json.gz`, `results/cpu-2026-12-12/fig6_expert_cpu_1000.json`
# and `results/cpu-2026-12-19/fig6_expert_cpu_1000_1.0_1.5.json`.

# %%
import os

if os.path.basename(os.getcwd()) == "notebooks" and os.path.isdir("../hiker_jax"):
    os.chdir("..")  # Jupyter starts in notebooks/; paths are from the root
SMALL = os.environ.get("HIKER_NB_SMALL") == "1"  # nothing here is slow
FIGURES = os.environ.get("HIKER_FIGURES", "docs/figures")
EVAL = os.environ.get("HIKER_NB_EVAL", "results/h200-2026-12-24/fig6_mjx_1000.json.gz").split(os.pathsep)

# %%
import numpy as np

from hiker_jax import analysis, evaluation, plots

cells = []
for path in EVAL:
    meta, found = analysis.load_evaluation(path)
    cells.extend(found)
    print(f"{path}: {', '.join(meta['methods'])}; noise {meta['noises']} cm; cases {meta['cases']}; "
          f"{meta['episodes']} episodes per cell; backend {meta['backend']} on {meta['device']}; "
          f"seed {meta['seed']}; {meta['wall_s']:.0f} s")
    for part in meta.get("parts") or [meta]:  # a table joined by evaluate.py --merge has parts
        print(f"  command: {part.get('command', '?')} ({part.get('wall_s') or 0:.0f} s)")
    print(f"  checkpoints: {meta.get('checkpoints', {})}")
print()
print(evaluation.format_table(cells))

# %% [markdown]
# ## Heat maps, methods side by side

# %%
fig = plots.plot_heatmap(cells)
plots.show(fig, f"{FIGURES}/fig6_heatmap.png")

# %% [markdown]
# ## Where the episodes end
# Per method, the mean success rate over the noise levels for each case, and the mean
# number of decisions a successful episode took (evaluate.py's `mean_success_steps`).
# With few episodes per cell (see above) a success rate moves in steps of 100 / episodes.

# %%
methods = list(dict.fromkeys(c.method for c in cells))
cases = sorted({c.case for c in cells})
for m in methods:
    noises, m_cases, table = plots.heatmap_table(cells, m)
    steps = {c: [x.mean_success_steps for x in cells if x.method == m and x.case == c and x.mean_success_steps]
             for c in m_cases}
    print(f"{evaluation.METHOD_LABELS.get(m, m):8s} success over noise: "
          + "  ".join(f"case {c} {np.nanmean(table[:, j]):5.1f} %" for j, c in enumerate(m_cases)))
    print(f"{'':8s} decisions to success: "
          + "  ".join(f"case {c} {np.mean(steps[c]):6.0f}" if steps[c] else f"case {c}      -" for c in m_cases))
