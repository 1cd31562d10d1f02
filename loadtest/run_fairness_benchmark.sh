#!/usr/bin/env bash
# Fair sharing benchmark: how much a heavy client (Rank, K = 1024 candidates, H = 5, back to back) slows a
# light one (Rank, K = 8, H = 5, one robot, closed loop), on a server with chunked jobs (the default,
# --max-chunk-ms 50) and on one that never splits a job (--max-chunk-ms 0, the earlier behaviour).
#
# Usage: bash loadtest/run_fairness_benchmark.sh [BUILD_DIR] [SECONDS]
#   SERVER_ARGS: extra flags for both servers; REPEATS: runs per cell (default 3); OUT: keep raw JSON here
#
# Both servers run at once and stay idle while the other is measured. Per server and repeat: the light
# client alone, then the light client while the heavy one runs. Prints every run and, per server, the
# medians of the light client's p50 / p99 alone and beside the heavy client, and the target the issue
# sets: p99 beside the heavy client <= 1.1 x p99 alone + one chunk (50 ms).
set -euo pipefail
case "${1:-}" in -h|--help) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit ;; esac
BUILD="${1:-build/release}"
SECS="${2:-15}"
read -r -a server_args <<< "${SERVER_ARGS:-}"
REPEATS="${REPEATS:-3}"
cd "$(dirname "$0")/.."
TMP="$(mktemp -d)"
OUT_DIR="${OUT:-$TMP/runs}"
mkdir -p "$OUT_DIR"
declare -A pid port
cleanup() {
  for b in chunked whole; do [ -n "${pid[$b]:-}" ] && kill -TERM "${pid[$b]}" 2>/dev/null || true; done
  jobs -p | xargs -r kill 2>/dev/null || true
  wait 2>/dev/null || true
  rm -rf "$TMP"
}
trap cleanup EXIT

for b in chunked whole; do
  flags=(--listen 127.0.0.1:0 --port-file "$TMP/port-$b" --metrics-listen "" --quiet --threads 2 "${server_args[@]}")
  [ "$b" = whole ] && flags+=(--max-chunk-ms 0)
  "$BUILD/server/sparseplan-server" "${flags[@]}" 2>"$TMP/server-$b.log" &
  pid[$b]=$!
done
for b in chunked whole; do
  for _ in $(seq 600); do [ -s "$TMP/port-$b" ] && break; sleep 0.1; done
  if [ ! -s "$TMP/port-$b" ]; then cat "$TMP/server-$b.log" >&2; exit 1; fi
  port[$b]=$(cat "$TMP/port-$b")
done

loadgen() {  # loadgen SERVER OUT K SECONDS
  "$BUILD/loadtest/sparseplan-loadgen" --target "127.0.0.1:${port[$1]}" --mode rank --robots 1 --candidates "$3" \
    --horizon 5 --duration-s "$4" --warmup-s 2 --json > "$2"
}
for ((r = 1; r <= REPEATS; r++)); do
  order="chunked whole"
  (( r % 2 == 0 )) && order="whole chunked"
  for b in $order; do
    loadgen "$b" "$OUT_DIR/$b-alone-$r.json" 8 "$SECS"
    loadgen "$b" "$OUT_DIR/$b-heavy-$r.json" 1024 $((SECS + 4)) &
    heavy=$!
    sleep 1
    loadgen "$b" "$OUT_DIR/$b-beside-$r.json" 8 "$SECS"
    wait "$heavy"
    echo "run $r $b done"
  done
done

/usr/bin/python3 - "$OUT_DIR" "$REPEATS" <<'EOF'
import json, statistics, sys
out, repeats = sys.argv[1], int(sys.argv[2])
def load(name):
    return json.load(open("%s/%s.json" % (out, name)))
print("| server | light alone p50 / p99 ms | light beside heavy p50 / p99 ms | p99 target (1.1 x alone + 50) | heavy req/s | errors |")
print("|---|---|---|---|---|---|")
for b in ("chunked", "whole"):
    alone = [load("%s-alone-%d" % (b, r)) for r in range(1, repeats + 1)]
    beside = [load("%s-beside-%d" % (b, r)) for r in range(1, repeats + 1)]
    heavy = [load("%s-heavy-%d" % (b, r)) for r in range(1, repeats + 1)]
    med = lambda runs, q: statistics.median(x["latency_ms"][q] for x in runs)
    errors = sum(x["requests"] - x["ok"] for x in alone + beside + heavy)
    target = 1.1 * med(alone, "p99") + 50
    print("| %s | %.1f / %.1f | %.1f / %.1f | %.1f (%s) | %.2f | %d |" % (
        b, med(alone, "p50"), med(alone, "p99"), med(beside, "p50"), med(beside, "p99"), target,
        "met" if med(beside, "p99") <= target else "missed",
        statistics.median(x["throughput_rps"] for x in heavy), errors))
EOF
