#!/usr/bin/python3
"""Fault drills against the real sparseplan-server, scripted.

  kill   Robots (sparseplan-robot, PointMaze at 20 Hz, each its own session) stream; the server is killed
         with SIGKILL mid-episode (once every robot has executed --kill-at-step actions) and restarted on the same port a second later (with --failover: two
         servers run, the robots are given both, and the first is killed and not restarted). Every robot
         must reconnect, re-open its session and finish its episode, and its action log must hold each
         timestep exactly once: no action executed twice, none skipped.
  overload  The knee (closed-loop Rank throughput with 8 robots) is measured, then open-loop Rank arrivals at
         twice that rate with a latency budget (the calls' deadline is 10 ms less): admitted calls must finish
         within the budget (p99, an expired call counting as over it: at most 1% of admitted calls may
         expire), the others be refused at once with RESOURCE_EXHAUSTED, and no other code appear.
  neighbours  8 Stream robots (sparseplan-loadgen --mode stream, ranking 8 candidates per observation) run
         alone, then beside a slow consumer (a Stream that sends observations and never reads the answers)
         and a misbehaving client (sparseplan-misbehave: undecodable Rank calls and Streams that open
         nothing, --bad-rate calls per second in all):
         the robots' p99 beside them must stay within 10% of their p99 alone. The robots send back to back
         (saturating the engine); --robot-period-ms P paces each to one observation per P ms (625: the
         default sparseplan-robot at 20 Hz, 25-action chunks, observing when half a chunk is left). Every
         client runs on the server's machine here, so the clients' own CPU counts against the robots too;
         the summary gives the server's and the misbehaving client's CPU seconds during the run beside.
  crowd  --robots sparseplan-robots (default flags) start at once against a fresh server: their first plans
         share the engine, and no robot may give up on a reply (reply timeout, then a reconnect).
  drain  Closed-loop Rank load (sparseplan-loadgen) runs; the server gets SIGTERM mid-run. Every call
         must end OK or UNAVAILABLE (admitted calls answered, new ones refused), never with another code,
         and the server must exit 0.

Prints one JSON summary and exits 1 when a check fails.

Usage: drills.py kill  --server BIN --robot BIN [--robots 4] [--steps 200] [--kill-at-step 40] [--failover]
       drills.py crowd --server BIN --robot BIN [--robots 4] [--steps 200]
       drills.py drain --server BIN --loadgen BIN [--seconds 8] [--term-after-s 3] [--repeat 1]
       drills.py overload --server BIN --loadgen BIN [--seconds 8] [--deadline-ms 250] [--candidates 64]
       drills.py neighbours --server BIN --loadgen BIN [--misbehave BIN] [--protoc BIN]
                 [--grpc-python-plugin BIN] [--proto-dir DIR] [--seconds 10] [--bad-rate 200] [--robot-period-ms 0]
                 [--max-ratio 1.1]
"""
import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

from server_process import start_server, stop_server


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def logged_actions(path):
    """Complete action lines in a robot's action log so far (0 before it exists)."""
    try:
        with open(path) as f:
            return sum(1 for line in f if line.endswith("\n") and not line.startswith("#"))
    except FileNotFoundError:
        return 0


def read_action_log(path):
    """(episode, timestep) -> how many actions were logged for it."""
    counts = {}
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            fields = line.split("\t")
            key = (int(fields[0]), int(fields[1]))
            counts[key] = counts.get(key, 0) + 1
    return counts


def start_robot(args, work, i, targets, prefix, extra=()):
    """sparseplan-robot i (one episode of --steps, seed 100 + i, session prefix PREFIX-i, JSON summary)
    against `targets`; returns (process, summary path, log path)."""
    out = os.path.join(work, "robot-%d.json" % i)
    err = os.path.join(work, "robot-%d.log" % i)
    proc = subprocess.Popen([args.robot, "--target", targets, "--episodes", "1", "--steps", str(args.steps),
                             "--seed", str(100 + i), "--session-prefix", "%s-%d" % (prefix, i), "--json",
                             "--quiet"] + list(extra), stdout=open(out, "wb"), stderr=open(err, "wb"))
    return proc, out, err


