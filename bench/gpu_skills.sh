#!/usr/bin/env bash
# One GPU call: HIKER's skill models side by side (2,048 worlds), their actors
# exported, curves, logs and policies in $OUT/skills.tar.gz. runs/export/skillK:
# the checkpoint of best windowed training success; skillK_last: the last.
#   bash bench/gpu_skills.sh MINUTES [--set overrides...]
#   FINETUNE=M2 bash bench/gpu_skills.sh ...   then M2 minutes more from each last export
#     (CPU skill-2 fine-tune: fresh critics, actor rate 1e-4, BC restarted), every
#     10th iteration exported to runs/export/skillK_ft/ITER
#   bash bench/gpu_skills.sh resume MINUTES   a later call, same warm machine: the runs
#     (_ft ones if there) go on (--resume)
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
mode=train
if [ "${1:-}" = resume ]; then mode=resume; shift; fi
minutes="${1:-6}"; shift || true
source "$(dirname "$0")/gpu_setup.sh"
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.42
chains="${CHAINS:-1 2}"  # CHAINS=2: skill 2 alone
common="num_envs=2048 bc_strength=1.0 bc_steps=4000000 checkpoint_every_iterations=5 keep_checkpoints=20 log_every_iterations=5 total_env_steps=100000000"
train() {  # STAGE [overrides]: each chain's run, side by side
  local stage=$1; shift
  for k in $chains; do
    if [ $stage = resume ]; then run=runs/skill$k; [ -d ${run}_ft ] && run=${run}_ft
      [ -f $run/config.json ] || { echo "$run is not here: the machine went cold since the first call"; exit 2; }
      args="--resume $run --set max_minutes=$minutes"
    elif [ $stage = ft ]; then rm -rf runs/skill${k}_ft
      args="--config skill$k --out runs/skill${k}_ft --set $common max_minutes=$FINETUNE init_from=runs/export/skill${k}_last bc_pretrain_steps=0 actor_learning_rate=0.0001 checkpoint_every_iterations=10 keep_checkpoints=100 demos=runs/demos/chain${k}_200.npz $*"
    else rm -rf runs/skill$k  # a fresh first stage trains afresh
      args="--config skill$k --out runs/skill$k --set $common max_minutes=$minutes bc_pretrain_steps=20000 init_log_std=-2.0 demos=runs/demos/chain${k}_200.npz $*"; fi
    ( time python3 train.py --no-progress $args ) > "$out/train_skill${k}_$stage.log" 2>&1 &
  done; wait
  for k in $chains; do grep -v -i warp "$out/train_skill${k}_$stage.log" | grep -v '^  "' | tail -6; done
}
export_first() {  # chain K's stage-1 best and last checkpoints
  rm -rf runs/export/skill$1 runs/export/skill$1_last
  python3 -m hiker_jax.policy_io --run runs/skill$1 --out runs/export/skill$1 --checkpoint best > /tmp/export$1.log 2>&1 \
    || python3 -m hiker_jax.policy_io --run runs/skill$1 --out runs/export/skill$1 >> /tmp/export$1.log 2>&1
  grep -v -i warp /tmp/export$1.log
  python3 -m hiker_jax.policy_io --run runs/skill$1 --out runs/export/skill$1_last 2>&1 | grep -v -i warp; }
export_all() {  # RUN OUT: each kept checkpoint of RUN to OUT/ITER, one process
  python3 -c "import sys; from hiker_jax import policy_io as p
for i in p.checkpoint_iterations(sys.argv[1]): p.export_policy(p.load_policy(sys.argv[1], checkpoint=i), f'{sys.argv[2]}/{i}')" "$@" 2>&1 | grep -v -i warp; }
if [ $mode = resume ]; then train resume; for k in $chains; do [ -d runs/skill${k}_ft ] || export_first $k; done
else
  mkdir -p runs/demos  # the expert's 200 successes per manipulation, 0.5 cm
  for k in $chains; do sub=$([ $k = 1 ] && echo 1 3 5 7 || echo 2 4 6)
    [ -f runs/demos/chain${k}_200.npz ] || python3 -m envs.lab.demos --subtasks $sub --episodes 200 --noise 0.5 --seed $k --out runs/demos/chain${k}_200.npz 2>&1 | grep -v -i warp &
  done
  wait; train first "$@"
  for k in $chains; do rm -rf runs/skill${k}_ft; export_first $k; done
  [ -n "${FINETUNE:-}" ] && train ft "$@" total_env_steps=100000000
fi
files=runs/export
for k in $chains; do
  [ -d runs/skill${k}_ft ] && { rm -rf runs/export/skill${k}_ft; export_all runs/skill${k}_ft runs/export/skill${k}_ft; files="$files runs/skill${k}_ft/metrics.csv"; }
  files="$files runs/skill$k/bc_pretrain_loss.csv runs/skill$k/config.json runs/skill$k/metrics.csv runs/skill$k/reward_curves.png"
done
tar czf "$out/skills.tar.gz" $files 2>&1
ls -la "$out"; echo "=== done $(date -u +%T)"
