#!/usr/bin/env python3
"""deploy/ checked against the real server binary.

Static: every Kubernetes manifest and the compose file parse; every flag the Deployment passes and every
key of deploy/config/server.json is an option of `sparseplan-server --help`; probes and Services name
declared container ports; selectors match the pod labels; the termination grace period covers the
configured drain; the Dockerfile copies only paths that exist and exposes the container ports; it copies
every source folder and cmake/ file the top-level CMakeLists.txt needs for the image's build; its runtime
stage installs the CPack .deb (dependencies from dpkg-shlibdeps) instead of a list made with ldd, and
copies nothing else from the build stage; the entry point is a program the package installs, which
answers --version.
Live: the server starts from deploy/config/server.json plus the Deployment's arguments (TLS certificate,
API key files, made here with openssl; listen addresses moved to loopback), answers /healthz and /readyz,
serves `sparseplan health` over TLS with a planning key, turns /readyz 503 on SIGTERM and exits within
the grace period.
"""
import argparse
import json
import re
import signal
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

import yaml

FAILURES = []


def check(cond, what):
    if not cond:
        FAILURES.append(what)
        print(f"FAIL: {what}", file=sys.stderr)


def http_status(url):
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return r.status
    except urllib.error.HTTPError as e:
        return e.code
    except OSError:
        return None


def wait_file(path, proc, seconds=60):
    for _ in range(int(seconds * 10)):
        if path.exists() and path.read_text().strip():
            return int(path.read_text())
        if proc.poll() is not None:
            return None
        time.sleep(0.1)
    return None


def static_checks(deploy, repo, server_flags):
    docs = {}
    for f in sorted((deploy / "k8s").glob("*.yaml")):
        for d in yaml.safe_load_all(f.read_text()):
            if d:
                docs.setdefault(d["kind"], []).append(d)
    compose = yaml.safe_load((deploy / "compose.yaml").read_text())
    check("server" in compose["services"], "compose: no server service")
    config = json.loads((deploy / "config" / "server.json").read_text())
    for key in config:
        check(f"--{key}" in server_flags, f"server.json: '{key}' is not a sparseplan-server option")

    (dep,) = docs["Deployment"]
    pod = dep["spec"]["template"]
    labels = pod["metadata"]["labels"]
    check(dep["spec"]["selector"]["matchLabels"].items() <= labels.items(), "Deployment selector vs labels")
    (container,) = pod["spec"]["containers"]
    for arg in container.get("args", []):
        flag = arg.split("=", 1)[0]
        check(flag in server_flags, f"Deployment arg {flag} is not a sparseplan-server option")
    ports = {p["name"]: p["containerPort"] for p in container["ports"]}
    threads = [a.split("=", 1)[1] for a in container.get("args", []) if a.startswith("--threads=")]
    check(threads == [str(container["resources"]["requests"]["cpu"])], f"--threads {threads} vs the CPU request")
    for probe in ("startupProbe", "livenessProbe", "readinessProbe"):
        get = container[probe]["httpGet"]
        check(get["port"] in ports, f"{probe}: port {get['port']} is not a container port")
        check(get["path"] in ("/healthz", "/readyz"), f"{probe}: path {get['path']}")
    check(container["readinessProbe"]["httpGet"]["path"] == "/readyz", "readiness must use /readyz")
    # The server answers /healthz before its models load: startup is done once it is ready.
    check(container["startupProbe"]["httpGet"]["path"] == "/readyz", "the startupProbe must wait for /readyz")
    # The "restricted" Pod Security Standard.
    pod_security = pod["spec"].get("securityContext", {})
    check(pod_security.get("runAsNonRoot") is True, "pod: runAsNonRoot")
    check(pod_security.get("seccompProfile", {}).get("type") == "RuntimeDefault", "pod: seccompProfile RuntimeDefault")
    container_security = container.get("securityContext", {})
    check(container_security.get("allowPrivilegeEscalation") is False, "container: allowPrivilegeEscalation")
    check(container_security.get("capabilities", {}).get("drop") == ["ALL"], "container: drop ALL capabilities")
    check(ports["metrics"] == int(config["metrics-listen"].rsplit(":", 1)[1]), "metrics port vs server.json")
    check(ports["grpc"] == int(config["listen"].rsplit(":", 1)[1]), "grpc port vs server.json")
    check(ports["http"] == int(config["http-listen"].rsplit(":", 1)[1]), "http port vs server.json")
    grace = pod["spec"]["terminationGracePeriodSeconds"]
    check(grace > config["drain-delay-s"] + config["drain-grace-s"],
          f"terminationGracePeriodSeconds {grace} <= drain delay + grace")
    mounts = {m["name"]: m for m in container["volumeMounts"]}
    volumes = {v["name"]: v for v in pod["spec"]["volumes"]}
    check(set(mounts) == set(volumes), "volumeMounts vs volumes")
    for svc in docs["Service"]:
        check(svc["spec"]["selector"].items() <= labels.items(), f"Service {svc['metadata']['name']} selector")
        for p in svc["spec"]["ports"]:
            check(p["targetPort"] in ports, f"Service {svc['metadata']['name']}: targetPort {p['targetPort']}")
    check(any(s["spec"].get("clusterIP") == "None" and any(p["targetPort"] == "grpc" for p in s["spec"]["ports"])
              for s in docs["Service"]), "gRPC needs a headless Service")
    (pdb,) = docs["PodDisruptionBudget"]
    check(pdb["spec"]["selector"]["matchLabels"].items() <= labels.items(), "PDB selector")
    (hpa,) = docs["HorizontalPodAutoscaler"]
    check(hpa["spec"]["scaleTargetRef"]["name"] == dep["metadata"]["name"], "HPA target")

    dockerfile = (deploy / "Dockerfile").read_text()
    for src in re.findall(r"^COPY (?!--from)(\S+)", dockerfile, re.M):
        check((repo / src).exists(), f"Dockerfile: COPY {src}: no such path in the repository")
    exposed = {int(p) for line in re.findall(r"^EXPOSE (.+)$", dockerfile, re.M) for p in line.split()}
    check(exposed == set(ports.values()), f"Dockerfile EXPOSE {exposed} vs container ports {set(ports.values())}")
    check("/etc/sparseplan/server.json" in dockerfile and
          mounts["config"]["mountPath"] == "/etc/sparseplan/server.json", "config path: image vs Deployment")
    dockerfile_checks(dockerfile, repo)
    return config, container


