#!/usr/bin/env bash
# One GPU call that trains HIKER's two skill models side by side on one GPU (each process
# takes part of the GPU's memory; MJX at 2,048 worlds leaves the card room for two), then
# exports their actors and packs curves, logs and policies into $OUT/skills.tar.gz.
# runs/export/skillK is the kept checkpoint with the best windowed training success
# (policy_io --checkpoint best: chosen on the training curve, no evaluation episode;
# the last one where the run is shorter than one episode cap per world);
# runs/export/skillK_last is the last one.
#   bash bench/gpu_skills.sh MINUTES [extra --set overrides...]   (on the GPU machine)
#   bash bench/gpu_skills.sh resume MINUTES   a second call on the same warm machine: both
#     runs go on from their last checkpoints for MINUTES more (train.py --resume), then export
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
mode=train
if [ "${1:-}" = resume ]; then mode=resume; shift; fi
minutes="${1:-6}"; shift || true
source "$(dirname "$0")/gpu_setup.sh"
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.42
chains="${CHAINS:-1 2}"  # CHAINS=2: skill model 2 alone
if [ $mode = resume ]; then
  for k in $chains; do
    [ -f runs/skill$k/config.json ] || { echo "runs/skill$k is not here: the machine was not kept warm since the first call"; exit 2; }
    ( time python3 train.py --resume runs/skill$k --no-progress --set max_minutes=$minutes ) > "$out/train_skill${k}_resume.log" 2>&1 &
  done
  wait
  for k in $chains; do grep -v -i warp "$out/train_skill${k}_resume.log" | grep -v '^  "' | tail -8; done
else
mkdir -p runs/demos
# Demonstrations: the scripted expert, 200 successful episodes per manipulation at 0.5 cm.
[ -f runs/demos/chain1_200.npz ] || [ "$chains" = 2 ] || python3 -m envs.lab.demos --subtasks 1 3 5 7 --episodes 200 --noise 0.5 --seed 1 --out runs/demos/chain1_200.npz 2>&1 | grep -v -i warp &
[ -f runs/demos/chain2_200.npz ] || [ "$chains" = 1 ] || python3 -m envs.lab.demos --subtasks 2 4 6 --episodes 200 --noise 0.5 --seed 2 --out runs/demos/chain2_200.npz 2>&1 | grep -v -i warp &
wait
common="num_envs=2048 max_minutes=$minutes bc_pretrain_steps=20000 bc_strength=1.0 bc_steps=4000000 init_log_std=-2.0 checkpoint_every_iterations=5 keep_checkpoints=20 log_every_iterations=5 total_env_steps=100000000"
for k in $chains; do
  ( time python3 train.py --config skill$k --out runs/skill$k --no-progress \
      --set $common demos=runs/demos/chain${k}_200.npz "$@" ) > "$out/train_skill$k.log" 2>&1 &
done
wait
for k in $chains; do grep -v -i warp "$out/train_skill$k.log" | grep -v '^  "' | tail -8; done
fi
rm -rf runs/export/skill1 runs/export/skill2 runs/export/skill1_last runs/export/skill2_last
for k in $chains; do
  python3 -m hiker_jax.policy_io --run runs/skill$k --out runs/export/skill$k --checkpoint best > /tmp/export$k.log 2>&1 \
    || python3 -m hiker_jax.policy_io --run runs/skill$k --out runs/export/skill$k >> /tmp/export$k.log 2>&1
  grep -v -i warp /tmp/export$k.log
  python3 -m hiker_jax.policy_io --run runs/skill$k --out runs/export/skill${k}_last 2>&1 | grep -v -i warp
done
files=runs/export; for k in $chains; do files="$files runs/skill$k/bc_pretrain_loss.csv runs/skill$k/config.json runs/skill$k/metrics.csv runs/skill$k/reward_curves.png"; done
tar czf "$out/skills.tar.gz" $files 2>&1
ls -la "$out"
echo "=== done $(date -u +%T)"
