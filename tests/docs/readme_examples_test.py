#!/usr/bin/python3
"""The README's "Calling the server" examples, run as written against a real sparseplan-server.

The test starts the server itself (the README's first block, with free ports instead of 50051 and 8080),
takes the commented block that follows the marker line naming this file, and runs its commands in order
from the repository root, with three substitutions only: `build/release/` becomes the build tree under test,
the gateway's 127.0.0.1:8080 its real address, and the CLI gets `--target` with the real gRPC port. Each
command must exit 0 and print what the README promises (SERVING, the default model, a plan).

Usage: readme_examples_test.py --repo DIR --build DIR
"""
import argparse
import json
import os
import subprocess
import sys
import unittest

# The one server launcher of the project's Python tests (python/tests/server_process.py).
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python", "tests"))
import server_process  # noqa: E402

ARGS = None
MARKER = "tests/docs/readme_examples_test.py"


def readme_commands(readme):
    """The commands of the ```sh block after the marker line, continuation lines joined, comments dropped."""
    lines = readme.splitlines()
    start = next(i for i, line in enumerate(lines) if MARKER in line)
    fence = next(i for i in range(start, len(lines)) if lines[i].startswith("```sh"))
    end = next(i for i in range(fence + 1, len(lines)) if lines[i].startswith("```"))
    commands, current = [], ""
    for line in lines[fence + 1:end]:
        if line.lstrip().startswith("#") and not current:
            continue
        current += line.rstrip("\\").strip() + " "
        if not line.endswith("\\"):
            commands.append(current.strip())
            current = ""
    return commands


class ReadmeExamplesTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        with open(os.path.join(ARGS.repo, "README.md")) as f:
            cls.readme = f.read()
        cls.server = server_process.ServerProcess(
            ["--quiet"], binary=os.path.join(ARGS.build, "server", "sparseplan-server"), http=True)

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def run_readme(self, command):
        build = ARGS.build.rstrip("/") + "/"
        command = command.replace("build/release/", build)
        command = command.replace("127.0.0.1:8080", f"127.0.0.1:{self.server.http_port}")
        cli = build + "client/sparseplan "
        command = command.replace(cli, f"{cli}--target 127.0.0.1:{self.server.port} ")
        r = subprocess.run(command, shell=True, cwd=ARGS.repo, capture_output=True, text=True, timeout=120)
        self.assertEqual(r.returncode, 0, f"{command}\nstdout: {r.stdout}\nstderr: {r.stderr}")
        return r.stdout

    def test_server_block_is_the_one_the_test_starts(self):
        # The README starts the server with the gateway on 8080; the test does the same on free ports.
        self.assertIn("build/release/server/sparseplan-server --http-listen 127.0.0.1:8080 &", self.readme)

    def test_every_command_runs_and_answers(self):
        commands = readme_commands(self.readme)
        self.assertEqual(len(commands), 5, commands)
        health, models, plan, curl_models, curl_plan = (self.run_readme(c) for c in commands)
        self.assertEqual(health.strip(), "SERVING")
        self.assertIn("default", models)
        reply = json.loads(plan)
        self.assertIn("chunk", reply, plan)
        rows = reply["chunk"]["actions"]["shape"][0]
        self.assertEqual(int(rows), 25, plan)  # H 5 x frameskip 5, all planned steps
        listed = json.loads(curl_models)
        self.assertIn("default", [m["name"] for m in listed["models"]], curl_models)
        planned = json.loads(curl_plan)
        self.assertIn("chunk", planned, curl_plan)
        self.assertAlmostEqual(planned["imagination"]["dropRatio"], 0.5, places=6)
        self.assertEqual(planned["imagination"]["cemIterations"], 10, curl_plan)


def main():
    global ARGS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repo", required=True)
    parser.add_argument("--build", required=True)
    ARGS, rest = parser.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)


if __name__ == "__main__":
    main()
