#!/usr/bin/env bash
# Builds the `fuzz` preset (clang-14, ASan + UBSan, libFuzzer) and runs every fuzz target for a fixed time.
# Usage: tests/fuzz/run_fuzzers.sh SECONDS
# Exits non-zero if any target crashes; prints one summary line per target. Crash inputs and full logs go to
# build/fuzz/fuzz-out/. The repository corpus is copied to a temporary directory and never modified.
set -euo pipefail

if [[ $# -ne 1 || ! $1 =~ ^[0-9]+$ || $1 -eq 0 ]]; then
  echo "usage: $0 SECONDS" >&2
  exit 2
fi
duration=$1  # not $SECONDS: bash reserves that name

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$repo"

# Each fuzz target <name>_fuzz takes its seeds from tests/fuzz/corpus/<name>/.
targets=(safetensors request)

cmake --preset fuzz >/dev/null
# Build only the fuzz targets, so unrelated parts of core/ cannot break the fuzz build.
cmake --build --preset fuzz --target "${targets[@]/%/_fuzz}"

out="$repo/build/fuzz/fuzz-out"
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# UBSan only reports and continues by default; make it abort so libFuzzer records the input as a crash.
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:abort_on_error=1:print_stacktrace=1}
export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1}

failed=0
summary=()
for t in "${targets[@]}"; do
  bin="$repo/build/fuzz/tests/fuzz/${t}_fuzz"
  corpus="$work/$t"
  mkdir -p "$corpus"
  if [[ -d "$repo/tests/fuzz/corpus/$t" ]]; then
    cp -R "$repo/tests/fuzz/corpus/$t/." "$corpus/"
  fi
  seeds=$(find "$corpus" -type f | wc -l)
  log="$out/${t}_fuzz.log"
  echo "running ${t}_fuzz for ${duration}s (log: $log)"
  set +e
  "$bin" "$corpus" -max_total_time="$duration" -max_len=65536 -print_final_stats=1 \
    -artifact_prefix="$out/${t}_fuzz-" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(sed -n 's/^stat::number_of_executed_units: *\([0-9]*\).*/\1/p' "$log" | tail -n 1)
  final=$(find "$corpus" -type f | wc -l)
  if [[ $rc -eq 0 ]]; then
    summary+=("${t}_fuzz: OK, ${execs:-?} execs in ${duration}s, corpus ${seeds} -> ${final} inputs")
  else
    failed=1
    crash=$(grep -o "Test unit written to .*" "$log" | tail -n 1 | sed 's/Test unit written to //')
    summary+=("${t}_fuzz: FAILED (exit $rc) after ${execs:-?} execs; input: ${crash:-none}; log: $log")
    tail -n 40 "$log" >&2
  fi
done

printf '%s\n' "${summary[@]}"
exit "$failed"
