#!/usr/bin/python3
"""sparseplan quickstart: Rank, Plan and a short Stream session against a running server.

Run it as a script, or cell by cell (`# %%`) in VS Code, Jupyter (jupytext) or Spyder. It needs a server
with the embedded default model (models/pointmaze: 64x64 RGB frames, 2-d actions in [-1, 1], frameskip 5,
proprio x, y, vx, vy), for example:

    build/release/server/sparseplan-server --listen 127.0.0.1:50051 &
    python3 python/examples/quickstart.py --target 127.0.0.1:50051 [--api-key KEY]

The camera here is a stand-in (a dot on a plain floor, drawn in pure Python); a robot sends its own
frames, as PNG/JPEG bytes or (H, W, 3) uint8 arrays. The numbers it prints are the server's plans for
these frames, not a benchmark.
"""
# %% Connect
import argparse
import os
import time

import sparseplan

parser = argparse.ArgumentParser(description="sparseplan quickstart")
parser.add_argument("--target", default=os.environ.get("SPARSEPLAN_TARGET", "127.0.0.1:50051"))
parser.add_argument("--api-key", default=os.environ.get("SPARSEPLAN_API_KEY", ""))
parser.add_argument("--steps", type=int, default=40, help="actions to execute in the Stream session")
args, _ = parser.parse_known_args()  # known args only: a notebook kernel passes its own

client = sparseplan.Client(args.target, api_key=args.api_key, timeout=60)
print("health:", client.health())
model = client.describe_model("default")
print("model: %s v%s, %dx%d frames, action_dim %d, frameskip %d, %d frames of history" % (
    model.name, model.version, model.image_size, model.image_size, model.action_dim, model.frameskip,
    model.num_hist))


# %% A stand-in camera
def camera(x, y, size=64):
    """(size, size) RGB bytes: a light floor with a dark dot at (x, y) in [0, 1]^2."""
    px, py = int(min(max(x, 0.0), 1.0) * (size - 6)), int(min(max(y, 0.0), 1.0) * (size - 6))
    pixels = bytearray(b"\xd0\xc8\xb4" * (size * size))
    for row in range(py, py + 6):
        for col in range(px, px + 6):
            pixels[(row * size + col) * 3:(row * size + col) * 3 + 3] = b"\x20\x30\xa0"
    return sparseplan.raw_image(bytes(pixels), size, size)


start = sparseplan.Frame(camera(0.2, 0.2), proprio=[0.2, 0.2, 0.0, 0.0])
goal = sparseplan.Goal(camera(0.8, 0.8), proprio=[0.8, 0.8, 0.0, 0.0])

# %% Rank: score candidate chunks (e.g. sampled from a policy) with the world model
# Candidates are (K, H * frameskip, action_dim) raw actions: here 4 straight lines of 2 planned steps.
chunk_length = 2 * model.frameskip
directions = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
candidates = [[[0.5 * dx, 0.5 * dy]] * chunk_length for dx, dy in directions]
ranked = client.rank(start, goal, candidates, settings=sparseplan.Settings(drop_ratio=0.5, seed=1))
for r in ranked.ranked:
    print("rank: candidate %d  direction %s  cost %.4f" % (r.index, directions[r.index], r.cost))
print("rank: best chunk starts at timestep %d, first action %s; %d of %d tokens imagined, %.1f ms on the server" % (
    ranked.best.start_timestep, ranked.best.actions[0], ranked.imagination.tokens_kept,
    ranked.imagination.tokens_total, ranked.timings.total_ms))

# %% Plan: let the server search with CEM (one MPC step)
settings = sparseplan.Settings(cem=sparseplan.Cem(horizon=2, samples=32, topk=4, iterations=3), seed=1)
plan = client.plan(start, goal, settings=settings)
print("plan: %d actions, predicted cost %.4f, best cost per iteration %s, %.1f ms on the server" % (
    len(plan.chunk.actions), plan.chunk.cost, ["%.4f" % c for c in plan.iteration_best_costs],
    plan.timings.total_ms))


# %% Stream: the async-robot loop
# The robot executes from an action queue at 20 Hz and sends an observation whenever the queue falls to
# half a chunk; chunks arrive on a background thread and are merged by timestep, so the loop never waits.
class ToyRobot:
    """A point mass that moves by action * dt each control step."""

    def __init__(self, x, y, dt=0.05):
        self.x, self.y, self.vx, self.vy, self.dt = x, y, 0.0, 0.0, dt

    def sense(self):
        return camera(self.x, self.y), [self.x, self.y, self.vx, self.vy]

    def apply(self, action):
        self.vx, self.vy = action
        self.x = min(max(self.x + self.vx * self.dt, 0.0), 1.0)
        self.y = min(max(self.y + self.vy * self.dt, 0.0), 1.0)


robot = ToyRobot(0.2, 0.2)
began = time.monotonic()
with client.stream(goal, settings=settings, control_period=0.05, threshold=0.5) as session:
    for step in session.run(robot.sense, max_steps=args.steps):
        robot.apply(step.action)  # step.held: the safe action (an underrun)
    report = session.report
print("stream: session %s, %d actions in %.1f s, %d chunks, %d underruns, latency p50 %.0f ms" % (
    report.session_id, report.steps, time.monotonic() - began, report.chunks_received, report.underruns,
    sorted(report.latency_ms)[len(report.latency_ms) // 2] if report.latency_ms else float("nan")))
print("stream: the robot moved from (0.20, 0.20) to (%.2f, %.2f)" % (robot.x, robot.y))

# %% Errors are typed
try:
    client.rank(start, goal, [[[0.0, 0.0]] * 4])  # 4 actions: not a multiple of frameskip
except sparseplan.InvalidArgument as e:
    print("error: %s, field %s (%s)" % (type(e).__name__, e.field, e.details))
client.close()
