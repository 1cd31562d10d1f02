#!/usr/bin/env python3
"""Pools the parts of one evaluation run in pieces (`sparseplan-eval run --first-episode N --episodes M`)
into one result: the episodes of every cell, the counts, the 95% Wilson intervals and the median time per
MPC step, as `sparseplan-eval run` reports them for a single run.

Usage: merge_results.py [--out DIR] [--mixed-machines] PART [PART ...]
  PART: a run's --out folder (or its results.json). Every part must have the same env, cells and settings
  (all but the episode range, workers and threads) and disjoint episodes. Times are only comparable on one
  machine: parts with different CPU flags are refused, or with --mixed-machines pooled for success only
  (the time columns then read "-").
  --out DIR: also write DIR/results.json and DIR/results.md.
"""
import argparse
import json
import math
import os
import sys

# Settings that may differ between the parts of one evaluation.
PART_KEYS = {"episodes", "first_episode", "workers", "threads", "cpu_flags"}


def wilson(successes, trials, z=1.959963984540054):
    """The 95% Wilson score interval, as bench/eval/wilson.cc."""
    if trials <= 0:
        return {"rate": 0.0, "low": 0.0, "high": 0.0}
    n, p, z2 = float(trials), successes / float(trials), z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return {"rate": p, "low": max(0.0, centre - half), "high": min(1.0, centre + half)}


