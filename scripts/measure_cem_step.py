#!/usr/bin/env python3
"""Times one MPC-CEM step (100 samples, top 10, 10 iterations, horizon 5) of a bundle with
`sparseplan-engine demo`, REPEATS times, and writes the run with the median time as JSON (the demo's own
--json output). Used by scripts/make_default_models.sh for the model cards; run it on a quiet machine.

Usage: measure_cem_step.py ENGINE BUNDLE DROP_RATIO OUT.json [REPEATS=3]"""
import json
import subprocess
import sys


def main():
    if len(sys.argv) < 5 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        return 0 if len(sys.argv) > 1 and sys.argv[1] in ("-h", "--help") else 2
    engine, bundle, drop, out = sys.argv[1:5]
    repeats = int(sys.argv[5]) if len(sys.argv) > 5 else 3
    runs = []
    for _ in range(repeats):
        text = subprocess.run([engine, "demo", "--bundle", bundle, "--drop-ratio", drop, "--json"],
                              check=True, capture_output=True, text=True).stdout
        runs.append(json.loads(text))
    runs.sort(key=lambda r: r["mpc_step"]["seconds"])
    median = runs[len(runs) // 2]
    median["mpc_step"]["all_seconds"] = [r["mpc_step"]["seconds"] for r in runs]
    with open(out, "w") as f:
        json.dump(median, f, indent=2)
    print(f"{bundle} drop {drop}: MPC-CEM step median {median['mpc_step']['seconds']:.3f} s of "
          f"{[round(s, 3) for s in median['mpc_step']['all_seconds']]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
