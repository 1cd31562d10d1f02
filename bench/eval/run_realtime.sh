#!/usr/bin/env bash
# The product path in real time: sparseplan-server with the embedded default model, sparseplan-robot at
# the env's 20 Hz with default flags (SmolVLA async pattern; each observation asks for its plan within the
# time its queue lasts, so the server picks drop ratio and CEM iterations), the paper's CEM budget (100
# samples, top 10, 10 iterations, H 5) and episode length (375 actions). Prints the robot's summary and
# writes its JSON to OUT/realtime.json. Run it on a quiet machine: it measures real time.
#
# Usage: bash bench/eval/run_realtime.sh OUT [EPISODES=20] [SEED=99] [extra sparseplan-robot flags]
set -euo pipefail
case "${1:-}" in -h|--help|"") sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; [ -n "${1:-}" ]; exit ;; esac
cd "$(dirname "$0")/../.."
out="$1"; episodes="${2:-20}"; seed="${3:-99}"; shift $(( $# < 3 ? $# : 3 ))
bin="${BUILD:-build/release}"
mkdir -p "$out"
"$bin/server/sparseplan-server" --listen 127.0.0.1:0 --port-file "$out/port" --metrics-listen "" --quiet \
  2> "$out/server.log" &
pid=$!
trap 'kill -TERM $pid 2>/dev/null || true; wait $pid 2>/dev/null || true' EXIT
for _ in $(seq 600); do [ -s "$out/port" ] && break; sleep 0.1; done
"$bin/client/sparseplan-robot" --target "127.0.0.1:$(cat "$out/port")" --env pointmaze --episodes "$episodes" \
  --steps 375 --seed "$seed" --horizon 5 --samples 100 --topk 10 --iterations 10 --json "$@" > "$out/realtime.json"
python3 - "$out/realtime.json" <<'PY'
import json, subprocess, sys
r = json.load(open(sys.argv[1]))
s = r["summary"]
flags = subprocess.run(["bash", "-c", "grep -m1 flags /proc/cpuinfo | tr ' ' '\\n' | grep -E '^(avx|fma|.*bf16)' | tr '\\n' ' '"],
                       capture_output=True, text=True).stdout.strip()
drops = [e["drop_ratio"] for e in r["episodes"]]
print(f"{s['episodes']} episodes: reached {s['reached']}/{s['episodes']}, final {s['successes']}/{s['episodes']}, "
      f"underruns {s['underruns']} of {s['steps']} steps ({100 * s['underrun_ratio']:.2f}%), action latency p50 "
      f"{s['latency_ms']['p50']:.0f} ms p99 {s['latency_ms']['p99']:.0f} ms, mean drop ratio {sum(drops) / len(drops):.2f}; "
      f"CPU flags: {flags}")
PY