def dockerfile_checks(dockerfile, repo):
    """The image's build copies what the build needs, and its runtime stage is the package."""
    copied = {src.rstrip("/") for line in re.findall(r"^COPY (?!--from)(.+)$", dockerfile, re.M)
              for src in line.split()[:-1]}
    top = (repo / "CMakeLists.txt").read_text()
    # Folders the image's configuration (tests, benchmarks, trainer off; no python/) adds, and cmake/ files.
    needed = set(re.findall(r"^\s*add_subdirectory\((\w+)\)", top, re.M)) - {"tests", "bench", "train", "python"}
    needed |= {inc.split("/")[0] for inc in re.findall(r"^include\((cmake/\S+)\)", top, re.M)}
    for path in sorted(needed):
        check(path in copied, f"Dockerfile: the build needs {path}/ but does not COPY it")
    stages = re.split(r"^FROM ", dockerfile, flags=re.M)
    check(len(stages) == 3, f"Dockerfile: {len(stages) - 1} stages, expected build + runtime")
    build, runtime = stages[1], stages[-1]
    check("ldd" not in dockerfile, "Dockerfile: still derives the runtime packages with ldd")
    check(re.search(r"\bcpack -G DEB\b", build), "Dockerfile: the build stage does not run cpack -G DEB")
    from_build = re.findall(r"^COPY --from=build (\S+)", runtime, re.M)
    check(from_build and all(src.endswith(".deb") for src in from_build),
          f"Dockerfile: the runtime stage copies {from_build} from the build stage, not just the .deb")
    installs = re.findall(r"apt-get install [^&]*", runtime)
    check(any(re.search(r"\s/\S+\.deb\b", i) for i in installs),
          "Dockerfile: the runtime stage does not apt-get install the .deb (its Depends)")
    (entry,) = re.findall(r'^ENTRYPOINT \["([^"]+)"', dockerfile, re.M)
    installed = (repo / "cmake" / "SparseplanInstall.cmake").read_text()
    check(re.search(rf"\b{re.escape(entry)}\b", installed), f"Dockerfile: entry point {entry} is not installed")


