"""Inputs for the embedded default model (models/pointmaze: 64x64 RGB, 2-d actions in [-1, 1], frameskip 5,
4-d proprio, 3 frames of history), in pure Python, and a toy robot whose camera sees a dot move.
"""
import threading

import sparseplan

SIZE, ACTION_DIM, FRAMESKIP, PROPRIO_DIM = 64, 2, 5, 4


def pattern_pixels(seed, size=SIZE):
    """(size, size, 3) RGB bytes: a gradient shifted by the seed (as python_interop_test.py draws)."""
    return bytes(((x * 4 + y + seed * 13) & 255) for y in range(size) for x in range(size) for _ in range(3))


def pattern_image(seed, size=SIZE):
    return sparseplan.raw_image(pattern_pixels(seed, size), size, size)


def frames(count=3):
    """`count` frames 0, 5, 10, ... with proprio, and the (count - 1) * 5 actions between them."""
    out = [sparseplan.Frame(pattern_image(i), proprio=[0.1 * i, 0.0, -0.2, 0.3], timestep=FRAMESKIP * i)
           for i in range(count)]
    actions = [[((i * 37) % 19) / 10.0 - 0.9, ((i * 11) % 7) / 10.0 - 0.3] for i in range((count - 1) * FRAMESKIP)]
    return out, actions


def run_concurrently(call, count, timeout):
    """Runs call(i) for i in 0..count-1 on `count` threads at once and waits up to `timeout` s for each."""
    threads = [threading.Thread(target=call, args=(i,)) for i in range(count)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout)


def goal():
    return sparseplan.Goal(pattern_image(42), proprio=[0.0, 0.1, 0.2, 0.3])


def candidates(k=5, h=2):
    """(k, h * 5, 2) nested lists in [-0.8, 0.8]."""
    values = [((i * 53) % 17) / 10.0 - 0.8 for i in range(k * h * FRAMESKIP * ACTION_DIM)]
    rows = [values[i:i + ACTION_DIM] for i in range(0, len(values), ACTION_DIM)]
    return [rows[c * h * FRAMESKIP:(c + 1) * h * FRAMESKIP] for c in range(k)]


def dot_pixels(x, y, size=SIZE):
    """A light floor with a dark 6x6 dot at (x, y) in [0, 1]^2 (clamped)."""
    px = min(size - 6, max(0, int(x * (size - 6))))
    py = min(size - 6, max(0, int(y * (size - 6))))
    out = bytearray(b"\xd0\xc8\xb4" * (size * size))
    for row in range(py, py + 6):
        for col in range(px, px + 6):
            out[(row * size + col) * 3:(row * size + col) * 3 + 3] = b"\x20\x30\xa0"
    return bytes(out)


class PointRobot:
    """A point mass in [0, 1]^2 that moves by action * dt per step; sense() is its camera and proprio."""

    def __init__(self, x=0.2, y=0.2, dt=0.05):
        self.x, self.y, self.vx, self.vy, self.dt = x, y, 0.0, 0.0, dt
        self.executed = []  # (timestep, action)

    def sense(self):
        return sparseplan.raw_image(dot_pixels(self.x, self.y), SIZE, SIZE), [self.x, self.y, self.vx, self.vy]

    def apply(self, step):
        self.executed.append((step.timestep, list(step.action)))
        self.vx, self.vy = step.action[0], step.action[1]
        self.x = min(1.0, max(0.0, self.x + self.vx * self.dt))
        self.y = min(1.0, max(0.0, self.y + self.vy * self.dt))


def small_cem(**settings):
    """Settings with a CEM small enough for a 2-core machine (horizon 2: chunks of 10 actions)."""
    return sparseplan.Settings(cem=sparseplan.Cem(horizon=2, samples=16, topk=4, iterations=2), seed=7, **settings)
