#!/usr/bin/env python3
"""sparseplan-loadgen against a real sparseplan-server on loopback.

Each mode (rank, stream, plan) runs briefly with --json and must report answered requests, all with code
0, and server timings; bad flag combinations exit with code 2 and name the flag; loadtest/summarize_batching.py turns runs into
the benchmark table with the per-pair ratio computed from the runs themselves.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FAILURES = []


def check(cond, what):
    if not cond:
        FAILURES.append(what)
        print(f"FAIL: {what}", file=sys.stderr)


def start_server(server, tmp, extra):
    port_file = Path(tmp) / f"port-{len(extra)}"
    log = open(Path(tmp) / "server.log", "ab")
    proc = subprocess.Popen([server, "--listen", "127.0.0.1:0", "--port-file", str(port_file),
                             "--metrics-listen", "", "--quiet", "--no-calibrate", *extra],
                            stdout=log, stderr=log)
    for _ in range(600):
        if port_file.exists() and port_file.read_text().strip():
            return proc, int(port_file.read_text())
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    proc.kill()
    raise RuntimeError("server did not start: " + (Path(tmp) / "server.log").read_text())


def loadgen(binary, port, *flags):
    return subprocess.run([binary, "--target", f"127.0.0.1:{port}", *flags], capture_output=True, text=True,
                          timeout=120)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--server", required=True)
    ap.add_argument("--loadgen", required=True)
    ap.add_argument("--summarize", required=True)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        proc, port = start_server(a.server, tmp, [])
        try:
            common = ["--duration-s", "1.5", "--warmup-s", "0.3", "--json", "--horizon", "2"]
            for mode, flags in [("rank", ["--robots", "4", "--candidates", "2"]),
                                ("stream", ["--robots", "4", "--candidates", "1"]),
                                ("plan", ["--robots", "2", "--cem-samples", "8", "--cem-topk", "2",
                                          "--cem-iterations", "2"])]:
                r = loadgen(a.loadgen, port, "--mode", mode, *flags, *common)
                check(r.returncode == 0, f"{mode}: exit code {r.returncode}: {r.stderr}")
                if r.returncode != 0:
                    continue
                j = json.loads(r.stdout)
                check(j["mode"] == mode, f"{mode}: mode echoed as {j['mode']}")
                check(j["ok"] > 0 and j["ok"] == j["requests"], f"{mode}: {j['ok']} ok of {j['requests']}")
                check(set(j["codes"]) == {"0"}, f"{mode}: codes {j['codes']}")
                check(j["server_ms_p50"]["total"] > 0, f"{mode}: no server timings")
                check(j["latency_ms"]["p99"] >= j["latency_ms"]["p50"] > 0, f"{mode}: latency {j['latency_ms']}")

            r = loadgen(a.loadgen, port, "--mode", "stream", "--rate", "5", "--duration-s", "1")
            check(r.returncode == 2 and "--rate" in r.stderr, f"stream with --rate: {r.returncode} {r.stderr}")
            r = loadgen(a.loadgen, port, "--mode", "teleport")
            check(r.returncode != 0 and "--mode" in (r.stderr + r.stdout), "unknown mode accepted")
        finally:
            proc.terminate()
            proc.wait(timeout=30)

        # The summary: medians and the per-pair ratio, from two synthetic pairs of runs.
        runs = Path(tmp) / "runs"
        runs.mkdir()
        def run(b, i, rps, p50, p99, ok=100, requests=100):
            (runs / f"rank-r16-{b}-{i}.json").write_text(json.dumps({
                "robots": 16, "throughput_rps": rps, "latency_ms": {"p50": p50, "p99": p99}, "ok": ok,
                "requests": requests, "batched_with_p50": 7, "server_ms_p50": {"queue": 1, "imagine": 2}}))
        run("on", 1, 300.0, 10.0, 20.0)
        run("off", 1, 200.0, 15.0, 25.0)
        run("on", 2, 330.0, 11.0, 21.0)
        run("off", 2, 300.0, 12.0, 22.0, ok=99)
        r = subprocess.run([sys.executable, a.summarize, str(runs), "rank"], capture_output=True, text=True)
        check(r.returncode == 0, f"summarize: {r.stderr}")
        row = [l for l in r.stdout.splitlines() if l.startswith("| 16 |")]
        check(len(row) == 1, f"summarize: no row for 16 robots in {r.stdout!r}")
        if row:
            cells = [c.strip() for c in row[0].strip("|").split("|")]
            check(cells[1] == "315.0" and cells[3] == "250.0", f"summarize: medians {cells}")
            check(cells[5].startswith("1.30 (1.50, 1.10)"), f"summarize: ratios {cells[5]}")
            check(cells[6] == "0 / 1", f"summarize: failed counts {cells[6]}")
        r = subprocess.run([sys.executable, a.summarize, str(runs), "plan"], capture_output=True, text=True)
        check(r.returncode == 1 and "no plan" in r.stderr, "summarize: a mode without runs is not an error")

    if FAILURES:
        print(f"{len(FAILURES)} check(s) failed", file=sys.stderr)
        return 1
    print("loadgen_test: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
