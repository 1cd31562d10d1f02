#!/usr/bin/env bash
# Sets up a fresh machine, builds sparseplan and runs the main job.
# Until the planning server lands, the main job is the engine demo: a small random-weight world model
# ranks candidate action chunks with sparse imagination and runs one MPC-CEM step, printing the
# ranking and the per-stage timings.
#
# Usage: bash scripts/demo.sh [extra flags for `sparseplan-engine demo`]
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target sparseplan-engine
./build/release/tools/sparseplan-engine demo "$@"
