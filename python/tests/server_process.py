"""The real sparseplan-server as a child process on 127.0.0.1:0 for the project's Python tests (the Python
client's, tests/server/python_interop_test.py, tests/docs/readme_examples_test.py), and the command line the
Python client's test programs share (--server BIN [--models DIR]).

The port comes from --port-file (written last, once every listener is up); start and stop are bounded.
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ARGS = argparse.Namespace(server=None, models=None, source_dir=None, protoc=None, grpc_python_plugin=None)


class ServerProcess:
    """sparseplan-server with `extra_args` on `listen`; address() once started (and http_port with
    `http`: the JSON gateway on 127.0.0.1:0). stop() returns its exit status."""

    def __init__(self, extra_args=(), binary=None, listen="127.0.0.1:0", http=False):
        binary = binary or ARGS.server
        self.dir = tempfile.mkdtemp(prefix="sparseplan-pyclient-")
        port_file = os.path.join(self.dir, "port")
        self.log_path = os.path.join(self.dir, "stderr.log")
        args = [binary, "--listen", listen, "--port-file", port_file, "--no-calibrate", "--threads", "2",
                "--metrics-listen", "127.0.0.1:0"]
        if ARGS.models:
            args += ["--default-model", os.path.join(ARGS.models, "pointmaze")]
        http_port_file = os.path.join(self.dir, "http-port")
        if http:
            args += ["--http-listen", "127.0.0.1:0", "--http-port-file", http_port_file]
        args += list(extra_args)
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=self._log, stdin=subprocess.DEVNULL)
        self.port = 0
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and self.proc.poll() is None:
            if os.path.exists(port_file):
                with open(port_file) as f:
                    text = f.read()
                if text.endswith("\n"):
                    self.port = int(text)
                    break
            time.sleep(0.02)
        if self.port == 0:
            log = self.log()
            self.stop()
            raise RuntimeError("sparseplan-server did not start:\n" + log[-4000:])
        # Written before the gRPC port file: complete once that one is.
        self.http_port = int(open(http_port_file).read()) if http else 0

    def address(self):
        return "127.0.0.1:%d" % self.port

    def log(self):
        with open(self.log_path, errors="replace") as f:
            return f.read()

    def stop(self):
        """SIGTERM (the drain), SIGKILL after 15 s; the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        if not self._log.closed:
            self._log.close()
        shutil.rmtree(self.dir, ignore_errors=True)
        return self.proc.returncode


def main(description):
    """Parses the shared flags into ARGS and runs the calling module's unittest cases (exit 0 if all
    pass). --server is required; --models defaults to the embedded model (none given)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--server", help="the sparseplan-server binary")
    parser.add_argument("--models", help="models folder (its pointmaze/ is served as 'default')")
    parser.add_argument("--source-dir", help="the project's source tree (pip install test)")
    parser.add_argument("--protoc", help="protoc (pip install test)")
    parser.add_argument("--grpc-python-plugin", help="grpc_python_plugin (pip install test)")
    args, rest = parser.parse_known_args()
    vars(ARGS).update(vars(args))
    program = unittest.main(module="__main__", argv=[sys.argv[0]] + rest, exit=False, verbosity=2)
    return 0 if program.result.wasSuccessful() else 1
