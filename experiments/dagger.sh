#!/usr/bin/env bash
# DAgger by behaviour cloning alone for one skill chain (RESULTS.md, "Skill model 2's
# fine-tune", the DAgger paragraphs): round 0 fits a fresh 3 x 64 DyKAN actor on the
# expert's episodes (20,000 BC steps; the one PPO iteration after it leaves the actor
# alone: critic warm-up), each round K labels the last actor's own 100 episodes per
# manipulation with the scripted expert and refits a fresh actor on all rows so far.
# (Recorded runs: chain 1 as here; chain 2's round 0 was the 3 x 16 BC start. RESULTS.md.)
#   bash experiments/dagger.sh CHAIN [ROUNDS] [OUTDIR]     (CHAIN 1 or 2; default 4 rounds)
# START_BANK=FILE PLAYED_FROM=K: rounds >= K label the learner from FILE's played scenes
# (python -m hiker_jax.hierarchy_starts) at 0.5, then 2.0 cm; pull (no played starts) from placed ones.
# C MuJoCo on the 2-core CPU: ~12 minutes a round (chain 1, 2026-12-21). Then refit the planner over the exports:
#   python train.py --config planner --set init_from=hiker_jax/checkpoints/hiker/planner \
#     bc_pretrain_steps=0 skill_runs=OUTDIR1/export,OUTDIR2/export ...
set -euo pipefail
chain="${1:?usage: experiments/dagger.sh CHAIN [ROUNDS] [OUTDIR]}"; rounds="${2:-4}"; dir="${3:-runs/dagger$chain}"
case "$chain" in 1|2) ;; *) echo "CHAIN must be 1 or 2, got $chain" >&2; exit 2;; esac
demos="${DEMOS:-runs/demos/chain${chain}_200.npz}"
if [ "$chain" = 1 ]; then subtasks="1 3 5 7"; else subtasks="2 4 6"; fi
[ -f "$demos" ] || python -m envs.lab.demos --subtasks $subtasks --episodes 200 --noise 0.5 --seed "$chain" --out "$demos"  # as bench/gpu_*.sh make them
mkdir -p "$dir"
fit() {  # fit ROUND [BC_DEMOS]; a round already fitted is kept (and not re-evaluated)
  [ -d "$dir/r$1" ] && { echo "round $1: kept $dir/r$1"; return; }
  python train.py --config "skill$chain" --out "$dir/r$1" --no-progress --set backend=mujoco \
    num_envs=512 hidden=64,64,64 bc_pretrain_steps=20000 bc_strength=1.0 bc_steps=4000000 init_log_std=-2.0 \
    critic_warmup_iterations=10 freeze_obs_stats=true total_env_steps=5120 demos="$demos" ${2:+bc_demos=$2} \
    > "$dir/r$1.log" 2>&1
  python -m hiker_jax.skill_eval --policy "$dir/r$1" --episodes 30 --noise 0.5 --seed 1 | tail -2
}
fit 0
prev="$demos"
label() {  # label ROUND OUT NOISE SEED WITH [dagger.py arguments...]
  [ -f "$2" ] || python -m hiker_jax.dagger --policy "$dir/r$(($1 - 1))" --episodes 100 --noise "$3" --seed "$4" \
    --with "$5" --out "$2" "${@:6}" | tail -1 | cut -c1-160
}
for k in $(seq 1 "$rounds"); do
  if [ -n "${START_BANK:-}" ] && [ "$k" -ge "${PLAYED_FROM:-1}" ]; then  # played starts, 0.5 then 2.0 cm
    label "$k" "$dir/d${k}a.npz" 0.5 $((10 + k)) "$prev" --start-bank "$START_BANK" --subtasks ${subtasks#1 }
    last="$dir/d${k}b.npz"; [ "$chain" = 2 ] && last="$dir/d$k.npz"
    label "$k" "$last" 2.0 $((11 + k)) "$dir/d${k}a.npz" --start-bank "$START_BANK" --subtasks ${subtasks#1 }
    if [ "$chain" = 1 ]; then  # and pull's placed starts, 0.5 then 2.0 cm
      label "$k" "$dir/d${k}c.npz" 0.5 $((12 + k)) "$last" --subtasks 1
      label "$k" "$dir/d$k.npz" 2.0 $((13 + k)) "$dir/d${k}c.npz" --subtasks 1
    fi
  else
    label "$k" "$dir/d$k.npz" 0.5 $((9 + k)) "$prev"
  fi
  fit "$k" "$dir/d$k.npz"
  prev="$dir/d$k.npz"
done
rm -rf "$dir/export"  # a rerun with more rounds re-exports the last one
python -m hiker_jax.policy_io --run "$dir/r$rounds" --out "$dir/export"
