#!/usr/bin/python3
"""Soak: the real sparseplan-server under mixed traffic for a while, its memory watched.

Starts the server binary, then runs until --duration seconds have passed:
  - stream churn: Stream calls opened (goal + one observation answered) and cancelled, back to back;
  - stream bursts: every --burst-every seconds, --burst-streams Stream calls opened at once (each
    answered its open), then all cancelled;
  - unary load: Rank calls with a few candidates;
  - bad input mixed in: malformed images, unknown 10 KB model names, undecodable protobuf bytes, a
    Stream whose observation goes backwards in time.
The server's resident memory (VmRSS of /proc/PID/status) is sampled every second. Steady samples are
those taken neither during a burst (300 open streams legitimately hold memory) nor within 3 s after one
(freed memory is returned to the system by the server's once-a-second trim). The time after the
warm-up (--warmup-fraction of the run, which holds at least one whole burst) is cut in thirds; the
median steady RSS of the last third must stay within --max-growth of the median of the first third
(a leak grows the level; single samples swing by several MB with the allocator's free lists, so the
levels are medians, not a peak against one sample). The script prints the samples' summary as JSON and
exits 1 when RSS grew more (or when a well-formed call failed, or a bad one was not refused with
INVALID_ARGUMENT / NOT_FOUND).

Stubs are generated at run time from the project's .proto files with the system protoc and
grpc_python_plugin, as the interop test does.

Usage: soak.py --server BIN --protoc BIN --grpc-python-plugin BIN --proto-dir DIR
               [--duration 1800] [--warmup-fraction 0.25] [--max-growth 0.10] [--out FILE.json]
               [--burst-every 60] [--burst-streams 300]
               [--server-arg=--flag ...]
"""
import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter

from server_process import start_server, stop_server


def generate_stubs(args, out_dir):
    protos = sorted(glob.glob(os.path.join(args.proto_dir, "sparseplan", "v1", "*.proto")))
    subprocess.run([args.protoc, "--proto_path=" + args.proto_dir, "--python_out=" + out_dir,
                    "--grpc_out=" + out_dir, "--plugin=protoc-gen-grpc=" + args.grpc_python_plugin] + protos,
                   check=True)
    sys.path.insert(0, out_dir)
    import grpc
    from sparseplan.v1 import planner_pb2, planner_pb2_grpc, types_pb2
    return grpc, planner_pb2, planner_pb2_grpc, types_pb2


