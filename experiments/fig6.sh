#!/usr/bin/env bash
# Fig. 6 (paper V-C): HIKER, ROMAN and the scripted expert on cases 1..7 at 0.5, 1.0, 1.5,
# 2.0 cm noise, 1,000 episodes per cell (EPISODES), the shipped checkpoints, MJX.
#   bash experiments/fig6.sh [METHOD...]          (on the GPU machine; default: all three)
# Failing long-horizon episodes run to the 2,400-decision cap, so a method that fails most
# of cases 3..7 costs ~1 G physics steps per 1,000 episodes per noise level: on one H100
# (~0.8 M physics steps/s at best) that is ~20 minutes per method, more than one 10-minute
# call; EPISODES=100 fits. EVAL_DEADLINE=S passes --deadline-s S: a cut run writes what ended.
# NOISE="0.5 2.0" picks the levels, CASES="7" the cases (default 1..7). SPLIT=1 runs one process per method and level side by
# side and joins each method's parts into fig6_METHOD.json (evaluate.py --merge);
# PARTS="hiker:1.0 roman:2.0 ..." runs just those method:level parts. Side by side did not
# make four parts fit a call: four 100-episode parts on one H100 (2026-12-23) left 58-84 %
# of the case 5-7 episodes playing at a 490 s deadline (one process had done two levels,
# 1,400 episodes, in 494 s on an H200). Prefer one part per call (PARTS="hiker:1.0"),
# the calls' JSONs joined afterwards by evaluate.py --merge. One process with two levels
# (NOISE="0.5 2.0" EPISODES=100 ... fig6.sh hiker) played both in 271-280 s on an H200 (2026-12-24).
# At 1,000 episodes on an H200 (2026-12-24), one process per method: CASES=7 with two levels
# 250-290 s; since the pool shrinks in steps (hiker_jax.evaluation.DEFAULT_TAIL_WORLDS),
# CASES=2 with four levels 161-199 s, CASES=1 74-132 s; on an H100, tails from 2,048: HIKER's
# CASES=3 290 s (compile 99), ROMAN's 354 s; CASES=4 HIKER 359 s, ROMAN 442 s (its ~2,400
# failures keep all 4,000 worlds to the cap); CASES=5 two levels HIKER 262-279 s, four ROMAN 420; CASES=6 HIKER 364, ROMAN 428.
# The expert (one program per level, all cases), NOISE="0.5 1.0" and "1.5 2.0": 518 / 496 s (H200).
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
source "$(dirname "$0")/../bench/gpu_setup.sh"
methods="${*:-hiker roman expert}"
levels="${NOISE:-0.5 1.0 1.5 2.0}"
evaluate() {  # METHOD DIR NOISE...: one evaluate.py process, timed; DIR/fig6_METHOD.{json,png,log}
  local m=$1 dir=$2; shift 2
  ( time python3 evaluate.py --method $m --noise "$@" --episodes "${EPISODES:-1000}" ${CASES:+--cases $CASES} ${EVAL_DEADLINE:+--deadline-s $EVAL_DEADLINE} \
      --json "$dir/fig6_$m.json" --png "$dir/fig6_$m.png" --no-progress ) > "$dir/fig6_$m.log" 2>&1
  grep -v -i warp "$dir/fig6_$m.log"
}
if [ -n "${SPLIT:-}${PARTS:-}" ]; then
  parts=/tmp/fig6_parts; rm -rf $parts; mkdir -p $parts  # $OUT takes 8 files: parts go in a tarball
  pairs="${PARTS:-$(for m in $methods; do for l in $levels; do echo -n "$m:$l "; done; done)}"
  methods=$(for p in $pairs; do echo ${p%%:*}; done | awk '!seen[$0]++')
  n=$(echo $pairs | wc -w)
  # the processes share the GPU's memory (JAX takes 75 % per process by default)
  export XLA_PYTHON_CLIENT_MEM_FRACTION=$(python3 -c "print(round(min(0.75, 0.9 / $n), 3))")
  for p in $pairs; do mkdir -p $parts/${p#*:}; evaluate ${p%%:*} $parts/${p#*:} ${p#*:} > /dev/null & done; wait
  for m in $methods; do
    levels=$(for p in $pairs; do [ ${p%%:*} = $m ] && echo ${p#*:}; done)
    files=$(for l in $levels; do [ -f $parts/$l/fig6_$m.json ] && echo $parts/$l/fig6_$m.json; done)
    for l in $levels; do echo "== $m $l cm"; grep -v -i warp $parts/$l/fig6_$m.log | grep -v '^$' | tail -6; done
    [ -n "$files" ] && python3 evaluate.py --merge $files --json "$out/fig6_$m.json" --png "$out/fig6_$m.png" 2>&1 | grep -v -i warp
  done
  tar czf "$out/fig6_parts.tar.gz" -C /tmp fig6_parts
else
  for m in $methods; do evaluate $m "$out" $levels; done
fi
echo "=== done $(date -u +%T)"
