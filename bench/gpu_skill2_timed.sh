#!/usr/bin/env bash
# Skill model 2 against a wall-time budget, in two GPU calls on one warm machine (a call
# may run 10 minutes; the budget is 15). Stage 1 is the 2026-12-21 H100 recipe (critics
# warmed up, normaliser held, 40 minibatches) to 3.28 M env steps, stage 2 the fine-tune
# from stage 1's last actor with BC's weight held at bc_floor=0.05 (RESULTS "Skills").
# Every training process is timed; their sum is the run's wall time.
#   bash bench/gpu_skill2_timed.sh first BUDGET_S [CALL_S]   demos, stage 1, stage 2 until
#       about CALL_S seconds (default 560) of this call have passed
#   bash bench/gpu_skill2_timed.sh rest BUDGET_S [CALL_S]    stage 2 resumed for what is left
#       of BUDGET_S seconds of training processes (at most what fits CALL_S), the last
#       checkpoint exported
# Records: runs/timed/seconds.txt (one line per process: name, seconds), $OUT/timed.tar.gz.
# EXTRA_SET="key=value ..." is appended to both stages' --set (a CPU check of the plumbing:
# EXTRA_SET="backend=mujoco num_envs=8 num_minibatches=8 bc_pretrain_steps=20" STAGE1_STEPS=800
# ... first 150 100, then ... rest 150);
# STAGE1_STEPS: stage 1's env steps (default 3,276,800: 160 iterations of 2,048 x 10).
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
mode="${1:-}"; budget="${2:-}"; call_s="${3:-560}"
case "$mode" in first|rest) ;; *) echo "usage: bash bench/gpu_skill2_timed.sh first|rest BUDGET_S [CALL_S]"; exit 2;; esac
[[ "$budget" =~ ^[0-9]+$ ]] || { echo "BUDGET_S must be whole seconds, got '$budget'"; exit 2; }
t_call=$(date +%s)
source "$(dirname "$0")/gpu_setup.sh"
export JAX_COMPILATION_CACHE_DIR=/tmp/jaxcache  # the resume's compile comes from the cache
run=runs/timed; mkdir -p $run runs/demos
timed() {  # NAME ARGS...: one train.py process, its wall seconds appended to seconds.txt
  local name=$1; shift; local t0; t0=$(date +%s.%N)
  python3 train.py --no-progress "$@" > "$out/$name.log" 2>&1; local rc=$?
  echo "$name $(python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" $t0 $(date +%s.%N))" >> $run/seconds.txt
  grep -v -i warp "$out/$name.log" | grep -v '^  "' | tail -4; return $rc; }
used() { awk '{s += $2} END {printf "%.0f", s}' $run/seconds.txt 2>/dev/null || echo 0; }
stage2="--config skill2 --out $run/stage2 --set num_envs=2048 bc_strength=1.0 bc_steps=4000000
  init_from=$run/stage1_last bc_pretrain_steps=0 actor_learning_rate=0.0001 critic_warmup_iterations=10
  freeze_obs_stats=true num_minibatches=40 bc_floor=0.05 checkpoint_every_iterations=50
  keep_checkpoints=100 log_every_iterations=5 total_env_steps=100000000 demos=runs/demos/chain2_200.npz
  ${EXTRA_SET:-}"
demos() { [ -f runs/demos/chain2_200.npz ] || python3 -m envs.lab.demos --subtasks 2 4 6 --episodes 200 \
    --noise 0.5 --seed 2 --out runs/demos/chain2_200.npz 2>&1 | grep -v -i warp | tail -2; }
if [ "$mode" = first ]; then
  rm -rf $run; mkdir -p $run; demos
  # stage 1: checkpoints only every 80 iterations (each save stalls the loop ~1.5 s)
  timed stage1 --config skill2 --out $run/stage1 --set num_envs=2048 bc_strength=1.0 bc_steps=4000000 \
    critic_warmup_iterations=10 freeze_obs_stats=true num_minibatches=40 total_env_steps=${STAGE1_STEPS:-3276800} \
    bc_pretrain_steps=20000 init_log_std=-2.0 checkpoint_every_iterations=80 keep_checkpoints=5 \
    log_every_iterations=5 demos=runs/demos/chain2_200.npz ${EXTRA_SET:-} || exit 1
  python3 -m hiker_jax.policy_io --run $run/stage1 --out $run/stage1_last 2>&1 | grep -v -i warp
  # stage 2 until the call's own limit nears (~60 s for start-up, the last save and the tar)
  left=$(( call_s - ($(date +%s) - t_call) - 60 )); left=$(( left < 30 ? 30 : left ))
  echo "stage 2, first part: max_minutes for $left s of loop"
  timed stage2a $stage2 max_minutes=$(python3 -c "print(round($left / 60, 2))") || exit 1
else
  [ -f $run/stage2/config.json ] || { echo "$run/stage2 is not here: the machine went cold since the first call"; exit 2; }
  left=$(( budget - $(used) - 35 ))  # ~25-35 s of the resume process is start-up, not loop
  fits=$(( call_s - ($(date +%s) - t_call) - 65 ))  # and the call's own limit: start-up, export, tar
  [ $left -le $fits ] || { echo "the call fits $fits s of loop: $(( left - fits )) s of the budget go unused"; left=$fits; }
  [ $left -ge 10 ] || { echo "only $left s of $budget left: nothing to resume"; exit 3; }
  echo "used $(used) s of $budget; stage 2 resumed for $left s of loop"
  timed stage2b --resume $run/stage2 --set max_minutes=$(python3 -c "print(round($left / 60, 2))") || exit 1
  python3 -m hiker_jax.policy_io --run $run/stage2 --out $run/export_last 2>&1 | grep -v -i warp
fi
cat $run/seconds.txt; echo "training processes: $(used) s of $budget"
# (no checkpoints: each holds the MJX state of every world, tens of MB; a machine gone cold
# between the calls ends the attempt)
tar czf "$out/timed.tar.gz" $run/seconds.txt $run/stage1/config.json $run/stage1/metrics.csv \
  $run/stage1/bc_pretrain_loss.csv $run/stage1_last $run/stage2/config.json $run/stage2/metrics.csv \
  $(ls -d $run/export_last 2>/dev/null) 2>&1
echo "=== done $(date -u +%T), this call $(( $(date +%s) - t_call )) s"
