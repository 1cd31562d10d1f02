"""What the exporter's modules share: the error that collects every problem, warnings, the checkpoint's
component names, hydra.yaml access with type checks, and tensor-shape helpers."""

import re
import sys

import hydra_config

COMPONENTS = ("encoder", "predictor", "proprio_encoder", "action_encoder", "decoder")


class ExportError(Exception):
    """A problem that stops the export; `problems` lists all of them."""

    def __init__(self, problems):
        self.problems = list(problems)
        super().__init__("; ".join(self.problems))


def warn(msg):
    print(f"warning: {msg}", file=sys.stderr)


class Hydra:
    def __init__(self, cfg, path):
        self.cfg, self.path = cfg, path

    def get(self, *keys):
        """(value, key) of the first present key, or (None, None)."""
        for k in keys:
            v = hydra_config.lookup(self.cfg, k)
            if v is not None:
                return v, k
        return None, None

    def int(self, problems, *keys):
        v, k = self.get(*keys)
        if v is None:
            return None, None
        if isinstance(v, bool) or not (isinstance(v, int) or (isinstance(v, str) and re.match(r"^-?\d+$", v))):
            problems.append(f"hydra.yaml {k}: expected an integer, got {v!r}")
            return None, k
        return int(v), k


def shape_of(sd, name):
    t = sd.get(name)
    return tuple(int(s) for s in t.shape) if t is not None else None


def indices_of(sd, pattern):
    rx = re.compile(pattern)
    return sorted({int(m.group(1)) for k in sd for m in [rx.match(k)] if m})
