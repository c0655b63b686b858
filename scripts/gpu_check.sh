#!/usr/bin/env bash
# The GPU checks in one command (`make bench-gpu`): device name, the GPU tests (`pytest -m gpu`), then
# benchmarks/bench_gpu.py (physx_cuda, 1024 and 4096 sub-envs, env-only and PPO frames/s, memory; then the
# learning check of `ours` at the fixed pose with 1024 sub-envs, its results entry under $OUT/results).
# Runs on a bare CUDA machine with torch preinstalled: when .venv has no CUDA torch, it uses python3
# and the bundle .gpu/site.tar.xz made by scripts/gpu_bundle.sh (everything else the checks import).
# Outputs go to $OUT (default gpu_out/): device.txt, pytest_gpu.txt, bench_gpu.jsonl, bench_gpu.err.
#   bash scripts/gpu_check.sh            # < 10 min: tests 120 s, bench 200 s, learning check 240 s deadlines
set -uo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-gpu_out}"
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
PY=python3
if [ -x .venv/bin/python ] && .venv/bin/python -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)" 2>/dev/null; then
  PY=.venv/bin/python
elif [ -f .gpu/site.tar.xz ]; then
  SITE="${TMPDIR:-/tmp}/adadex_gpu_site"
  rm -rf "$SITE" && mkdir -p "$SITE"
  "$PY" -c "import sys, tarfile; tarfile.open(sys.argv[1]).extractall(sys.argv[2], filter='data')" .gpu/site.tar.xz "$SITE" || exit 3
  export PYTHONPATH="$PWD:$SITE${PYTHONPATH:+:$PYTHONPATH}"
else
  export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
fi
echo "gpu_check: python $("$PY" -c 'import sys, torch; print(sys.version.split()[0], "torch", torch.__version__, "cuda", torch.cuda.is_available())')"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > "$OUT/device.txt" 2>&1 || echo "no nvidia-smi" > "$OUT/device.txt"
cat "$OUT/device.txt"
timeout 120 "$PY" -m pytest -q -m gpu tests/test_envs_gpu.py -p no:cacheprovider > "$OUT/pytest_gpu.txt" 2>&1
echo "gpu tests: rc=$? ($(tail -n 1 "$OUT/pytest_gpu.txt"))"
# env + PPO parts within 200 s, then the learning check of ours (1024 sub-envs) within 240 s: under 10 min in all
timeout 460 "$PY" benchmarks/bench_gpu.py --budget-s 200 --learning-check-s 240 --out "$OUT" > "$OUT/bench_gpu.jsonl" 2> "$OUT/bench_gpu.err"
rc=$?
echo "bench_gpu: rc=$rc"
cat "$OUT/bench_gpu.jsonl"
[ $rc -eq 0 ] || tail -n 5 "$OUT/bench_gpu.err"
exit $rc
