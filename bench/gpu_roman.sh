#!/usr/bin/env bash
# One GPU call that trains ROMAN's seven MLP skills (configs roman_skill1..7: one 3 x 256
# MLP per manipulation, HIKER's state and reward) side by side on one GPU, with the recipe
# of HIKER's skills in bench/gpu_skills.sh (same demonstrations, BC start, BC strength and
# length, initial std), then exports their actors (int8 weights, see policy_io) and packs curves, logs and policies into
# $OUT/roman.tar.gz. The runs stay in runs/roman_skillK_seed0 (the roman_planner config's
# skill_runs) for a following call on the same (warm) machine.
#   bash bench/gpu_roman.sh MINUTES WORLDS [extra --set overrides...]   (on the GPU machine)
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
minutes="${1:-6}"; worlds="${2:-512}"; shift $(( $# < 2 ? $# : 2 ))  # MINUTES and WORLDS, as many as were given
source "$(dirname "$0")/gpu_setup.sh"
# Seven processes share the card: each preallocates an eighth of its memory.
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.12
mkdir -p runs/demos; logs=/tmp/roman_logs; mkdir -p $logs
# Each training is killed at this wall time (s) if max_minutes has not stopped it (the
# call's limit is 10 minutes); its last interval checkpoint then stands.
train_timeout="${TRAIN_TIMEOUT:-480}"
# The demonstrations of bench/gpu_skills.sh (same command and seeds): each ROMAN skill
# trains on its own manipulation's part of its chain's file.
[ -f runs/demos/chain1_200.npz ] && [ -f runs/demos/chain2_200.npz ] || {
  python3 -m envs.lab.demos --subtasks 1 3 5 7 --episodes 200 --noise 0.5 --seed 1 --out runs/demos/chain1_200.npz 2>&1 | grep -v -i warp &
  python3 -m envs.lab.demos --subtasks 2 4 6 --episodes 200 --noise 0.5 --seed 2 --out runs/demos/chain2_200.npz 2>&1 | grep -v -i warp &
  wait; }
echo "=== demos ready $(date -u +%T)"
common="num_envs=$worlds max_minutes=$minutes bc_pretrain_steps=20000 bc_strength=1.0 bc_steps=4000000 init_log_std=-2.0 checkpoint_every_iterations=50 log_every_iterations=10 total_env_steps=100000000"
# a fresh call trains afresh (a run folder with checkpoints refuses a fresh run; an export, a new one)
rm -rf runs/roman_skill{1,2,3,4,5,6,7}_seed0 runs/export/roman
for k in 1 2 3 4 5 6 7; do
  chain=$(( k % 2 ? 1 : 2 ))
  ( time timeout $train_timeout python3 train.py --config roman_skill$k --out runs/roman_skill${k}_seed0 --no-progress \
      --set $common demos=runs/demos/chain${chain}_200.npz "$@" ) > "$logs/train_roman_skill$k.log" 2>&1 &
done
wait
echo "=== trained $(date -u +%T)"
for k in 1 2 3 4 5 6 7; do grep -v -i warp "$logs/train_roman_skill$k.log" | grep -v '^  ' | tail -4; done
for k in 1 2 3 4 5 6 7; do
  python3 -m hiker_jax.policy_io --run runs/roman_skill${k}_seed0 --out runs/export/roman/skill$k --weights-dtype int8 2>&1 | grep -v -i warp &
done
wait
files="runs/export/roman runs/roman_logs"
for k in 1 2 3 4 5 6 7; do files="$files runs/roman_skill${k}_seed0/config.json runs/roman_skill${k}_seed0/metrics.csv runs/roman_skill${k}_seed0/reward_curves.png runs/roman_skill${k}_seed0/bc_pretrain_loss.csv"; done
rm -rf runs/roman_logs; cp -r $logs runs/roman_logs
tar czf "$out/roman.tar.gz" $files 2>&1
ls -la "$out"
echo "=== done $(date -u +%T)"
