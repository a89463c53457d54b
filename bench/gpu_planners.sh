#!/usr/bin/env bash
# One GPU call that trains HIKER's planner (over the shipped skills hiker_jax/checkpoints/hiker/
# skill1, skill2) and ROMAN's planner (over runs/export/roman/skill1..7, made by
# bench/gpu_roman.sh on this machine or carried) side by side, with one recipe, and
# optionally runs the scripted-expert table beside them (EXPERTS=1). Exports both
# hierarchies (runs/export/{hiker,roman}_hierarchy) and packs them with the curves and
# logs into $OUT/planners.tar.gz.
#   bash bench/gpu_planners.sh MINUTES WORLDS [extra --set overrides...]   (on the GPU machine)
# PLANNERS="hiker" trains HIKER's only; HIKER_SKILLS=DIR1,DIR2 replaces the shipped skills
# (e.g. runs/export/skill1,runs/export/skill2 from bench/gpu_skills.sh on this machine).
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
minutes="${1:-6}"; worlds="${2:-1024}"; shift $(( $# < 2 ? $# : 2 ))  # MINUTES and WORLDS, as many as were given
source "$(dirname "$0")/gpu_setup.sh"
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.3
logs=/tmp/planner_logs; mkdir -p $logs
train_timeout="${TRAIN_TIMEOUT:-480}"
planners="${PLANNERS:-hiker roman}"
hiker_skills="${HIKER_SKILLS:-hiker_jax/checkpoints/hiker/skill1,hiker_jax/checkpoints/hiker/skill2}"
case " $planners " in *" roman "*)
  [ -d runs/export/roman/skill7 ] || { echo "runs/export/roman/skill1..7 missing: run bench/gpu_roman.sh first"; exit 2; };;
esac
if [ "${EXPERTS:-0}" = 1 ]; then
  ( timeout "${EXPERTS_TIMEOUT:-540}" python3 bench/experts.py --episodes "${EXPERT_EPISODES:-1000}" --pool-worlds 4096 \
      --json "$out/experts.json" 2>&1 | grep -v -i warp > "$out/experts.log" ) &
fi
common="num_envs=$worlds max_minutes=$minutes bc_pretrain_steps=3000 log_every_iterations=10 checkpoint_every_iterations=50"
roman_skills=$(echo runs/export/roman/skill{1,2,3,4,5,6,7} | tr ' ' ',')
case " $planners " in *" hiker "*)
rm -rf runs/planner_seed0  # a fresh call trains afresh
( time timeout $train_timeout python3 train.py --config planner --out runs/planner_seed0 --no-progress \
    --set $common skill_runs=$hiker_skills "$@" ) > $logs/train_planner.log 2>&1 & ;;
esac
case " $planners " in *" roman "*)
rm -rf runs/roman_planner_seed0
( time timeout $train_timeout python3 train.py --config roman_planner --out runs/roman_planner_seed0 --no-progress \
    --set $common skill_runs=$roman_skills "$@" ) > $logs/train_roman_planner.log 2>&1 & ;;
esac
wait
echo "=== trained $(date -u +%T)"
names=$(for p in $planners; do [ $p = hiker ] && echo planner || echo ${p}_planner; done)  # the runs this call trained
for n in $names; do grep -v -i warp $logs/train_$n.log | grep -v '^  ' | tail -5; done
rm -rf runs/export/hiker_hierarchy runs/export/roman_hierarchy
case " $planners " in *" hiker "*)
python3 -m hiker_jax.policy_io --planner-run runs/planner_seed0 --out runs/export/hiker_hierarchy 2>&1 | grep -v -i warp & ;;
esac
case " $planners " in *" roman "*)
python3 -m hiker_jax.policy_io --planner-run runs/roman_planner_seed0 --out runs/export/roman_hierarchy --weights-dtype int8 2>&1 | grep -v -i warp & ;;
esac
wait
rm -rf runs/planner_logs; cp -r $logs runs/planner_logs
files="runs/planner_logs"
for n in $names; do [ $n = planner ] && files="$files runs/export/hiker_hierarchy" || files="$files runs/export/roman_hierarchy"; done
for n in $names; do files="$files runs/${n}_seed0/config.json runs/${n}_seed0/metrics.csv runs/${n}_seed0/reward_curves.png runs/${n}_seed0/bc_pretrain_loss.csv"; done
tar czf "$out/planners.tar.gz" $files 2>&1
[ -f "$out/experts.log" ] && tail -30 "$out/experts.log"
ls -la "$out"
echo "=== done $(date -u +%T)"
