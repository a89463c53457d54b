# %% [markdown]
# # Training curves (the paper's Fig. 4) from run logs
#
# Fig. 4 of the paper: the extrinsic-reward curves of skill model 1 (manipulations 1, 3,
# 5, 7) and skill model 2 (2, 4, 6), their average and each manipulation, for several
# methods (DyKAN at three grid steps, DyKAN without DyT, four KAN variants, MLP,
# multi-critic MLP, MLP + DyT), shaded over seeds.
#
# Here the curves come from whatever run directories (config.json + metrics.csv, as
# train.py writes them) and run bundles (`*.runs.json.gz`, `analysis.pack_runs`: what
# `experiments/fig4.sh` leaves of a sweep) are found under `LOGS`: runs are grouped by
# skill model (their manipulations) and setting (backend, worlds, recipe: runs of other
# settings are not seeds of one curve), method (their networks) and seed, all read from
# their config. Fig. 4 draws the settings that compare several methods (a sweep of
# `experiments/fig4.sh`); the others' single runs are in the table below. A method with
# several seeds is drawn as its mean with a min-max band; with one seed, as that run.
# Add runs (e.g. `python train.py --config skill1_kan_qr --seed 1 --out runs/...`) and
# point `HIKER_NB_LOGS` at them.

# %%
import glob
import os

if os.path.basename(os.getcwd()) == "notebooks" and os.path.isdir("../hiker_jax"):
    os.chdir("..")  # Jupyter starts in notebooks/; paths are from the root
SMALL = os.environ.get("HIKER_NB_SMALL") == "1"  # the logs are small: nothing to shorten
FIGURES = os.environ.get("HIKER_FIGURES", "docs/figures")
LOGS = os.environ.get("HIKER_NB_LOGS", "results").split(os.pathsep)  # folders searched for runs

# %%
from hiker_jax import analysis, plots

runs = analysis.load_runs(LOGS)  # run directories and *.runs.json.gz bundles (a sweep's curves)
runs, finetunes = analysis.split_finetunes(runs)  # a fine-tune is not a seed of its method
if finetunes:
    print("fine-tune runs, left out of the curves:", ", ".join(r.path for r in finetunes))
groups = analysis.group_runs(runs)
print(analysis.describe_groups(groups))
skills = {model: methods for model, methods in groups.items() if model.startswith("skill model")}
# Fig. 4 draws the comparisons (settings with several methods); without any, every run.
compared = {model: methods for model, methods in skills.items() if len(methods) > 1} or skills
print("\nFig. 4 draws:", "; ".join(compared))
planners = {model: methods for model, methods in groups.items() if model.startswith("planner")}
methods = sorted({m for ms in skills.values() for m in ms})
seeds = {m: max(len(ms.get(m, [])) for ms in skills.values()) for m in methods}
print(f"\n{len(methods)} method(s) with skill runs: " + ", ".join(f"{m} ({seeds[m]} seed(s))" for m in methods))
if all(n == 1 for n in seeds.values()):
    print("Every method has one seed here: the curves are single runs, without a band over seeds.")
if len(methods) == 1:
    print("One method only: Fig. 4's comparison needs runs of the other configs (python train.py --list).")

# %% [markdown]
# ## Extrinsic reward (Fig. 4)
# Mean extrinsic return of the episodes that ended in the last episode-cap's worth of
# decisions of every world (the `reward_window/` columns: every start time is
# represented); runs logged before those columns existed use the per-interval `reward/`.
# A successful episode's return includes the lab's success bonus.

# %%
fig = plots.plot_training_curves(analysis.curve_groups(compared), metric="reward", ylabel="episode extrinsic return")
plots.show(fig, f"{FIGURES}/fig4_reward_curves.png", dpi=76, colors=32)  # octree palette: a light band may not show

# %% [markdown]
# ## Fig. 4 in numbers
# Per setting and method, the average over the chain of the windowed success rate of the
# stochastic training policy: at the end (each seed's last 5 logged points; the mean over
# seeds, [min, max]) and over the whole run (its mean: how early a method learns). Two runs of
# one seed are both kept (skill model 2's GPU stage 1 ran on an H100 and an H200, not
# bit-repeatable: "seeds 0,0").