def quantile(values, q):
    """Linear interpolation between order statistics, as bench/eval/report.cc."""
    if not values:
        return 0.0
    v = sorted(values)
    pos = q * (len(v) - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


def load(path):
    if os.path.isdir(path):
        path = os.path.join(path, "results.json")
    with open(path) as f:
        return path, json.load(f)


def merge(parts, mixed_machines=False):
    """Returns the pooled results dict; raises ValueError naming the part and the mismatch."""
    (first_path, first), rest = parts[0], parts[1:]
    common = {k: v for k, v in first["settings"].items() if k not in PART_KEYS}
    labels = [c["label"] for c in first["cells"]]
    flags = {first["settings"].get("cpu_flags", "")}
    for path, r in rest:
        if r["env"] != first["env"]:
            raise ValueError("%s: env %s, but %s has %s" % (path, r["env"], first_path, first["env"]))
        other = {k: v for k, v in r["settings"].items() if k not in PART_KEYS}
        for k in sorted(set(common) | set(other)):
            if common.get(k) != other.get(k):
                raise ValueError("%s: setting %s is %r, but %s has %r" % (path, k, other.get(k), first_path,
                                                                          common.get(k)))
        if [c["label"] for c in r["cells"]] != labels:
            raise ValueError("%s: cells %s, but %s has %s" % (path, [c["label"] for c in r["cells"]], first_path,
                                                            labels))
        flags.add(r["settings"].get("cpu_flags", ""))
    if len(flags) > 1 and not mixed_machines:
        raise ValueError("the parts ran on machines with different CPU flags (%s); times are not comparable "
                         "(--mixed-machines pools success only)" % " | ".join(sorted(flags)))
    timed = len(flags) == 1
    cells = []
    for i, label in enumerate(labels):
        episodes = []
        for path, r in parts:
            episodes.extend(r["cells"][i]["episode_results"])
        indices = [e["episode"] for e in episodes]
        if len(set(indices)) != len(indices):
            dup = sorted({x for x in indices if indices.count(x) > 1})
            raise ValueError("cell %s: episodes %s appear in more than one part" % (label, dup))
        episodes.sort(key=lambda e: e["episode"])
        steps = [s for e in episodes for s in e["plan_seconds"]]
        cell = {k: v for k, v in first["cells"][i].items() if k != "episode_results"}
        n = len(episodes)
        cell.update({
            "episodes": n,
            "reached": sum(bool(e["reached"]) for e in episodes),
            "final": sum(bool(e["final"]) for e in episodes),
            "stopped": sum(bool(e["stopped"]) for e in episodes),
            "mean_final_distance": sum(e["final_distance"] for e in episodes) / n if n else 0.0,
            "env_steps": sum(e["env_steps"] for e in episodes),
            "underruns": sum(e["underruns"] for e in episodes),
            "stale_rows": sum(e["stale_rows"] for e in episodes),
            "median_step_seconds": quantile(steps, 0.5) if timed else None,
            "mean_step_seconds": (sum(steps) / len(steps) if steps else 0.0) if timed else None,
            "p99_step_seconds": quantile(steps, 0.99) if timed else None,
            "episode_results": episodes,
        })
        cell["reached_rate"] = wilson(cell["reached"], n)
        cell["final_rate"] = wilson(cell["final"], n)
        cells.append(cell)
    settings = dict(first["settings"])
    settings["episodes"] = sum(r["settings"]["episodes"] for _, r in parts)
    settings["first_episode"] = min(r["settings"].get("first_episode", 0) for _, r in parts)
    settings["cpu_flags"] = sorted(flags)[0] if timed else sorted(flags)
    settings["parts"] = [{"path": p, "first_episode": r["settings"].get("first_episode", 0),
                          "episodes": r["settings"]["episodes"], "cpu_flags": r["settings"].get("cpu_flags", "")}
                         for p, r in parts]
    return {"env": first["env"], "settings": settings, "cells": cells}


def markdown(result):
    realtime = result["settings"].get("clock") == "realtime"
    md = ("| model | planner | drop | tokens | reached | 95% CI | final | stopped | s / MPC step (median) | "
          "mean final distance |" + (" underruns |" if realtime else "") + "\n")
    md += "|---|---|---|---|---|---|---|---|---|---|" + ("---|" if realtime else "") + "\n"
    for c in result["cells"]:
        sim_state = c["planner"] == "sim-state"
        drop = "-" if sim_state or c["cls"] else "%.0f%%" % (100 * c["drop_ratio"])
        n, rr, fr = c["episodes"], c["reached_rate"], c["final_rate"]
        step = "-" if c["median_step_seconds"] is None else "%.3f" % c["median_step_seconds"]
        md += "| %s | %s | %s | %s | %d/%d (%.0f%%) | %.0f-%.0f%% | %d/%d (%.0f%%) | %d | %s | %.2f |" % (
            "-" if sim_state else c["model"], c["planner"], drop, "-" if sim_state else c["kept_tokens"],
            c["reached"], n, 100 * rr["rate"], 100 * rr["low"], 100 * rr["high"], c["final"], n,
            100 * fr["rate"], c["stopped"], step, c["mean_final_distance"])
        if realtime:
            md += " %d of %d (%.1f%%) |" % (c["underruns"], c["env_steps"],
                                           100.0 * c["underruns"] / c["env_steps"] if c["env_steps"] else 0.0)
        md += "\n"
    return md


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("parts", nargs="+", help="run --out folders or results.json files")
    ap.add_argument("--out", help="write results.json and results.md here")
    ap.add_argument("--mixed-machines", action="store_true", help="pool success across machines (no times)")
    a = ap.parse_args(argv)
    try:
        result = merge([load(p) for p in a.parts], a.mixed_machines)
    except (OSError, ValueError, KeyError) as e:
        print("merge_results: %s" % e, file=sys.stderr)
        return 2
    table = markdown(result)
    ranges = ", ".join("%d..%d" % (p["first_episode"], p["first_episode"] + p["episodes"] - 1)
                       for p in result["settings"]["parts"])
    print("env %s; %d episodes per cell from parts %s\n%s" % (result["env"], result["settings"]["episodes"], ranges,
                                                             table), end="")
    if a.out:
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "results.json"), "w") as f:
            json.dump(result, f, indent=1)
            f.write("\n")
        with open(os.path.join(a.out, "results.md"), "w") as f:
            f.write("env %s; parts %s\n\n%s" % (result["env"], ranges, table))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
