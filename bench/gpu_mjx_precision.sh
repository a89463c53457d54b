#!/usr/bin/env bash
# One GPU call: the long-horizon expert (bench/experts.py --only case) at one noise level,
# twice side by side on the same episodes: MJX physics traced at JAX's default matmul
# precision (TF32 on Ampere and later) and at "highest" (true float32, the project's
# default: envs/lab/physics.py). Compares the episodes that end on non-finite physics and
# the play time. Writes $OUT/precision_<p>.json and .log.
#   bash bench/gpu_mjx_precision.sh [NOISE] [EPISODES]        (on the GPU machine)
#   bash bench/gpu_mjx_precision.sh speed [WORLDS]    physics speed only: bench/env.py under
#     each precision, one after the other ($OUT/env_<p>.json)
set -uo pipefail
out="${OUT:-out}"; mkdir -p "$out"
noise="${1:-2.0}"; episodes="${2:-500}"
source "$(dirname "$0")/gpu_setup.sh"
if [ "$noise" = speed ]; then
  for p in default highest; do
    HIKER_MJX_MATMUL_PRECISION=$p python3 bench/env.py --worlds ${2:-4096} --steps 50 --c-worlds 256 \
      --c-physics-steps 200 --json "$out/env_$p.json" 2>&1 | grep -v -i warp | tail -6
  done
  exit 0
fi
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.45
for p in default highest; do
  ( HIKER_MJX_MATMUL_PRECISION=$p timeout "${EXPERTS_TIMEOUT:-560}" python3 bench/experts.py --only case \
      --episodes "$episodes" --noise "$noise" --deadline-s $(( ${EXPERTS_TIMEOUT:-560} - 45 )) \
      --json "$out/precision_$p.json" 2>&1 | grep -v -i warp > "$out/precision_$p.log" ) &
done
wait
for p in default highest; do echo "== MJX matmul precision $p"; tail -22 "$out/precision_$p.log"; done
ls -la "$out"
