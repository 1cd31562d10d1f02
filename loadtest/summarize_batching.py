#!/usr/bin/env python3
"""Summarizes run_batching_benchmark.sh runs: medians per robot count and batching mode.

Usage: summarize_batching.py RUN_DIR MODE
       summarize_batching.py --run FILE BATCHING RUN   (one line for one run)
RUN_DIR holds MODE-r<robots>-<on|off>-<run>.json files written by sparseplan-loadgen --json. Prints a
Markdown table: median throughput, p50 and p99 latency per mode, and the median of the per-run
throughput ratios (run r of "on" against run r of "off", measured next to each other).
"""
import json
import re
import statistics
import sys
from pathlib import Path


def print_run(path: str, batching: str, run: str) -> None:
    j = json.loads(Path(path).read_text())
    lat, srv = j["latency_ms"], j["server_ms_p50"]
    print(f"batching {batching:3} robots {j['robots']:3} run {run}: {j['throughput_rps']:8.1f} req/s  "
          f"p50 {lat['p50']:6.1f}  p99 {lat['p99']:6.1f} ms  (server p50: queue {srv['queue']:.2f} "
          f"imagine {srv['imagine']:.2f} ms, batched with {j['batched_with_p50']:.0f}; "
          f"ok {j['ok']} of {j['requests']})")


def main() -> int:
    if len(sys.argv) == 5 and sys.argv[1] == "--run":
        print_run(*sys.argv[2:])
        return 0
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    run_dir, mode = Path(sys.argv[1]), sys.argv[2]
    pattern = re.compile(rf"^{re.escape(mode)}-r(\d+)-(on|off)-(\d+)\.json$")
    runs: dict[int, dict[str, dict[int, dict]]] = {}
    for f in sorted(run_dir.iterdir()):
        m = pattern.match(f.name)
        if m:
            runs.setdefault(int(m[1]), {}).setdefault(m[2], {})[int(m[3])] = json.loads(f.read_text())
    if not runs:
        print(f"no {mode}-r*-on|off-*.json runs in {run_dir}", file=sys.stderr)
        return 1
    print()
    print("| robots | batching on: req/s | p50 / p99 ms | batching off: req/s | p50 / p99 ms "
          "| throughput ratio, median (runs) | failed requests on / off |")
    print("|---|---|---|---|---|---|---|")
    for robots in sorted(runs):
        by_mode = runs[robots]
        cells = []
        for b in ("on", "off"):
            rs = list(by_mode.get(b, {}).values())
            if not rs:
                cells += ["-", "-"]
                continue
            tput = statistics.median(r["throughput_rps"] for r in rs)
            p50 = statistics.median(r["latency_ms"]["p50"] for r in rs)
            p99 = statistics.median(r["latency_ms"]["p99"] for r in rs)
            cells += [f"{tput:.1f}", f"{p50:.1f} / {p99:.1f}"]
        pairs = sorted(set(by_mode.get("on", {})) & set(by_mode.get("off", {})))
        ratios = [by_mode["on"][r]["throughput_rps"] / by_mode["off"][r]["throughput_rps"] for r in pairs]
        ratio = f"{statistics.median(ratios):.2f} ({', '.join(f'{x:.2f}' for x in ratios)})" if ratios else "-"
        failed = [sum(r["requests"] - r["ok"] for r in by_mode.get(b, {}).values()) for b in ("on", "off")]
        print(f"| {robots} | {cells[0]} | {cells[1]} | {cells[2]} | {cells[3]} | {ratio} | {failed[0]} / {failed[1]} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
