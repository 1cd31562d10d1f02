#!/usr/bin/env python3
"""Smoke run of sparseplan-eval: 2 episodes of PointMaze under both clocks with a tiny CEM budget, and a
check of the JSON, Markdown and plots it writes. It checks the pipeline, not the success figures.

Usage: eval_smoke_test.py SPARSEPLAN_EVAL MODEL_DIR
"""
import json
import os
import subprocess
import sys
import tempfile


def run(binary, model, clock, out):
    cmd = [binary, "run", "--env", "pointmaze", "--model", model, "--planner", "model,sim-state,sim-latent",
           "--drop-ratios", "0.5", "--episodes", "2", "--clock", clock, "--samples", "16", "--topk", "4",
           "--iterations", "2", "--max-mpc-steps", "2", "--out", out, "--contact-sheets", "1", "--quiet"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=500)
    assert p.returncode == 0, f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}"
    assert "| model | planner |" in p.stdout, p.stdout
    with open(os.path.join(out, "results.json")) as f:
        results = json.load(f)
    assert results["env"] == "pointmaze"
    s = results["settings"]
    assert (s["clock"], s["horizon"], s["samples"], s["topk"], s["iterations"], s["max_mpc_steps"]) == \
        (clock, 5, 16, 4, 2, 2), s
    assert s["cpu_flags"], s
    cells = results["cells"]
    assert sorted(c["planner"] for c in cells) == ["model", "sim-latent", "sim-state"], cells
    for c in cells:
        assert c["episodes"] == 2 and len(c["episode_results"]) == 2, c
        assert 0 <= c["reached"] <= 2 and 0 <= c["final"] <= 2
        lo, hi = c["reached_rate"]["low"], c["reached_rate"]["high"]
        assert 0 <= lo <= c["reached_rate"]["rate"] <= hi <= 1, c["reached_rate"]
        seeds = [(e["reset_seed"], e["goal_seed"]) for e in c["episode_results"]]
        assert len(set(seeds)) == 2, seeds
        for e in c["episode_results"]:
            assert e["mpc_steps"] >= 1 and len(e["plan_seconds"]) == e["mpc_steps"], e
            assert e["final_distance"] >= 0 and e["min_distance"] <= e["initial_distance"] + 1e-9, e
            if clock == "lockstep":
                assert e["env_steps"] == 25 * e["mpc_steps"] and e["underruns"] == 0, e
            else:
                assert e["env_steps"] <= 50, e  # the budget: 2 x 5 x 5 control ticks
        if c["planner"] == "model":
            assert c["kept_tokens"] == 32, c  # 50% of the 64 patch tokens
    # Every cell saw the same start/goal pairs.
    pairs = {tuple((e["reset_seed"], e["goal_seed"]) for e in c["episode_results"]) for c in cells}
    assert len(pairs) == 1, pairs
    for name in ("results.md", "success.png", "time.png"):
        path = os.path.join(out, name)
        assert os.path.getsize(path) > 100, path
    with open(os.path.join(out, "success.png"), "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert any(n.startswith("episode-") and n.endswith(".png") for n in os.listdir(out)), os.listdir(out)
    return results


def main():
    binary, model = sys.argv[1], sys.argv[2]
    with tempfile.TemporaryDirectory() as tmp:
        a = run(binary, model, "lockstep", os.path.join(tmp, "lockstep"))
        run(binary, model, "realtime", os.path.join(tmp, "realtime"))
        # Lockstep is deterministic: the same command gives the same outcomes.
        b = run(binary, model, "lockstep", os.path.join(tmp, "again"))
        key = lambda r: [(c["label"], [(e["final_distance"], e["mpc_steps"]) for e in c["episode_results"]])
                         for c in r["cells"]]
        assert key(a) == key(b), (key(a), key(b))
        # An evaluation in parts (--first-episode) pools to the same outcomes as one run.
        merge = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "bench", "eval",
                             "merge_results.py")
        parts = []
        for first in (0, 1):
            out = os.path.join(tmp, "part%d" % first)
            cmd = [binary, "run", "--env", "pointmaze", "--model", model, "--planner", "model,sim-state,sim-latent",
                   "--drop-ratios", "0.5", "--episodes", "1", "--first-episode", str(first), "--samples", "16",
                   "--topk", "4", "--iterations", "2", "--max-mpc-steps", "2", "--out", out, "--quiet"]
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=500)
            assert p.returncode == 0, p.stderr
            parts.append(out)
        p = subprocess.run([sys.executable, merge, "--out", os.path.join(tmp, "merged")] + parts[::-1],
                           capture_output=True, text=True)
        assert p.returncode == 0 and "| model | planner |" in p.stdout, p.stderr
        with open(os.path.join(tmp, "merged", "results.json")) as f:
            merged = json.load(f)
        assert key(merged) == key(a), (key(merged), key(a))
        for m, c in zip(merged["cells"], a["cells"]):
            assert (m["episodes"], m["reached"], m["final"]) == (c["episodes"], c["reached"], c["final"]), (m, c)
            for k in ("rate", "low", "high"):
                assert abs(m["reached_rate"][k] - c["reached_rate"][k]) < 1e-12, (m["reached_rate"], c["reached_rate"])
        # Parts that are not of one evaluation, or overlap, are refused with the reason.
        p = subprocess.run([sys.executable, merge, parts[0], os.path.join(tmp, "lockstep")], capture_output=True,
                           text=True)
        assert p.returncode == 2 and "appear in more than one part" in p.stderr, p.stderr
        p = subprocess.run([sys.executable, merge, parts[0], os.path.join(tmp, "realtime")], capture_output=True,
                           text=True)
        assert p.returncode == 2 and "setting clock" in p.stderr, p.stderr
    # Bad input: a clear error naming the flag, no crash.
    p = subprocess.run([binary, "run", "--model", model, "--drop-ratios", "1.5"], capture_output=True, text=True)
    assert p.returncode != 0 and "--drop-ratios" in p.stderr, p.stderr
    p = subprocess.run([binary, "run", "--model", model, "--planner", "oracle"], capture_output=True, text=True)
    assert p.returncode != 0 and "--planner" in p.stderr, p.stderr
    print("eval smoke test: ok")


if __name__ == "__main__":
    main()
