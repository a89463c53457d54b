#!/usr/bin/env bash
# One GPU call that trains HIKER's planner over the shipped skills in two recipes side by side
# (so that the better one can be chosen on held-out scenes on a CPU afterwards) and packs the
# runs into $OUT/planner_variants.tar.gz: config, curves, logs and exported planners (the
# latest as a whole hierarchy, x/h_<recipe>; earlier kept iterations as planner policies,
# y/p_<recipe>_<iteration>; checkpoints themselves are ~12 MB each and stay behind).
#   bash bench/gpu_planner_variants.sh MINUTES WORLDS        (on the GPU machine)
# Recipes: "default" is configs.planner as it is; "warm" adds the skills' recipe (critic
# warm-up, normaliser held at the BC start's statistics, full-strength BC, smaller start std).
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
minutes="${1:-6}"; worlds="${2:-1024}"
source "$(dirname "$0")/gpu_setup.sh"
mkdir -p runs
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.4
skills="hiker_jax/checkpoints/hiker/skill1,hiker_jax/checkpoints/hiker/skill2"
common="num_envs=$worlds max_minutes=$minutes bc_pretrain_steps=3000 log_every_iterations=5 checkpoint_every_iterations=20 keep_checkpoints=10 skill_runs=$skills"
declare -A recipe=(
  [default]=""
  [warm]="bc_strength=1.0 init_log_std=-2.0 critic_warmup_iterations=10 freeze_obs_stats=true"
)
rm -rf runs/planner_default runs/planner_warm x y  # a fresh call trains afresh
for name in "${!recipe[@]}"; do
  ( time timeout "${TRAIN_TIMEOUT:-520}" python3 train.py --config planner --out runs/planner_$name --no-progress \
      --set $common ${recipe[$name]} ) > runs/planner_$name.log 2>&1 &
done
wait
for name in "${!recipe[@]}"; do echo "== $name"; grep -v -i warp runs/planner_$name.log | grep -v '^  ' | tail -4; done
mkdir -p x y
for name in "${!recipe[@]}"; do
  python3 -m hiker_jax.policy_io --planner-run runs/planner_$name --out x/h_$name
  for it in ${EXPORT_ITERATIONS:-60 100 140 180}; do
    python3 -m hiker_jax.policy_io --run runs/planner_$name --checkpoint $it --out y/p_${name}_$it || true
  done
done
tar czf "$out/planner_variants.tar.gz" --exclude=tensorboard --exclude=checkpoints \
  runs/planner_default runs/planner_warm runs/planner_*.log x y
ls -la "$out"
