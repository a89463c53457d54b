#!/usr/bin/env bash
# Does one evaluate.py command repeat on a GPU? Two runs side by side with XLA's defaults,
# then two with XLA_FLAGS=--xla_gpu_deterministic_ops=true (deterministic scatter-adds and
# no autotuning choice left to timing), each pair's cells compared (success counts, mean
# lengths, where failures stopped; timings left out). CPU runs repeat (tests/test_evaluate).
#   bash bench/gpu_determinism.sh [METHOD] [CASE] [NOISE] [EPISODES]   (default hiker 3 2.0 300)
# MODES="deterministic" runs one pair only: a pair of the defaults took 358 s (H200, 2026-12-25,
# compile 73 s, play 273 s: HIKER's failures run to the cap), so both pairs need two calls.
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
source "$(dirname "$0")/gpu_setup.sh"
method=${1:-hiker}; case=${2:-3}; noise=${3:-2.0}; episodes=${4:-300}
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.4
one() {  # NAME: one evaluate.py run, its JSON and log in $out
  ( time python3 evaluate.py --method $method --cases $case --noise $noise --episodes $episodes \
      --json "$out/$1.json" --no-progress ) > "$out/$1.log" 2>&1
}
for mode in ${MODES:-default deterministic}; do
  [ $mode = deterministic ] && export XLA_FLAGS="${XLA_FLAGS:-} --xla_gpu_deterministic_ops=true"
  one ${mode}_a & one ${mode}_b & wait
  grep -h "compiled in\|^real" "$out/${mode}_a.log" "$out/${mode}_b.log"
  python3 - "$out/${mode}_a.json" "$out/${mode}_b.json" $mode <<'EOF'
import json, sys
keep = ("successes", "mean_success_steps", "stopped_at", "manipulations_done")
a, b = ([{k: c.get(k) for k in keep} for c in json.load(open(p))["cells"]] for p in sys.argv[1:3])
print(f"{sys.argv[3]}: {'the same' if a == b else 'DIFFERENT'}\n  a {a}\n  b {b}")
EOF
done
echo "=== done $(date -u +%T)"
