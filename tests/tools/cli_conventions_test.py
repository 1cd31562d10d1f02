#!/usr/bin/env python3
"""Every sparseplan program follows the command-line conventions of cli/command_line.h.

For each program given: `--version` prints exactly "<program> <version> (git <describe>)" on stdout and
exits 0; `--help` exits 0 and lists
--version; an unknown flag exits 2 with a usage message on stderr (pointing to --help) and nothing on
stdout.
"""
import argparse
import re
import subprocess
import sys
from pathlib import Path

FAILURES = []


def check(cond, what):
    if not cond:
        FAILURES.append(what)
        print(f"FAIL: {what}", file=sys.stderr)


def run(path, *args):
    return subprocess.run([path, *args], capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--version", required=True, help="the project version")
    ap.add_argument("programs", nargs="+")
    a = ap.parse_args()
    describes = {}
    for path in a.programs:
        name = Path(path).name
        failures_before = len(FAILURES)
        r = run(path, "--version")
        check(r.returncode == 0, f"{name} --version: exit {r.returncode}: {r.stderr}")
        m = re.fullmatch(rf"{re.escape(name)} {re.escape(a.version)} \(git (\S+)\)\n", r.stdout)
        check(m, f"{name} --version printed {r.stdout!r}")
        if m:
            describes[name] = m.group(1)
        r = run(path, "--help")
        check(r.returncode == 0 and "--version" in r.stdout, f"{name} --help: exit {r.returncode}, no --version")
        r = run(path, "--no-such-flag")
        check(r.returncode == 2, f"{name} --no-such-flag: exit {r.returncode} (usage errors exit 2)")
        # CLI11 reports a missing subcommand before extra arguments, so the message may name either.
        check("--help" in r.stderr, f"{name} --no-such-flag: no usage message on stderr: {r.stderr!r}")
        check(r.stdout == "", f"{name} --no-such-flag: wrote to stdout: {r.stdout!r}")
        print(f"{name}: {'ok' if len(FAILURES) == failures_before else 'FAILED'}")
    # Not compared with each other: a partial build relinks only the programs it builds.
    print("git descriptions:", sorted(set(describes.values())))
    if FAILURES:
        print(f"{len(FAILURES)} check(s) failed", file=sys.stderr)
        return 1
    print(f"cli_conventions_test: {len(a.programs)} programs follow the conventions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
