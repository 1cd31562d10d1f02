#!/usr/bin/env bash
# The main job: a planning server and a simulated robot.
#
# Sets up the machine (scripts/setup.sh), builds sparseplan-server and sparseplan-robot, starts the server
# with the embedded default model on a free loopback port, runs the robot on PointMaze for 5 episodes of the
# paper's budget (375 actions at 20 Hz; Planner.Stream in the SmolVLA async pattern; server-side MPC-CEM with
# the paper's 100 samples, top 10, 10 iterations, horizon 5, each observation asking for its plan within the
# time its queue lasts, so the server picks the drop ratio), prints the per-episode lines and the summary,
# writes a contact sheet of each episode to build/demo/episode-<e>.png, and stops the server cleanly.
#
# The embedded default model is models/pointmaze (trained by scripts/make_default_models.sh; card in
# models/pointmaze/README.md). Success is judged by the simulator after acting and never reaches the planner.
#
# Usage: bash scripts/demo.sh [extra sparseplan-robot flags, e.g. --episodes 5 --proposals expert --json]
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target sparseplan-server sparseplan-robot

bin=build/release
work="$(mktemp -d)"
server_pid=""
cleanup() {
  if [ -n "$server_pid" ] && kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid" 2>/dev/null || true
    wait "$server_pid" 2>/dev/null || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT

# --quiet: no per-request log lines; metrics on any free port (the default 9464 may be taken).
"$bin/server/sparseplan-server" --listen 127.0.0.1:0 --port-file "$work/port" --metrics-listen 127.0.0.1:0 \
  --quiet 2>"$work/server.log" &
server_pid=$!
for _ in $(seq 600); do
  [ -s "$work/port" ] && break
  if ! kill -0 "$server_pid" 2>/dev/null; then
    echo "demo: the server exited during startup:" >&2
    cat "$work/server.log" >&2
    exit 1
  fi
  sleep 0.1
done
if [ ! -s "$work/port" ]; then
  echo "demo: the server did not start within 60 s:" >&2
  cat "$work/server.log" >&2
  exit 1
fi
port="$(cat "$work/port")"
sed 's/^/  /' "$work/server.log"

# 3 episodes of 100 actions at PointMaze's 20 Hz; CEM: horizon 5, 30 samples, top 5, 3 iterations.
status=0
mkdir -p build/demo
"$bin/client/sparseplan-robot" --target "127.0.0.1:$port" --env pointmaze --episodes 5 --steps 375 \
  --horizon 5 --samples 100 --topk 10 --iterations 10 --video build/demo/episode.png "$@" || status=$?

kill -TERM "$server_pid"
wait "$server_pid" || true
server_pid=""
sed 's/^/  /' "$work/server.log" | tail -n 2
exit "$status"
