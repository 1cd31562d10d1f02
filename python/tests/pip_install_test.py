#!/usr/bin/python3
"""`pip install ./python` works offline: a fresh venv (--system-site-packages, for Debian's grpcio and
protobuf) in a temporary folder, `pip install --no-index --no-build-isolation` of a copy of the source
tree's python/ and proto/ (so the build's leftovers stay out of the checkout), then the installed
package, outside the build tree, imports with its generated stubs and ranks against the real server.

Usage: pip_install_test.py --server BIN --source-dir DIR [--protoc BIN] [--grpc-python-plugin BIN]
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import server_process  # noqa: E402

ARGS = server_process.ARGS

# Runs in the venv: one Rank, the answer as JSON on stdout.
RANK_SCRIPT = r"""
import json, sys
import sparseplan
from sparseplan.v1 import planner_pb2
client = sparseplan.Client(sys.argv[1], timeout=60)
frame = sparseplan.Frame(sparseplan.encode_png(bytes(64 * 64 * 3), 64, 64), [0.0, 0.0, 0.0, 0.0])
goal = sparseplan.Goal(sparseplan.raw_image(bytes([200]) * (64 * 64 * 3), 64, 64), [0.5, 0.5, 0.0, 0.0])
result = client.rank(frame, goal, [[[0.1, 0.1]] * 5, [[-0.1, 0.2]] * 5, [[0.3, -0.3]] * 5])
print(json.dumps({"file": sparseplan.__file__, "stubs": planner_pb2.__file__, "version": sparseplan.__version__,
                  "indices": sorted(r.index for r in result.ranked), "best_rows": len(result.best.actions),
                  "model_version": result.model_version}))
"""


class PipInstallTest(unittest.TestCase):
    def setUp(self):
        self.work = tempfile.mkdtemp(prefix="sparseplan-pip-")

    def tearDown(self):
        shutil.rmtree(self.work, ignore_errors=True)

    def run_checked(self, command, env, timeout):
        result = subprocess.run(command, cwd=self.work, env=env, capture_output=True, text=True, timeout=timeout)
        self.assertEqual(result.returncode, 0, "%s\n%s%s" % (" ".join(command), result.stdout, result.stderr))
        return result.stdout

    def test_offline_pip_install_into_a_fresh_venv(self):
        self.assertTrue(ARGS.source_dir, "--source-dir is required")
        tree = os.path.join(self.work, "src")
        shutil.copytree(os.path.join(ARGS.source_dir, "python"), os.path.join(tree, "python"),
                        ignore=shutil.ignore_patterns("build", "dist", "*.egg-info", "__pycache__"))
        shutil.copytree(os.path.join(ARGS.source_dir, "proto"), os.path.join(tree, "proto"))
        self.assertFalse(os.path.exists(os.path.join(tree, "python", "sparseplan", "v1")),
                         "generated stubs are in the source tree")
        venv = os.path.join(self.work, "venv")
        python = os.path.join(venv, "bin", "python")
        env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "PIP_"))}  # no build tree
        if ARGS.protoc:
            env["SPARSEPLAN_PROTOC"] = ARGS.protoc
        if ARGS.grpc_python_plugin:
            env["SPARSEPLAN_GRPC_PYTHON_PLUGIN"] = ARGS.grpc_python_plugin
        self.run_checked(["/usr/bin/python3", "-m", "venv", "--system-site-packages", venv], env, 60)
        self.run_checked([python, "-m", "pip", "install", "--no-index", "--no-build-isolation", "--no-cache-dir",
                          "--disable-pip-version-check", os.path.join(tree, "python")], env, 120)
        self.assertFalse(os.path.exists(os.path.join(tree, "python", "sparseplan", "v1")),
                         "the build wrote its stubs into the sources")
        listing = self.run_checked([python, "-m", "pip", "show", "-f", "sparseplan"], env, 60)
        self.assertIn("sparseplan/v1/planner_pb2_grpc.py", listing)
        self.assertIn("sparseplan/_grpc_health/v1/health_pb2.py", listing)

        server = server_process.ServerProcess(["--quiet"])
        try:
            out = self.run_checked([python, "-c", RANK_SCRIPT, server.address()], env, 60)
        finally:
            self.assertEqual(server.stop(), 0)
        answer = json.loads(out.strip().splitlines()[-1])
        for key in ("file", "stubs"):
            self.assertTrue(answer[key].startswith(venv + os.sep), answer[key])  # the installed copy
        self.assertEqual(answer["indices"], [0, 1, 2])
        self.assertEqual(answer["best_rows"], 5)
        self.assertEqual(answer["model_version"], "1")


if __name__ == "__main__":
    sys.exit(server_process.main(__doc__.splitlines()[0]))