def finish_robot(proc, out, timeout):
    """Waits for a robot (killed after `timeout` s: exit -9); returns (exit code, its JSON summary or {})."""
    try:
        code = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        code = -9
    try:
        return code, json.load(open(out)).get("summary", {})
    except ValueError:
        return code, {}


def drill_kill(args, work):
    # The robots and servers run with their defaults: four first plans at once (no queue yet, each asking
    # for 0.7 of the 10 s reply timeout) each come within their budget because the server ends a CEM
    # search early once another iteration would end past it (before that, on a slow 2-core machine every
    # robot gave up on its first chunk and the drill needed 60 s reply timeouts). --stop-cost 0: a robot
    # that arrived would stop observing, so the robots plan to the end and the kill meets them streaming.
    port = free_port()
    server, _ = start_server(args.server, work, "server", port)
    targets = "127.0.0.1:%d" % port
    other = None
    if args.failover:
        other_port = free_port()
        other, _ = start_server(args.server, work, "other", other_port)
        targets += ",127.0.0.1:%d" % other_port
    robots = []
    for i in range(args.robots):
        log = os.path.join(work, "actions-%d.tsv" % i)
        proc, out, err = start_robot(args, work, i, targets, "drill",
                                     ["--action-log", log, "--reconnect-timeout-s", "30", "--stop-cost", "0"])
        robots.append((proc, log, out, err))
    # Mid-episode: once every robot has executed --kill-at-step actions (its first plan can take seconds).
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and any(logged_actions(log) < args.kill_at_step for _, log, _, _ in robots):
        time.sleep(0.05)
    killed_at_steps = [logged_actions(log) for _, log, _, _ in robots]
    server.send_signal(signal.SIGKILL)
    server.wait()
    killed_at = time.monotonic()
    if other is None:
        time.sleep(1.0)
        server, _ = start_server(args.server, work, "server", port)
    else:
        server = other  # no restart: the robots must move to the other server
    restarted_after = time.monotonic() - killed_at
    problems, per_robot, held = [], [], 0
    for i, (proc, log, out, err) in enumerate(robots):
        code, summary = finish_robot(proc, out, args.steps / 20.0 + 90)
        counts = read_action_log(log)
        missing = [t for t in range(args.steps) if (0, t) not in counts]
        twice = sorted(t for (e, t), n in counts.items() if n > 1)
        reconnects = summary.get("reconnects", 0)
        per_robot.append(dict(robot=i, exit=code, actions=sum(counts.values()), missing=len(missing),
                              twice=len(twice), reconnects=reconnects, underruns=summary.get("underruns"),
                              reached=summary.get("reached")))
        held += summary.get("underruns", 0)
        if code != 0:
            problems.append("robot %d exited %d (see %s)" % (i, code, err))
        if missing or twice:
            problems.append("robot %d: %d timesteps missing, %d executed twice" % (i, len(missing), len(twice)))
        if reconnects < 1:
            problems.append("robot %d did not reconnect" % i)
    exit_code = stop_server(server)
    if exit_code != 0:
        problems.append("the surviving server exited %d" % exit_code)
    # Held steps (underruns: the robot holds still while no chunk is queued) are expected while the
    # server is down; they are logged as actions of their own, so the log still has every timestep once.
    return dict(drill="kill", failover=bool(args.failover), robots=per_robot, killed_at_steps=killed_at_steps,
                serving_again_after_s=round(restarted_after, 2),
                held_steps=held, steps=args.robots * args.steps, problems=problems)


def drill_crowd(args, work):
    # N robots start at once against a fresh server, with their defaults: each first observation (no
    # queue yet) asks for its plan within 0.7 of the 10 s reply timeout while the others' first plans
    # share the engine. No robot may give up on a reply (each reconnect is a reply timeout here).
    server, port = start_server(args.server, work, "server")
    robots = [start_robot(args, work, i, "127.0.0.1:%d" % port, "crowd") for i in range(args.robots)]
    problems, per_robot = [], []
    for i, (proc, out, err) in enumerate(robots):
        code, summary = finish_robot(proc, out, args.steps / 20.0 + 120)
        per_robot.append(dict(robot=i, exit=code, reconnects=summary.get("reconnects"),
                              underruns=summary.get("underruns"), reached=summary.get("reached")))
        if code != 0:
            problems.append("robot %d exited %d (see %s)" % (i, code, err))
        if summary.get("reconnects", 1) != 0:
            problems.append("robot %d gave up on a reply %s times (see %s)" % (i, summary.get("reconnects"), err))
    stop_server(server)
    return dict(drill="crowd", robots=per_robot, underruns=sum(r["underruns"] or 0 for r in per_robot),
                steps=args.robots * args.steps, problems=problems)


