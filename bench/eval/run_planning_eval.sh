#!/usr/bin/env bash
# Planning evaluation: success rate of MPC-CEM with the embedded models, as the paper's Table 1 compares
# them (grouped-attention model at full tokens and at 50% / 90% drop, the full-attention baseline at 50%
# drop, the CLS-token baseline). Each configuration runs the real server and sparseplan-robot (Planner.Stream
# in the SmolVLA async pattern, real time); success is judged by the simulator after acting, never sent to
# the planner. Prints one Markdown row per configuration and writes the raw JSON summaries to OUT.
#
# Usage: bash bench/eval/run_planning_eval.sh OUT [ENV=pointmaze] [EPISODES=10] [STEPS=150] [BUILD=build/release]
set -euo pipefail
case "${1:-}" in -h|--help|"") sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; [ -n "${1:-}" ]; exit ;; esac
cd "$(dirname "$0")/../.."
out="${1:?usage: run_planning_eval.sh OUT [ENV] [EPISODES] [STEPS] [BUILD]}"
env="${2:-pointmaze}"
episodes="${3:-10}"
steps="${4:-150}"
bin="${5:-build/release}"
mkdir -p "$out"
# model folder | drop ratio | label
configs=(
  "$env|0|grouped, full tokens"
  "$env|0.5|grouped, 50% drop"
  "$env|0.9|grouped, 90% drop"
  "$env-full|0.5|full-attention model, 50% drop"
  "$env-cls|0|CLS-token model"
)
cem=(--horizon 5 --samples 100 --topk 10 --iterations 5 --warm-start)
echo "| configuration | success | mean final distance | action latency p50 / p99 ms | underruns |"
echo "|---|---|---|---|---|"
for c in "${configs[@]}"; do
  IFS='|' read -r model drop label <<< "$c"
  port_file="$out/port"
  rm -f "$port_file"
  "$bin/server/sparseplan-server" --listen 127.0.0.1:0 --port-file "$port_file" --metrics-listen "" --quiet \
    --default-model "models/$model" 2> "$out/server-$model-$drop.log" &
  pid=$!
  for _ in $(seq 600); do [ -s "$port_file" ] && break; sleep 0.1; done
  json="$out/$model-$drop.json"
  "$bin/client/sparseplan-robot" --target "127.0.0.1:$(cat "$port_file")" --env "$env" --episodes "$episodes" \
    --steps "$steps" --seed 100 --drop-ratio "$drop" "${cem[@]}" --json --quiet > "$json" || true
  kill -TERM "$pid"; wait "$pid" || true
  /usr/bin/python3 - "$json" "$label" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
s, eps = d["summary"], d["episodes"]
dist = sum(e["final_distance"] for e in eps) / max(1, len(eps))
lat = s["latency_ms"]
print(f"| {sys.argv[2]} | {s['successes']}/{s['episodes']} | {dist:.2f} | {lat['p50']:.0f} / {lat['p99']:.0f} | "
      f"{s['underruns']} of {s['steps']} steps |")
PY
done
