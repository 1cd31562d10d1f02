#!/usr/bin/env bash
# A/B of two server binaries under the same load: both servers run at once (each idle while the other is
# measured), the load generator alternates between them (A B, B A, ...), and the medians of its p50, p99
# and throughput are printed per binary. For comparing a change with the commit before it on one machine
# in one run (build the old commit's server into another folder first).
#
# Usage: bash loadtest/run_ab_benchmark.sh SERVER_A SERVER_B [LOADGEN_ARGS...]
#   e.g. bash loadtest/run_ab_benchmark.sh /tmp/old/sparseplan-server build/release/server/sparseplan-server \
#          --mode rank --robots 1 --candidates 1024 --horizon 5
#   LOADGEN: the load generator (default build/release/loadtest/sparseplan-loadgen); SECONDS_PER_RUN
#   (default 20, after 3 s warm-up); REPEATS per binary (default 3); SERVER_ARGS: extra flags for both.
set -euo pipefail
case "${1:-}" in -h|--help|"") sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
[ $# -ge 2 ] || { echo "run_ab_benchmark: need SERVER_A and SERVER_B" >&2; exit 2; }
declare -A bin=([A]="$1" [B]="$2")
shift 2
cd "$(dirname "$0")/.."
LOADGEN="${LOADGEN:-build/release/loadtest/sparseplan-loadgen}"
SECS="${SECONDS_PER_RUN:-20}"
REPEATS="${REPEATS:-3}"
read -r -a server_args <<< "${SERVER_ARGS:-}"
TMP="$(mktemp -d)"
declare -A pid port
cleanup() {
  for b in A B; do [ -n "${pid[$b]:-}" ] && kill -TERM "${pid[$b]}" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$TMP"
}
trap cleanup EXIT
for b in A B; do
  "${bin[$b]}" --listen 127.0.0.1:0 --port-file "$TMP/port-$b" --metrics-listen "" --quiet --threads 2 \
    "${server_args[@]}" 2>"$TMP/server-$b.log" &
  pid[$b]=$!
done
for b in A B; do
  for _ in $(seq 600); do [ -s "$TMP/port-$b" ] && break; sleep 0.1; done
  if [ ! -s "$TMP/port-$b" ]; then cat "$TMP/server-$b.log" >&2; exit 1; fi
  port[$b]=$(cat "$TMP/port-$b")
done
for ((r = 1; r <= REPEATS; r++)); do
  order="A B"
  (( r % 2 == 0 )) && order="B A"
  for b in $order; do
    "$LOADGEN" --target "127.0.0.1:${port[$b]}" --duration-s "$SECS" --warmup-s 3 --json "$@" > "$TMP/$b-$r.json"
  done
done
/usr/bin/python3 - "$TMP" "$REPEATS" "${bin[A]}" "${bin[B]}" <<'EOF'
import json, statistics, sys
tmp, repeats, names = sys.argv[1], int(sys.argv[2]), {"A": sys.argv[3], "B": sys.argv[4]}
print("| server | runs p50 ms | runs p99 ms | median p50 / p99 ms | median req/s |")
print("|---|---|---|---|---|")
for b in ("A", "B"):
    runs = [json.load(open("%s/%s-%d.json" % (tmp, b, r))) for r in range(1, repeats + 1)]
    p50 = [x["latency_ms"]["p50"] for x in runs]
    p99 = [x["latency_ms"]["p99"] for x in runs]
    print("| %s `%s` | %s | %s | %.1f / %.1f | %.2f |" % (
        b, names[b], ", ".join("%.1f" % v for v in p50), ", ".join("%.1f" % v for v in p99),
        statistics.median(p50), statistics.median(p99), statistics.median(x["throughput_rps"] for x in runs)))
EOF