def drill_drain(args, work):
    """One drain (or, with --repeat N, N drains whose SIGTERMs fall at uniformly spread moments within one
    second after --term-after-s, and a count of the runs with problems)."""
    if args.repeat > 1:
        runs = []
        for i in range(args.repeat):
            sub = os.path.join(work, "run-%03d" % i)
            os.makedirs(sub)
            runs.append(drill_drain_once(args, sub, args.term_after_s + (i + 0.5) / args.repeat))
        failed = [r for r in runs if r["problems"]]
        codes = {}
        for r in runs:
            for c, n in r["codes"].items():
                codes[c] = codes.get(c, 0) + n
        return dict(drill="drain", runs=len(runs), runs_with_problems=len(failed), codes=codes,
                    problems=sorted({p for r in failed for p in r["problems"]}))
    return drill_drain_once(args, work, args.term_after_s)


def drill_drain_once(args, work, term_after_s):
    port = free_port()
    server, _ = start_server(args.server, work, "server", port, ["--drain-grace-s", "10"])
    out = os.path.join(work, "loadgen.json")
    load = subprocess.Popen([args.loadgen, "--target", "127.0.0.1:%d" % port, "--mode", "rank", "--robots", "8",
                             "--candidates", "16", "--duration-s", str(args.seconds), "--warmup-s", "0",
                             "--deadline-ms", "20000", "--json"], stdout=open(out, "wb"),
                            stderr=open(os.path.join(work, "loadgen.log"), "wb"))
    time.sleep(term_after_s)
    t0 = time.monotonic()
    exit_code = stop_server(server)
    drain_s = time.monotonic() - t0
    load.wait(timeout=args.seconds + 60)
    problems = []
    try:
        result = json.load(open(out))
    except ValueError:
        result = {}
        problems.append("the load generator wrote no result")
    codes = result.get("codes", {})
    # gRPC codes: 0 OK, 14 UNAVAILABLE.
    others = {c: n for c, n in codes.items() if c not in ("0", "14")}
    if others:
        problems.append("calls ended with codes other than OK / UNAVAILABLE: %s" % others)
    if codes.get("0", 0) == 0:
        problems.append("no call succeeded before the drain")
    if exit_code != 0:
        problems.append("server exited %d after SIGTERM" % exit_code)
    return dict(drill="drain", codes=codes, server_exit=exit_code, drain_s=round(drain_s, 2), problems=problems)