def rss_mb(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return 0.0


def server_threads(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("Threads:"):
                return int(line.split()[1])
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--server", required=True)
    ap.add_argument("--protoc", required=True)
    ap.add_argument("--grpc-python-plugin", required=True)
    ap.add_argument("--proto-dir", required=True)
    ap.add_argument("--duration", type=float, default=1800)
    ap.add_argument("--warmup-fraction", type=float, default=0.25)
    ap.add_argument("--max-growth", type=float, default=0.10)
    ap.add_argument("--out", default="")
    ap.add_argument("--burst-every", type=float, default=60)
    ap.add_argument("--burst-streams", type=int, default=300)
    ap.add_argument("--server-arg", action="append", default=[], help="extra server flag (repeatable)")
    args = ap.parse_args()
    if not (args.duration > 0 and 0 < args.warmup_fraction < 1 and args.max_growth >= 0):
        sys.exit("soak: --duration > 0, --warmup-fraction in (0, 1), --max-growth >= 0")
    if args.duration * args.warmup_fraction < args.burst_every + 5:
        sys.exit("soak: the warm-up (%.0f s) must hold a whole burst (--burst-every %.0f s, then 5 s)" % (
            args.duration * args.warmup_fraction, args.burst_every))

    work = tempfile.mkdtemp(prefix="sparseplan-soak-")
    grpc, planner_pb2, planner_pb2_grpc, types_pb2 = generate_stubs(args, work)
    proc, port = start_server(args.server, work, "server", extra=["--no-calibrate"] + args.server_arg)
    channel = grpc.insecure_channel("127.0.0.1:%d" % port)
    grpc.channel_ready_future(channel).result(timeout=30)
    stub = planner_pb2_grpc.PlannerStub(channel)

    def image(seed, size=64):
        data = bytes(((x * 3 + y * 5 + seed * 11) & 255) for y in range(size) for x in range(size) for _ in range(3))
        return types_pb2.Image(raw=types_pb2.RawImage(data=data, width=size, height=size, channels=3))

    images = [image(s) for s in range(8)]
    goal = types_pb2.Goal(image=images[7], proprio=[0.0, 0.1, 0.2, 0.3])

    def rank_request(seed):
        history = planner_pb2.History()
        history.observations.append(types_pb2.Observation(image=images[seed % 7], proprio=[0.1, 0.0, -0.2, 0.3]))
        candidates = types_pb2.FloatArray(shape=[4, 10, 2], values=[((i * 53 + seed) % 17) / 10.0 - 0.8
                                                                       for i in range(80)])
        return planner_pb2.RankRequest(history=history, goal=goal, candidates=candidates,
                                       settings=types_pb2.PlanningSettings(seed=seed))

    def stream_messages(seed, done, backwards=False):
        open_msg = planner_pb2.OpenSession(goal=goal, settings=types_pb2.PlanningSettings(
            seed=seed, cem=types_pb2.CemSettings(samples=8, topk=2, iterations=1, horizon=2)))
        yield planner_pb2.StreamRequest(open=open_msg)
        obs = types_pb2.Observation(image=images[seed % 7], proprio=[0.1, 0.0, -0.2, 0.3], timestep=5)
        yield planner_pb2.StreamRequest(observation=planner_pb2.StreamObservation(observation=obs))
        if backwards:
            obs = types_pb2.Observation(image=images[1], proprio=[0.1, 0.0, -0.2, 0.3], timestep=4)
            yield planner_pb2.StreamRequest(observation=planner_pb2.StreamObservation(observation=obs))
        done.wait(120)  # held open until the call is cancelled (then `done` releases this thread)

    codes = Counter()
    problems = []
    lock = threading.Lock()
    stop = threading.Event()

    def note(kind, code, expected):
        with lock:
            codes["%s %s" % (kind, code.name)] += 1
            if code not in expected and len(problems) < 20:
                problems.append("%s: %s" % (kind, code.name))

    def churn():
        n = 0
        while not stop.is_set():
            n += 1
            done = threading.Event()
            call = stub.Stream(stream_messages(n, done), timeout=30)
            try:
                next(call)  # opened
                next(call)  # the chunk for the observation
                call.cancel()
                note("stream", grpc.StatusCode.OK, {grpc.StatusCode.OK})
            except grpc.RpcError as e:
                note("stream", e.code(), {grpc.StatusCode.CANCELLED})
            done.set()

    def unary():
        n = 0
        while not stop.is_set():
            n += 1
            try:
                stub.Rank(rank_request(n), timeout=30)
                note("rank", grpc.StatusCode.OK, {grpc.StatusCode.OK})
            except grpc.RpcError as e:
                note("rank", e.code(), set())

    def held_open(seed, done):
        open_msg = planner_pb2.OpenSession(goal=goal, settings=types_pb2.PlanningSettings(seed=seed))
        yield planner_pb2.StreamRequest(open=open_msg)
        done.wait(120)

    busy_until = [0.0]  # samples before this monotonic time are not steady

    def bursts():
        while not stop.wait(args.burst_every):
            busy_until[0] = float("inf")
            done = threading.Event()
            calls = [stub.Stream(held_open(i, done), timeout=60) for i in range(args.burst_streams)]
            for call in calls:
                try:
                    next(call)  # opened
                    note("burst", grpc.StatusCode.OK, {grpc.StatusCode.OK})
                except grpc.RpcError as e:
                    note("burst", e.code(), set())
            for call in calls:
                call.cancel()
            done.set()  # the request iterators' threads end
            busy_until[0] = time.monotonic() + 3.0

    raw_rank = channel.unary_unary("/sparseplan.v1.Planner/Rank")

    def bad():
        n = 0
        invalid, not_found = grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.NOT_FOUND
        while not stop.is_set():
            n += 1
            kind = n % 4
            try:
                if kind == 0:
                    r = rank_request(n)
                    r.goal.image.encoded = b"not a png"
                    stub.Rank(r, timeout=30)
                elif kind == 1:
                    r = rank_request(n)
                    r.model.name = "m" * 10240
                    stub.Rank(r, timeout=30)
                elif kind == 2:
                    raw_rank(b"\xff\xff\xff\xff garbage", timeout=30)
                else:
                    done = threading.Event()
                    try:
                        for _ in stub.Stream(stream_messages(n, done, backwards=True), timeout=30):
                            pass
                    finally:
                        done.set()
                note("bad", grpc.StatusCode.OK, set())
            except grpc.RpcError as e:
                note("bad", e.code(), {invalid, not_found})
            time.sleep(0.01)

    threads = [threading.Thread(target=f, daemon=True) for f in (churn, churn, unary, bad, bursts)]
    start = time.monotonic()
    for t in threads:
        t.start()
    samples = []
    client_threads = 0
    threads_at_warmup = threads_last_steady = 0
    warmup_end = start + args.duration * args.warmup_fraction
    while time.monotonic() - start < args.duration:
        time.sleep(1.0)
        now = time.monotonic()
        steady = now >= busy_until[0]
        samples.append((round(now - start, 1), rss_mb(proc.pid), steady))
        client_threads = threading.active_count()
        if steady and now < warmup_end:
            threads_at_warmup = server_threads(proc.pid)
        if steady:
            threads_last_steady = server_threads(proc.pid)
        if proc.poll() is not None:
            problems.append("the server exited")
            break
    stop.set()
    for t in threads:
        t.join(timeout=40)
    channel.close()
    warmup_s = args.duration * args.warmup_fraction
    third = (args.duration - warmup_s) / 3.0
    after = [rss for (t, rss, steady) in samples if steady and t >= warmup_s]
    early = [rss for (t, rss, steady) in samples if steady and warmup_s <= t < warmup_s + third]
    late = [rss for (t, rss, steady) in samples if steady and t >= args.duration - third]
    peak = max(after) if after else 0.0
    reference = statistics.median(early) if early else None
    level = statistics.median(late) if late else None
    growth = (level / reference - 1.0) if (reference and level) else 0.0
    if reference is None or level is None:
        problems.append("no steady sample in the first or last third after the warm-up "
                        "(lengthen --duration or --burst-every)")
    exit_code = stop_server(proc)
    if exit_code != 0:
        problems.append("server exit status %d" % exit_code)
    result = dict(duration_s=args.duration, warmup_s=args.duration * args.warmup_fraction,
                  rss_start_mb=samples[0][1] if samples else 0.0, rss_first_third_median_mb=reference,
                  rss_last_third_median_mb=level, rss_steady_peak_after_warmup_mb=peak, rss_end_mb=samples[-1][1] if samples else 0.0,
                  rss_peak_mb=max(r for (_, r, _) in samples) if samples else 0.0,
                  growth=round(growth, 4), max_growth=args.max_growth, calls=dict(codes), problems=problems,
                  client_threads_at_end=client_threads, server_threads_at_warmup=threads_at_warmup,
                  server_threads_last_steady=threads_last_steady,
                  samples=samples)
    text = json.dumps(result, indent=1)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    summary = {k: v for k, v in result.items() if k != "samples"}
    print(json.dumps(summary))
    if growth > args.max_growth:
        print("soak: steady RSS grew %.1f%% from the first to the last third after warm-up (limit %.0f%%)" % (
            100 * growth, 100 * args.max_growth))
        return 1
    if problems:
        print("soak: " + "; ".join(problems))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
