"""Action / proprio normalization from --dataset-stats (DINO-WM keeps it in the dataset, not the
checkpoint), with defaults and a warning when absent."""

import json

from export_common import warn


def load_stats(path, action, proprio, args, problems):
    stats = {}
    if path:
        try:
            with open(path, "r", encoding="utf-8") as f:
                stats = json.load(f)
        except (OSError, ValueError) as e:
            problems.append(f"--dataset-stats {path}: {e}")
            stats = {}
    defaulted = []

    def field(group, key, n, default):
        node = stats.get(group) if isinstance(stats.get(group), dict) else {}
        v = node.get(key, stats.get(f"{group}_{key}"))
        if v is None:
            defaulted.append(f"{group}.{key}")
            return [float(default)] * n
        if isinstance(v, (int, float)):
            v = [v] * n
        if not isinstance(v, list) or len(v) != n or not all(isinstance(x, (int, float)) for x in v):
            problems.append(f"--dataset-stats {group}.{key}: expected {n} numbers, got {v!r}")
            return [float(default)] * n
        return [float(x) for x in v]

    lo, hi = args.action_bounds
    if action:
        n = action["dim"]
        action.update(mean=field("action", "mean", n, 0.0), std=field("action", "std", n, 1.0),
                      low=field("action", "low", n, lo), high=field("action", "high", n, hi))
        for i in range(n):
            if not action["std"][i] > 0:
                problems.append(f"--dataset-stats action.std[{i}] = {action['std'][i]}: must be > 0")
            if not action["low"][i] < action["high"][i]:
                problems.append(f"action.low[{i}] = {action['low'][i]} must be < high {action['high'][i]}")
    if proprio:
        n = proprio["dim"]
        proprio.update(mean=field("proprio", "mean", n, 0.0), std=field("proprio", "std", n, 1.0))
        for i in range(n):
            if not proprio["std"][i] > 0:
                problems.append(f"--dataset-stats proprio.std[{i}] = {proprio['std'][i]}: must be > 0")
    if defaulted and action and proprio:
        warn(f"no dataset statistics for {', '.join(defaulted)}: DINO-WM keeps normalization in the dataset, "
             f"not the checkpoint; using mean 0, std 1 and action bounds [{lo}, {hi}] (--action-bounds). "
             f"Pass --dataset-stats with the training dataset's action/proprio mean and std, or planning "
             f"will run on unnormalized values.")