def live_checks(server, cli, deploy, config, container):
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        subprocess.run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
                        "-nodes", "-days", "2", "-subj", "/CN=localhost", "-addext",
                        "subjectAltName=DNS:localhost,IP:127.0.0.1", "-keyout", str(t / "tls.key"),
                        "-out", str(t / "tls.crt")], check=True, capture_output=True)
        (t / "api-keys").write_text("# planning\nplan-key-1\n")
        (t / "admin-keys").write_text("admin-key-1\n")
        args = [a.replace("/etc/sparseplan/tls/", f"{tmp}/").replace("/etc/sparseplan/keys/", f"{tmp}/")
                for a in container["args"]]
        cmd = [server, "--config", str(deploy / "config" / "server.json"), *args,
               "--listen", "127.0.0.1:0", "--port-file", str(t / "port"),
               "--http-listen", "127.0.0.1:0", "--http-port-file", str(t / "http-port"),
               "--metrics-listen", "127.0.0.1:0", "--metrics-port-file", str(t / "metrics-port"),
               "--drain-delay-s", "1", "--no-calibrate"]
        log = open(t / "server.log", "wb")
        proc = subprocess.Popen(cmd, stdout=log, stderr=log)
        try:
            port = wait_file(t / "port", proc)
            check(port is not None, "server did not start from server.json: " + (t / "server.log").read_text())
            if port is None:
                return
            metrics = int((t / "metrics-port").read_text())
            check(http_status(f"http://127.0.0.1:{metrics}/healthz") == 200, "/healthz not 200")
            check(http_status(f"http://127.0.0.1:{metrics}/readyz") == 200, "/readyz not 200")
            ok = subprocess.run([cli, "--target", f"127.0.0.1:{port}", "--tls-ca", str(t / "tls.crt"),
                                 "--api-key", "plan-key-1", "health"], capture_output=True, text=True)
            check(ok.returncode == 0 and "SERVING" in ok.stdout, f"health over TLS: {ok.stdout} {ok.stderr}")
            plain = subprocess.run([cli, "--target", f"127.0.0.1:{port}", "--deadline-s", "3", "health"],
                                   capture_output=True, text=True)
            check(plain.returncode != 0, "plaintext health check succeeded against the TLS port")
            proc.send_signal(signal.SIGTERM)
            time.sleep(0.3)
            check(http_status(f"http://127.0.0.1:{metrics}/readyz") == 503, "/readyz not 503 while draining")
            grace = 1 + config["drain-grace-s"] + 5
            try:
                code = proc.wait(timeout=grace)
                check(code == 0, f"exit code {code} after SIGTERM")
            except subprocess.TimeoutExpired:
                check(False, f"no exit within {grace} s of SIGTERM")
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--server", required=True)
    ap.add_argument("--cli", required=True)
    ap.add_argument("--repo", required=True)
    a = ap.parse_args()
    repo = Path(a.repo)
    deploy = repo / "deploy"
    help_text = subprocess.run([a.server, "--help"], capture_output=True, text=True, check=True).stdout
    version = subprocess.run([a.server, "--version"], capture_output=True, text=True)
    check(version.returncode == 0 and version.stdout.startswith("sparseplan-server "),
          f"sparseplan-server --version: exit {version.returncode}: {version.stdout!r}")
    server_flags = set(re.findall(r"--[a-z0-9][a-z0-9-]*", help_text))
    config, container = static_checks(deploy, repo, server_flags)
    live_checks(a.server, a.cli, deploy, config, container)
    if FAILURES:
        print(f"{len(FAILURES)} check(s) failed", file=sys.stderr)
        return 1
    print("deploy_test: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
