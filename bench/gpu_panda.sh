#!/usr/bin/env bash
# Issue 10 on the GPU machine, in two calls on one warm machine:
#   bash bench/gpu_panda.sh before MINUTES EPISODES
#     the long-horizon table of the shipped (hand-trained) HIKER hierarchy with the hand and
#     with the Panda arm (MJX, noise 0.5 and 2.0 cm, EPISODES per cell), while skill models
#     1 and 2 are fine-tuned on the arm from the shipped exports for MINUTES (init_from:
#     actor, grid and normaliser; fresh critics trained alone for the first 20 iterations
#     and the normaliser held, so the hand-trained behaviour survives the critics' start)
#   bash bench/gpu_panda.sh after EPISODES
#     the fine-tuned skills with the shipped planner (runs/export/hiker_panda), the same table
#   bash bench/gpu_panda.sh finetune MINUTES EPISODES
#     both in one call without the shipped arm's table: fine-tune while the hand's table runs,
#     then the fine-tuned arm's table
# Results and the fine-tuned exports go to $OUT/panda_*.json and $OUT/panda.tar.gz;
# EVAL_DEADLINE=S gives each evaluation --deadline-s S (a cut one writes what ended).
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
stage="${1:-before}"; shift || true
source "$(dirname "$0")/gpu_setup.sh"
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.22  # four processes share the GPU (0.3 each: cuSolver failed, 2026-12-21)
logs=/tmp/panda_logs; mkdir -p $logs runs/demos
evaluate() {  # NAME EPISODES ROBOT [--checkpoint DIR]
  local name=$1 episodes=$2 robot=$3; shift 3
  ( time python3 evaluate.py --method hiker --robot "$robot" --noise 0.5 2.0 --episodes "$episodes" --no-progress ${EVAL_DEADLINE:+--deadline-s $EVAL_DEADLINE} \
      --json "$out/panda_$name.json" "$@" ) 2>&1 | grep -v -i warp > "$logs/eval_$name.log"
}
if [ "$stage" = before ] || [ "$stage" = finetune ]; then
  minutes="${1:-3}"; episodes="${2:-100}"
  [ -f runs/demos/chain1_200.npz ] && [ -f runs/demos/chain2_200.npz ] || {
    python3 -m envs.lab.demos --subtasks 1 3 5 7 --episodes 200 --noise 0.5 --seed 1 --out runs/demos/chain1_200.npz 2>&1 | grep -v -i warp &
    python3 -m envs.lab.demos --subtasks 2 4 6 --episodes 200 --noise 0.5 --seed 2 --out runs/demos/chain2_200.npz 2>&1 | grep -v -i warp &
    wait; }
  common="robot=panda num_envs=1024 max_minutes=$minutes bc_strength=1.0 bc_steps=4000000 critic_warmup_iterations=20 freeze_obs_stats=true checkpoint_every_iterations=20 log_every_iterations=5 total_env_steps=100000000"
  for k in 1 2; do
    rm -rf runs/skill${k}_panda
    ( time python3 train.py --config skill$k --out runs/skill${k}_panda --no-progress \
        --set $common init_from=hiker_jax/checkpoints/hiker/skill$k demos=runs/demos/chain${k}_200.npz ) \
        > "$logs/train_skill${k}_panda.log" 2>&1 &
  done
  evaluate hand_shipped "$episodes" hand &
  [ "$stage" = before ] && evaluate panda_shipped "$episodes" panda &
  wait
  for k in 1 2; do grep -v -i warp "$logs/train_skill${k}_panda.log" | grep -v '^  ' | tail -4; done
  rm -rf runs/export/hiker_panda; mkdir -p runs/export/hiker_panda
  cp -r hiker_jax/checkpoints/hiker/planner runs/export/hiker_panda/planner
  for k in 1 2; do
    python3 -m hiker_jax.policy_io --run runs/skill${k}_panda --out runs/export/hiker_panda/skill$k 2>&1 | grep -v -i warp
  done
  [ "$stage" = finetune ] && evaluate panda_finetuned "$episodes" panda --checkpoint runs/export/hiker_panda
else
  episodes="${1:-100}"
  evaluate panda_finetuned "$episodes" panda --checkpoint runs/export/hiker_panda
fi
for f in $logs/eval_*.log; do echo "== $f"; tail -12 "$f"; done
files="runs/export/hiker_panda"
for k in 1 2; do files="$files runs/skill${k}_panda/config.json runs/skill${k}_panda/metrics.csv runs/skill${k}_panda/reward_curves.png"; done
rm -rf runs/panda_logs; cp -r $logs runs/panda_logs
tar czf "$out/panda.tar.gz" $files runs/panda_logs 2>/dev/null
ls -la "$out"
echo "=== done $(date -u +%T)"
