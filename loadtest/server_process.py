"""sparseplan-server as a child process of the loadtest scripts (soak.py, drills.py): started on loopback
with a bounded wait for its port file, stopped with SIGTERM (then SIGKILL) and its exit status."""
import os
import signal
import subprocess
import sys
import time


def start_server(binary, work, name, port=0, extra=()):
    """Starts `binary` on 127.0.0.1:`port` (0: any free port), 2 compute threads, quiet, no metrics
    port, with `extra` flags; its output goes to WORK/NAME.log. Returns (process, bound port); exits the
    script when the server does not come up within 60 s."""
    port_file = os.path.join(work, name + ".port")
    if os.path.exists(port_file):
        os.remove(port_file)
    log = open(os.path.join(work, name + ".log"), "ab")
    proc = subprocess.Popen([binary, "--listen", "127.0.0.1:%d" % port, "--port-file", port_file,
                             "--metrics-listen", "", "--threads", "2", "--quiet"] + list(extra),
                            stdout=log, stderr=log, stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if os.path.exists(port_file) and open(port_file).read().endswith("\n"):
            return proc, int(open(port_file).read())
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.kill()
    sys.exit("%s: the server did not start (see %s)" % (os.path.basename(sys.argv[0]), log.name))


def stop_server(proc, timeout=60):
    """SIGTERM, then SIGKILL after `timeout` seconds; the exit status (-9 when it had to be killed)."""
    proc.send_signal(signal.SIGTERM)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return -9
