#!/usr/bin/python3
"""examples/quickstart.py end to end: run as a script against the real server, every cell's output line.

Usage: quickstart_test.py --server BIN [--models DIR] [unittest args]   (PYTHONPATH: build tree python/lib)
"""
import os
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import server_process  # noqa: E402

QUICKSTART = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples", "quickstart.py")


class QuickstartTest(unittest.TestCase):
    def test_quickstart_runs_every_cell(self):
        server = server_process.ServerProcess(["--quiet", "--api-key", "demo-key"])
        try:
            result = subprocess.run([sys.executable, QUICKSTART, "--target", server.address(), "--api-key",
                                     "demo-key", "--steps", "30"], capture_output=True, text=True, timeout=90)
        finally:
            self.assertEqual(server.stop(), 0)
        self.assertEqual(result.returncode, 0, result.stdout + result.stderr)
        lines = result.stdout.splitlines()
        self.assertEqual(lines[0], "health: SERVING")
        self.assertEqual(sum(line.startswith("rank: candidate") for line in lines), 4, result.stdout)
        self.assertTrue(any(line.startswith("plan: 10 actions") for line in lines), result.stdout)
        self.assertTrue(any(line.startswith("stream: session ") and " 30 actions " in line for line in lines),
                        result.stdout)
        self.assertTrue(any(line.startswith("error: InvalidArgument, field candidates.shape[1]") for line in lines),
                        result.stdout)


if __name__ == "__main__":
    sys.exit(server_process.main(__doc__.splitlines()[0]))
