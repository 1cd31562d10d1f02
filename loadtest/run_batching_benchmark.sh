#!/usr/bin/env bash
# Batching benchmark: the same server with continuous batching on and off, 1/4/16 closed-loop robots.
# Usage: bash loadtest/run_batching_benchmark.sh [BUILD_DIR] [MODE] [SECONDS] [extra loadgen flags...]
#   MODE: rank (K=10 candidates per request, policy-guided) or plan (server-side CEM)
#   SERVER_ARGS: extra sparseplan-server flags for both runs, e.g. SERVER_ARGS="--default-model DIR"
#   ROBOTS: the robot counts to run (default "1 4 16")
set -euo pipefail
BUILD="${1:-build/release}"
MODE="${2:-rank}"
SECS="${3:-15}"
shift $(( $# > 3 ? 3 : $# )) || true
read -r -a server_args <<< "${SERVER_ARGS:-}"
read -r -a robot_counts <<< "${ROBOTS:-1 4 16}"
cd "$(dirname "$0")/.."
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
for batching in on off; do
  flags=(--listen 127.0.0.1:0 --port-file "$TMP/port" --metrics-listen "" --quiet "${server_args[@]}")
  [ "$batching" = off ] && flags+=(--no-batching)
  rm -f "$TMP/port"
  "$BUILD/server/sparseplan-server" "${flags[@]}" 2>"$TMP/server.log" &
  pid=$!
  for _ in $(seq 300); do [ -s "$TMP/port" ] && break; sleep 0.1; done
  if [ ! -s "$TMP/port" ]; then cat "$TMP/server.log" >&2; kill "$pid" 2>/dev/null || true; exit 1; fi
  port=$(cat "$TMP/port")
  for robots in "${robot_counts[@]}"; do
    printf 'batching %-3s ' "$batching"
    "$BUILD/loadtest/sparseplan-loadgen" --target "127.0.0.1:$port" --mode "$MODE" --robots "$robots" \
      --duration-s "$SECS" --warmup-s 2 "$@"
  done
  kill -TERM "$pid"
  wait "$pid" || true
done
