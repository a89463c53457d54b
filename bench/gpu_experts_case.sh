#!/usr/bin/env bash
# One GPU call: the long-horizon scripted expert on cases 1-7 (MJX, 1,000 episodes per cell),
# one process per noise level side by side; each writes $OUT/experts_case_<noise>.json and
# its log (progress every 30 s, so a cut run says where it was). Each process stops playing
# 45 s before EXPERTS_TIMEOUT (--deadline-s; one 200-decision call of the 2,048-world pool
# takes ~20 s) and writes what ended, the episodes still playing as bounds (bench/experts.py).
#   bash bench/gpu_experts_case.sh "0.5 1.0" [EPISODES] [POOL_WORLDS]   (on the GPU machine)
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
levels="${1:-0.5 1.0}"; episodes="${2:-1000}"; pool="${3:-2048}"
source "$(dirname "$0")/gpu_setup.sh"
n=$(echo $levels | wc -w)
export XLA_PYTHON_CLIENT_MEM_FRACTION=$(python3 -c "print(round(0.9 / $n, 2))")
for noise in $levels; do
  ( timeout "${EXPERTS_TIMEOUT:-560}" python3 bench/experts.py --only case --episodes "$episodes" \
      --pool-worlds "$pool" --noise "$noise" --deadline-s $(( ${EXPERTS_TIMEOUT:-560} - 45 )) --json "$out/experts_case_$noise.json" 2>&1 \
      | grep -v -i warp > "$out/experts_case_$noise.log" ) &
done
wait
for noise in $levels; do echo "== $noise cm"; tail -24 "$out/experts_case_$noise.log"; done
ls -la "$out"
