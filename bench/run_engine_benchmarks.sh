#!/usr/bin/env bash
# Runs the engine benchmarks behind docs/BENCHMARKS.md in one go, on an otherwise idle machine:
#   1. engine_bench: GEMM roofline, predictor calls (DINO-WM and small scale, drop 0..0.9, stage
#      breakdown), K=100 H=5 rollouts at small scale;
#   2. engine_bench --rollout: the K=100 H=5 rollout at DINO-WM scale, drop 0 and 0.5;
#   3. the PyTorch reference on the same weights and threads: one predictor call (batch 16) with and
#      without the OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE override, then the K=100 H=5 rollout at the faster
#      setting (a K=100 PyTorch rollout takes minutes).
# Usage: bash bench/run_engine_benchmarks.sh OUT_DIR [BUILD_DIR]
set -euo pipefail
OUT="${1:?usage: run_engine_benchmarks.sh OUT_DIR [BUILD_DIR]}"
BUILD="${2:-build/release}"
mkdir -p "$OUT"
cd "$(dirname "$0")/.."
PY=/usr/bin/python3
BUNDLE="$OUT/dinowm-bundle"

lscpu > "$OUT/lscpu.txt"
if [ ! -f "$BUNDLE/model.json" ]; then
  $PY tests/reference/make_reference.py --preset dinowm --out "$OUT/dinowm-ref" --bundle-only >/dev/null
  rm -rf "$BUNDLE" && mv "$OUT/dinowm-ref/bundle" "$BUNDLE"
fi

echo "== engine_bench (predictor calls, small rollouts)"
"$BUILD/bench/engine_bench" --threads=2 --bundle="$BUNDLE" | tee "$OUT/engine.txt"
echo "== engine_bench --rollout (DINO-WM scale K=100 H=5)"
"$BUILD/bench/engine_bench" --threads=2 --bundle="$BUNDLE" --rollout \
  --benchmark_filter='GemmPeak/4704|RolloutK100H5/dinowm' | tee "$OUT/engine_rollout.txt"

echo "== PyTorch predictor call, with and without the OpenBLAS override"
$PY bench/torch_rollout_bench.py --bundle "$BUNDLE" --threads 2 --repeats 3 --warmup 1 --skip-rollout \
  --drop 0 0.5 > "$OUT/torch_override.json"
env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE $PY bench/torch_rollout_bench.py --bundle "$BUNDLE" --threads 2 \
  --repeats 3 --warmup 1 --skip-rollout --drop 0 0.5 > "$OUT/torch_no_override.json"
faster=$($PY - "$OUT" <<'PYEOF'
import json, sys
d = sys.argv[1]
a = json.load(open(d + "/torch_override.json"))["results"]["drop0"]["predictor_b16_s"]
b = json.load(open(d + "/torch_no_override.json"))["results"]["drop0"]["predictor_b16_s"]
print("override" if a <= b else "no_override")
PYEOF
)
echo "faster PyTorch setting: $faster"
echo "== PyTorch K=100 H=5 rollout ($faster)"
if [ "$faster" = override ]; then
  $PY bench/torch_rollout_bench.py --bundle "$BUNDLE" --threads 2 --repeats 1 --warmup 0 --rollout-warmup 0 \
    -K 100 --drop 0 > "$OUT/torch_rollout.json"
else
  env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE $PY bench/torch_rollout_bench.py --bundle "$BUNDLE" --threads 2 \
    --repeats 1 --warmup 0 --rollout-warmup 0 -K 100 --drop 0 > "$OUT/torch_rollout.json"
fi
cat "$OUT/torch_rollout.json"
