#!/usr/bin/env bash
# Sets up a fresh machine and runs every test: installs the Debian packages, builds the release
# preset, fuzzes the file parsers for FUZZ_SECONDS (default 60) under ASan/UBSan, then runs ctest,
# whose summary is the last thing printed.
#
# Usage: bash scripts/test.sh          (FUZZ_SECONDS=0 skips fuzzing; JOBS=N sets build parallelism)
set -euo pipefail
cd "$(dirname "$0")/.."

FUZZ_SECONDS="${FUZZ_SECONDS:-60}"
JOBS="${JOBS:-$(nproc)}"

bash scripts/setup.sh

echo "== build (release preset)"
cmake --preset release >/dev/null
cmake --build --preset release -j "$JOBS"

if [ "$FUZZ_SECONDS" -gt 0 ]; then
  echo "== fuzz (${FUZZ_SECONDS}s per target, clang + ASan/UBSan)"
  bash tests/fuzz/run_fuzzers.sh "$FUZZ_SECONDS"
fi

echo "== ctest"
ctest --preset release -j "$JOBS" --timeout 900