def drill_overload(args, work):
    port = free_port()
    server, _ = start_server(args.server, work, "server", port)
    common = [args.loadgen, "--target", "127.0.0.1:%d" % port, "--mode", "rank", "--candidates",
              str(args.candidates), "--json"]
    # The knee: what 8 closed-loop robots get through with no deadline pressure.
    knee = json.loads(subprocess.run(common + ["--robots", "8", "--duration-s", str(args.seconds), "--warmup-s", "1"],
                                     capture_output=True, text=True, timeout=args.seconds + 60).stdout)
    capacity = knee["throughput_rps"]
    # The calls' gRPC deadline leaves 10 ms of the budget for the client's own lag (latency is measured
    # from each call's scheduled arrival, so a late send counts against it).
    over = json.loads(subprocess.run(common + ["--deadline-ms", str(args.deadline_ms - 10), "--robots", "128", "--rate",
                                               str(2 * capacity), "--duration-s", str(args.seconds), "--warmup-s", "1"],
                                     capture_output=True, text=True, timeout=args.seconds + 120).stdout)
    stop_server(server)
    codes = over.get("codes", {})
    total = sum(codes.values())
    problems = []
    # gRPC codes: 0 OK, 4 DEADLINE_EXCEEDED, 8 RESOURCE_EXHAUSTED.
    others = {c: n for c, n in codes.items() if c not in ("0", "4", "8")}
    if others:
        problems.append("codes other than OK / RESOURCE_EXHAUSTED / DEADLINE_EXCEEDED: %s" % others)
    # Admitted calls are the OK ones and those that expired (admitted, then late; a call refused for its
    # deadline before any work would also end DEADLINE_EXCEEDED and is counted here too, conservatively).
    # An expired call has no answer: it counts as over the budget, so the admitted calls' p99 is within
    # the budget only when at most 1% of them expired and the OK calls' p99 is within it.
    expired, admitted = codes.get("4", 0), codes.get("0", 0) + codes.get("4", 0)
    if over["ok"] == 0 or expired > 0.01 * admitted or over["latency_ms"]["p99"] > args.deadline_ms:
        problems.append("admitted calls' p99 is over the %d ms budget: %d of %d expired, OK calls' p99 %.1f ms" % (
            args.deadline_ms, expired, admitted, over["latency_ms"]["p99"]))
    return dict(drill="overload", knee_rps=capacity, knee_p99_ms=knee["latency_ms"]["p99"],
                offered_rps=2 * capacity, ok_rps=over["throughput_rps"], ok_p50_ms=over["latency_ms"]["p50"],
                ok_p99_ms=over["latency_ms"]["p99"], admitted=admitted, expired=expired, deadline_ms=args.deadline_ms,
                codes=codes, problems=problems)


def process_cpu_s(pid):
    """User + system CPU seconds process `pid` has used so far (/proc/PID/stat)."""
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def misbehave_binary(args):
    """--misbehave, or sparseplan-misbehave beside --loadgen."""
    return args.misbehave or os.path.join(os.path.dirname(os.path.abspath(args.loadgen)), "sparseplan-misbehave")


