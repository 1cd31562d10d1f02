#!/usr/bin/env bash
# Regenerates the closed-loop tables of docs/RESULTS.md with sparseplan-eval (lockstep, the paper's
# protocol: MPC-CEM H 5, 100 samples, top 10, 10 iterations, all planned steps executed, at most 15 MPC
# steps for PointMaze / PushT and 10 for Wall), in process on the engine, evaluation seed 99:
#   1. the diagnosis: planners A (sim-state), B (sim-latent) and C (model) at all tokens and 50% drop,
#      DIAG_EPISODES episodes each (default 50);
#   2. the Table 1 / Table 2 analogs: the grouped model at drop 0..90%, the full-attention model at
#      50% / 70%, the CLS-token model, TABLE_EPISODES episodes each (default 20).
# Each step writes OUT/<env>-<part>/{results.json,results.md,success.png,time.png}.
# Time on the 2-core machine (AVX-512): about 65 min for the PointMaze diagnosis at 50 episodes and about
# 90 min for its table at 20 episodes; Wall is shorter (10 MPC steps). Expect ~5 h for both envs.
#
# Usage: bash bench/eval/run_results.sh OUT [ENV ...]      (default envs: pointmaze wall; pusht too)
#        BUILD=build/release DIAG_EPISODES=50 TABLE_EPISODES=20 PARTS="diagnosis table"
set -euo pipefail
case "${1:-}" in -h|--help|"") sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; [ -n "${1:-}" ]; exit ;; esac
cd "$(dirname "$0")/../.."
out="$1"; shift
envs=("$@"); [ ${#envs[@]} -gt 0 ] || envs=(pointmaze wall)
bin="${BUILD:-build/release}/bench/eval/sparseplan-eval"
parts="${PARTS:-diagnosis table}"
[ -x "$bin" ] || { echo "run_results: build first (cmake --build --preset release)" >&2; exit 2; }
mkdir -p "$out"
for env in "${envs[@]}"; do
  start=$(date +%s)
  if [[ " $parts " == *" diagnosis "* ]]; then
    "$bin" run --env "$env" --model "models/$env" --planner sim-state,sim-latent,model --drop-ratios 0,0.5 \
      --episodes "${DIAG_EPISODES:-50}" --out "$out/$env-diagnosis" --quiet
  fi
  if [[ " $parts " == *" table "* ]]; then
    "$bin" run --env "$env" --model "models/$env" --planner model --drop-ratios 0,0.1,0.2,0.3,0.5,0.7,0.9 \
      --episodes "${TABLE_EPISODES:-20}" --out "$out/$env-table-grouped" --quiet
    siblings=()  # the baselines that exist
    for m in "models/$env-full" "models/$env-cls"; do [ -s "$m/model.json" ] && siblings+=(--model "$m"); done
    if [ ${#siblings[@]} -gt 0 ]; then
      "$bin" run --env "$env" "${siblings[@]}" --planner model \
        --drop-ratios 0,0.5,0.7 --episodes "${TABLE_EPISODES:-20}" --out "$out/$env-table-baselines" --quiet
    fi
  fi
  echo "run_results: $env took $(( ($(date +%s) - start) / 60 )) min"
done
