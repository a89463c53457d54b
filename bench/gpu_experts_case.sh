#!/usr/bin/env bash
# One GPU call: the long-horizon scripted expert on cases 1-7 (MJX, 1,000 episodes per cell),
# one process per noise level side by side; each writes $OUT/experts_case_<noise>.json and
# its log (progress every 30 s, so a cut run says where it was).
#   bash bench/gpu_experts_case.sh "0.5 1.0" [EPISODES] [POOL_WORLDS]   (on the GPU machine)
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
levels="${1:-0.5 1.0}"; episodes="${2:-1000}"; pool="${3:-2048}"
source "$(dirname "$0")/gpu_setup.sh"
n=$(echo $levels | wc -w)
export XLA_PYTHON_CLIENT_MEM_FRACTION=$(python3 -c "print(round(0.9 / $n, 2))")
for noise in $levels; do
  ( timeout "${EXPERTS_TIMEOUT:-560}" python3 bench/experts.py --only case --episodes "$episodes" \
      --pool-worlds "$pool" --noise "$noise" --json "$out/experts_case_$noise.json" 2>&1 \
      | grep -v -i warp > "$out/experts_case_$noise.log" ) &
done
wait
for noise in $levels; do echo "== $noise cm"; tail -24 "$out/experts_case_$noise.log"; done
ls -la "$out"