# %%
print("success: end [min, max over seeds] | mean over the run")
for row in analysis.curve_summary(skills, metric="success"):
    print(f"  {row['model']} | {row['method']:16s} seeds {','.join(map(str, row['seeds']))} "
          f"({row['env_steps'] / 1e6:.2f} M steps): {row['final']:.2f} [{row['final_min']:.2f}, "
          f"{row['final_max']:.2f}] | {row['area']:.2f} [{row['area_min']:.2f}, {row['area_max']:.2f}]")

# %% [markdown]
# ## Deterministic success of the trained skills
# What the planner gets from a skill: its mean action, per manipulation and noise level,
# from `python -m hiker_jax.skill_eval --policy ... --json` files found under `LOGS`.

# %%
evals = {}
for root, path in sorted((r, p) for r in LOGS for p in glob.glob(os.path.join(r, "**", "skill_eval*.json"), recursive=True)):
    # labelled by its folder (files evaluate skills of one name) and, in a file of several, their names
    for name, (meta, results) in analysis.load_skill_evals(path).items():
        evals[os.path.join(os.path.relpath(os.path.dirname(path), root), name).rstrip("/")] = results
        print(path + (f" [{name}]" if name else ""), "->", meta["policy"])
if evals:
    fig = plots.plot_skill_success(evals)
    plots.show(fig, f"{FIGURES}/skill_success.png")
else:
    print("no skill_eval JSON under", LOGS)

# %% [markdown]
# ## HIKER's skills trained on the GPU, in stages
# The skill models trained on one GPU (RESULTS.md, Skills: the GPU runs): skill model 1 in one
# run, skill model 2 in two, the second a fine-tune from the first's last export (its env
# step counter starts again, so the curves are drawn against the steps summed over the
# stages). Windowed return and success of the stochastic training policy (a step where
# a call's run was resumed: its window of episodes starts again). The first two panels'
# exports are the shipped skills, in hiker_jax/checkpoints/hiker/; the third is skill model 2's
# script run again on an H100, its export in git history (git checkout 0c4274e -- results/h100-2026-12-24/skill2_timed/export_last).

# %%
STAGED = {
    "skill model 1 (H100, 11 min)": [("", "h100-2026-12-21/skill1")],
    # the shipped skill model 2: bench/gpu_skill2_timed.sh, 874 s of training processes
    "skill model 2 (H200, 14.6 min)": [("stage 1", "h200-2026-12-24/skill2_timed/stage1"),
                                       ("stage 2: fine-tune", "h200-2026-12-24/skill2_timed/stage2")],
    # the same script on an H100 (830 s of training processes; its export is not shipped)
    "skill model 2 (H100, 13.8 min)": [("stage 1", "h100-2026-12-24/skill2_timed/stage1"),
                                       ("stage 2: fine-tune", "h100-2026-12-24/skill2_timed/stage2")],
}
found = {title: [(label, os.path.join(root, rel, "metrics.csv")) for label, rel in stages]
         for title, stages in STAGED.items()
         for root in LOGS if all(plots.has_metrics(os.path.join(root, rel)) for _, rel in stages)}
if found:
    fig = plots.plot_staged_runs(found)
    plots.show(fig, f"{FIGURES}/gpu_skill_curves.png", colors=32)
else:
    print("the GPU skill runs are not under", LOGS)

# %% [markdown]
# ## The planner's curves
# A planner's run logs its long-horizon episodes the same way; shown: the success rate over
# all its episodes (the `mean` column), one line per run (the runs differ in machine, worlds
# and skills, so they are not seeds of one method). Until failed episodes reach the
# 2,400-decision cap (1.2 M env steps at 512 worlds) only successes have ended: a curve reads
# high there.

# %%
if planners:
    per_run = {"planner": {f"{method}: {run.path}": [run] for methods in planners.values()
                           for method, found in methods.items() for run in found}}
    fig = plots.plot_training_curves(analysis.curve_groups(per_run), metric="success", ylabel="success rate",
                                     only=["mean"])
    plots.show(fig, f"{FIGURES}/planner_success_curve.png")
else:
    print("no planner run under", LOGS)
