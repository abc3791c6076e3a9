#!/usr/bin/env bash
# The GPU check: what motif-rl's CUDA paths deliver on one GPU, in at most 8 minutes.
#
#   scripts/gpu_check.sh [OUT_DIR]      # OUT_DIR (default: a new temp dir) keeps each part's log
#
# Parts (bench/gpu_check.py; each under its own `timeout`, a failed one does not stop the rest):
#   env       ManiSkill physx_cuda steps/s at num_envs 256 through motif_rl's make_env
#   train     one Stage III training run at the paper preset's sizes, bf16 on, then off
#   eval      motif-rl eval --policy hold --num-envs 50 on panda/PushCube
#   residual  motif-rl residual --policy hold num_envs=64 eval_num_envs=50, 6400 env steps (SAC)
# Every part prints `RESULT name=value` lines; they are repeated together at the end and saved
# to OUT_DIR/results.txt. What each one means: docs/scaling.md, "GPU check".
#
# Without CUDA (torch.cuda.is_available() is False) it prints "skipped: no CUDA device" and
# exits 0. Exit 1: a part failed or timed out (its log is in OUT_DIR), or torch cannot be
# imported. PYTHON=... picks the interpreter (default .venv/bin/python, else python3).
set -u -o pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-.venv/bin/python}
[ -x "$PY" ] || PY=python3

probe=$(timeout --kill-after=2 20 "$PY" bench/gpu_check.py cuda 2>&1)
rc=$?
if [ "$rc" -eq 3 ]; then
    echo "skipped: no CUDA device ($probe)"
    exit 0
elif [ "$rc" -ne 0 ]; then
    echo "error: could not ask torch for a CUDA device with $PY (exit $rc):" >&2
    echo "$probe" | tail -n 5 >&2
    exit 1
fi
echo "$probe"

OUT=${1:-$(mktemp -d -t motif-gpu-check-XXXXXX)}
mkdir -p "$OUT"
echo "logs in $OUT"
failed=()

# part NAME SECONDS COMMAND...: run it under `timeout` (its whole process group), log it.
part() {
    local name=$1 limit=$2
    shift 2
    echo "== $name (at most ${limit} s)"
    timeout --kill-after=2 "$limit" "$@" 2>&1 | tee "$OUT/$name.log"
    local status=$?
    if [ "$status" -eq 124 ] || [ "$status" -eq 137 ]; then
        echo "FAILED $name: timed out after ${limit} s (log: $OUT/$name.log)"
        failed+=("$name")
    elif [ "$status" -ne 0 ]; then
        echo "FAILED $name: exit $status (log: $OUT/$name.log)"
        failed+=("$name")
    fi
}

# Time limits: 420 s here + 20 s for the probe (+ 2 s grace each) = 452 s, under 8 minutes.
part env 65 "$PY" bench/gpu_check.py env --num-envs 256 --steps 200
part train-bf16 75 "$PY" bench/gpu_check.py train --amp on --steps 60
part train-fp32 75 "$PY" bench/gpu_check.py train --amp off --steps 60
part eval 85 "$PY" bench/gpu_check.py eval --num-envs 50 --out "$OUT/eval"
part residual 120 "$PY" bench/gpu_check.py residual --num-envs 64 --steps 6400 --out "$OUT/residual"

echo "== results ($probe)"
cat "$OUT"/*.log | grep '^RESULT ' | tee "$OUT/results.txt"
if [ "${#failed[@]}" -ne 0 ]; then
    echo "gpu check: ${#failed[@]} part(s) failed: ${failed[*]}"
    exit 1
fi
echo "gpu check: all 5 parts passed"