def drill_neighbours(args, work):
    import threading
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from soak import generate_stubs
    stub_dir = os.path.join(work, "stubs")
    os.makedirs(stub_dir)
    grpc, planner_pb2, planner_pb2_grpc, types_pb2 = generate_stubs(args, stub_dir)
    port = free_port()
    server, _ = start_server(args.server, work, "server", port)
    robots = [args.loadgen, "--target", "127.0.0.1:%d" % port, "--mode", "stream", "--robots", "8", "--candidates",
              "8", "--duration-s", str(args.seconds), "--warmup-s", "2", "--period-ms", str(args.robot_period_ms),
              "--json"]

    def run_robots():
        return json.loads(subprocess.run(robots, capture_output=True, text=True, timeout=args.seconds + 60).stdout)

    alone = run_robots()
    stop = threading.Event()
    channel = grpc.insecure_channel("127.0.0.1:%d" % port)
    stub = planner_pb2_grpc.PlannerStub(channel)
    image = types_pb2.Image(raw=types_pb2.RawImage(data=bytes(64 * 64 * 3), width=64, height=64, channels=3))
    goal = types_pb2.Goal(image=image, proprio=[0.0, 0.0, 0.0, 0.0])
    candidates = types_pb2.FloatArray(shape=[8, 25, 2], values=[0.1] * 400)

    def slow_messages():
        yield planner_pb2.StreamRequest(open=planner_pb2.OpenSession(goal=goal))
        for t in range(0, 1000000, 5):
            if stop.is_set():
                return
            obs = types_pb2.Observation(image=image, proprio=[0.0, 0.0, 0.0, 0.0], timestep=t)
            yield planner_pb2.StreamRequest(observation=planner_pb2.StreamObservation(observation=obs,
                                                                                    candidates=candidates))
            time.sleep(0.1)  # about one robot's rate

    slow = stub.Stream(slow_messages())  # the answers are never read
    misbehave = None
    if args.bad_rate > 0:  # a C++ client, so that its own CPU takes little from the robots on this machine
        misbehave = subprocess.Popen([misbehave_binary(args), "--target", "127.0.0.1:%d" % port, "--rate",
                                      str(args.bad_rate), "--duration-s", "0"], stdout=subprocess.PIPE, text=True)
    time.sleep(1.0)
    server_cpu0 = process_cpu_s(server.pid)
    beside = run_robots()
    server_cpu = process_cpu_s(server.pid) - server_cpu0
    stop.set()
    slow.cancel()
    bad = dict(calls=0, cpu_s=0.0, codes={})
    if misbehave is not None:
        misbehave.send_signal(signal.SIGTERM)
        bad = json.loads(misbehave.communicate(timeout=30)[0])
    channel.close()
    stop_server(server)
    p99_alone, p99_beside = alone["latency_ms"]["p99"], beside["latency_ms"]["p99"]
    problems = []
    if args.max_ratio > 0 and p99_beside > args.max_ratio * p99_alone:
        problems.append("robots' p99 %.1f ms beside the neighbours is over %g x %.1f ms alone" % (
            p99_beside, args.max_ratio, p99_alone))
    if args.bad_rate > 0 and (bad["calls"] == 0 or set(bad["codes"]) != {"3"}):
        problems.append("malformed calls were not all answered INVALID_ARGUMENT: %s" % bad["codes"])
    if beside["ok"] == 0 or beside["requests"] != beside["ok"]:
        problems.append("robots' calls failed beside the neighbours: %s" % beside.get("codes"))
    return dict(drill="neighbours", p50_alone_ms=alone["latency_ms"]["p50"], p99_alone_ms=p99_alone,
                p50_beside_ms=beside["latency_ms"]["p50"], p99_beside_ms=p99_beside,
                ratio_p99=round(p99_beside / max(p99_alone, 1e-9), 3), bad_calls=bad["calls"],
                bad_codes=bad["codes"], bad_client_cpu_s=round(bad["cpu_s"], 2),
                server_cpu_s_beside=round(server_cpu, 2), bad_rate=args.bad_rate, robot_period_ms=args.robot_period_ms,
                robot_rps_alone=alone["throughput_rps"], robot_rps_beside=beside["throughput_rps"],
                problems=problems)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("drill", choices=["kill", "crowd", "drain", "overload", "neighbours"])
    ap.add_argument("--protoc", default="/usr/bin/protoc")
    ap.add_argument("--grpc-python-plugin", default="/usr/bin/grpc_python_plugin")
    ap.add_argument("--proto-dir", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "proto"))
    ap.add_argument("--server", required=True)
    ap.add_argument("--robot")
    ap.add_argument("--loadgen")
    ap.add_argument("--misbehave", help="neighbours: the misbehaving client (default: sparseplan-misbehave beside --loadgen)")
    ap.add_argument("--robots", type=int, default=4)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--kill-at-step", type=int, default=40,
                    help="kill: SIGKILL once every robot has executed this many actions")
    ap.add_argument("--failover", action="store_true", help="kill: two servers, no restart")
    ap.add_argument("--seconds", type=float, default=8)
    ap.add_argument("--term-after-s", type=float, default=3)
    ap.add_argument("--repeat", type=int, default=1,
                    help="drain: run it N times, SIGTERM spread over one second after --term-after-s")
    ap.add_argument("--deadline-ms", type=int, default=250)
    ap.add_argument("--candidates", type=int, default=64)
    ap.add_argument("--max-ratio", type=float, default=1.1,
                    help="neighbours: largest robots' p99 beside / alone (0: not checked, e.g. on a shared CI machine)")
    ap.add_argument("--bad-rate", type=float, default=200,
                    help="neighbours: malformed calls per second (0: no misbehaving client, the slow consumer only)")
    ap.add_argument("--robot-period-ms", type=float, default=0,
                    help="neighbours: each robot's observation period (0: back to back, saturating the engine; 625: "
                         "the default sparseplan-robot at 20 Hz)")
    args = ap.parse_args()
    work = tempfile.mkdtemp(prefix="sparseplan-drill-")
    if args.drill in ("kill", "crowd"):
        if not args.robot:
            sys.exit("drills %s: --robot is required" % args.drill)
        result = (drill_kill if args.drill == "kill" else drill_crowd)(args, work)
    else:
        if not args.loadgen:
            sys.exit("drills %s: --loadgen is required" % args.drill)
        drills = dict(drain=drill_drain, overload=drill_overload, neighbours=drill_neighbours)
        result = drills[args.drill](args, work)
    result["work"] = work
    print(json.dumps(result))
    return 1 if result["problems"] else 0


if __name__ == "__main__":
    sys.exit(main())
