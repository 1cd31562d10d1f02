#!/usr/bin/env bash
# Batching benchmark: the same server with continuous batching on and off, closed-loop robots.
#
# Usage: bash loadtest/run_batching_benchmark.sh [BUILD_DIR] [MODE] [SECONDS] [extra loadgen flags...]
#   MODE: rank (K candidates per request, --candidates, default 10) or plan (server-side CEM)
#   SERVER_ARGS: extra sparseplan-server flags for both servers, e.g. SERVER_ARGS="--default-model DIR"
#   ROBOTS: the robot counts to run (default "1 4 16")
#   REPEATS: runs per robot count and mode (default 3)
#   OUT: folder for the raw loadgen JSON (default: a temporary folder, removed at exit)
#
# Both servers (batching on, batching off) run at once and stay idle while the other is measured; runs
# alternate on/off/off/on/... so that drift of this noisy machine falls on both modes alike. Prints each
# run, then the medians per robot count and mode and the median of the per-pair throughput ratios.
set -euo pipefail
BUILD="${1:-build/release}"
MODE="${2:-rank}"
SECS="${3:-10}"
shift $(( $# > 3 ? 3 : $# )) || true
read -r -a server_args <<< "${SERVER_ARGS:-}"
read -r -a robot_counts <<< "${ROBOTS:-1 4 16}"
REPEATS="${REPEATS:-3}"
cd "$(dirname "$0")/.."
TMP="$(mktemp -d)"
OUT_DIR="${OUT:-$TMP/runs}"
mkdir -p "$OUT_DIR"
declare -A pid port
cleanup() {
  for b in on off; do [ -n "${pid[$b]:-}" ] && kill -TERM "${pid[$b]}" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$TMP"
}
trap cleanup EXIT

for b in on off; do
  flags=(--listen 127.0.0.1:0 --port-file "$TMP/port-$b" --metrics-listen "" --quiet "${server_args[@]}")
  [ "$b" = off ] && flags+=(--no-batching)
  "$BUILD/server/sparseplan-server" "${flags[@]}" 2>"$TMP/server-$b.log" &
  pid[$b]=$!
done
for b in on off; do
  for _ in $(seq 600); do [ -s "$TMP/port-$b" ] && break; sleep 0.1; done
  if [ ! -s "$TMP/port-$b" ]; then cat "$TMP/server-$b.log" >&2; exit 1; fi
  port[$b]=$(cat "$TMP/port-$b")
done

for robots in "${robot_counts[@]}"; do
  for ((r = 1; r <= REPEATS; r++)); do
    order="on off"
    (( r % 2 == 0 )) && order="off on"
    for b in $order; do
      f="$OUT_DIR/$MODE-r$robots-$b-$r.json"
      "$BUILD/loadtest/sparseplan-loadgen" --target "127.0.0.1:${port[$b]}" --mode "$MODE" --robots "$robots" \
        --duration-s "$SECS" --warmup-s 2 --json "$@" > "$f"
      /usr/bin/python3 loadtest/summarize_batching.py --run "$f" "$b" "$r"
    done
  done
done
/usr/bin/python3 "loadtest/summarize_batching.py" "$OUT_DIR" "$MODE"
