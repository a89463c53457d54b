#!/usr/bin/env bash
# DAgger for HIKER's planner over two exported skills (hiker_jax/planner_dagger.py): round 0
# labels the return-aware oracle's own episodes; each round K fits a fresh planner by BC
# alone on every round's rows (the one PPO iteration after it at rate 1e-12), exports it
# with the skills, evaluates it (seed-1 scenes, 20 episodes per case, 0.5 cm) and labels
# its own episodes for round K + 1. MEMORY=true (default) gives the planner its previous
# weights (planner_memory); MEMORY=false fits the paper's planner on S alone. EPISODES (40)
# labelled episodes per case and round, EVAL_EPISODES (20), FIT_SET: more --set overrides,
# TIMEOUT: the oracle hands over that many steps after a manipulation even if not home (0).
#   bash experiments/planner_dagger.sh SKILL1 SKILL2 [ROUNDS] [OUTDIR]   (C MuJoCo, CPU)
set -euo pipefail
s1="${1:?usage: experiments/planner_dagger.sh SKILL1 SKILL2 [ROUNDS] [OUTDIR]}"; s2="${2:?SKILL2}"
rounds="${3:-2}"; dir="${4:-runs/planner_dagger}"; memory="${MEMORY:-true}"; episodes="${EPISODES:-40}"
eval_episodes="${EVAL_EPISODES:-20}"; timeout="${TIMEOUT:-0}"
mkdir -p "$dir/h0"
if [ ! -f "$dir/d0.npz" ]; then  # the oracle drives every episode: the planner in h0 is never asked
  rm -rf "$dir/h0"/*; cp -r hiker_jax/checkpoints/hiker/planner "$dir/h0/planner"
  cp -r "$s1" "$dir/h0/skill1"; cp -r "$s2" "$dir/h0/skill2"
  python -m hiker_jax.planner_dagger --checkpoint "$dir/h0" --episodes "$episodes" --seed 20 \
    --oracle-fraction 1 --handover-timeout "$timeout" --out "$dir/d0.npz" | tail -1
fi
for k in $(seq 0 $((rounds - 1))); do
  [ -d "$dir/p$k" ] || python train.py --config planner --out "$dir/p$k" --no-progress --set backend=mujoco \
    num_envs=512 bc_pretrain_steps=20000 total_env_steps=5120 learning_rate=1e-12 freeze_obs_stats=true \
    planner_memory="$memory" demos="$dir/d$k.npz" skill_runs="$s1,$s2" ${FIT_SET:-} > "$dir/p$k.log" 2>&1
  [ -d "$dir/h$((k + 1))" ] || python -m hiker_jax.policy_io --planner-run "$dir/p$k" --out "$dir/h$((k + 1))"
  python evaluate.py --checkpoint "$dir/h$((k + 1))" --noise 0.5 --episodes "$eval_episodes" --seed 1 --no-progress \
    --json "$dir/e$k.json" | grep HIKER
  [ "$k" = $((rounds - 1)) ] || [ -f "$dir/d$((k + 1)).npz" ] || python -m hiker_jax.planner_dagger \
    --checkpoint "$dir/h$((k + 1))" --episodes "$episodes" --seed $((21 + k)) --with "$dir/d$k.npz" \
    --handover-timeout "$timeout" --out "$dir/d$((k + 1)).npz" | tail -1
done
