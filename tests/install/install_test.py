#!/usr/bin/env python3
"""The installed sparseplan, checked from outside the source tree.

consumer: `cmake --install` of the build tree into a temporary prefix; the layout (client library,
headers, generated protos, .proto files, CMake package, pkg-config file, programs, models and sim assets
under share/sparseplan, no trainer); `pkg-config --cflags --libs sparseplan` with PKG_CONFIG_PATH (a
one-file program compiled and linked with exactly those flags, then run); tests/install/consumer
configured and built with find_package(sparseplan CONFIG REQUIRED) against the prefix; the installed
sparseplan-server started from the prefix with its installed default model (its reported source folder
must be the prefix's share/sparseplan/models/pointmaze: the share/ lookup, not the source tree); the
consumer run against it (Models.List and one Rank); every installed program's --version.

deb: `cpack -G DEB` of the build tree; the package's Depends field is non-empty and is what
dpkg-shlibdeps derives (libc6 with a version, and the owning package of every shared library that a
packaged ELF file needs); the package holds the same tree under /usr, without the trainer.
"""
import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FAILURES = []
PROGRAMS = ["sparseplan-server", "sparseplan", "sparseplan-robot", "sparseplan-loadgen", "sparseplan-datagen",
            "sparseplan-viewer", "sparseplan-engine"]


def check(cond, what):
    if not cond:
        FAILURES.append(what)
        print(f"FAIL: {what}", file=sys.stderr)
    return cond


def run(cmd, what, timeout=300, **kw):
    """Runs cmd; on failure records `what` with its output. Returns the CompletedProcess."""
    t0 = time.monotonic()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)
    print(f"[{time.monotonic() - t0:6.1f} s] {what}: exit {r.returncode}", flush=True)
    check(r.returncode == 0, f"{what}: exit {r.returncode}\n$ {' '.join(map(str, cmd))}\n{r.stdout[-3000:]}"
                             f"\n{r.stderr[-3000:]}")
    return r


def wait_port(path, proc, seconds=120):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().strip():
            return int(path.read_text())
        if proc.poll() is not None:
            return None
        time.sleep(0.1)
    return None


def check_layout(prefix, libdir):
    expect = [
        "bin/sparseplan-server", "bin/sparseplan", "bin/sparseplan-robot",
        f"{libdir}/libsparseplan_client.a", f"{libdir}/libsparseplan_proto.a",
        f"{libdir}/libsparseplan_proposer_proto.a", f"{libdir}/libsparseplan_action_queue.a",
        "include/sparseplan/client/planner_client.h", "include/sparseplan/client/action_queue.h",
        "include/sparseplan/client/async_robot.h",
        "include/sparseplan/sparseplan/v1/planner.grpc.pb.h", "include/sparseplan/sparseplan/v1/types.pb.h",
        "include/sparseplan/sparseplan/proposer/v1/proposer.grpc.pb.h",
        "include/sparseplan/grpc/health/v1/health.grpc.pb.h",
        f"{libdir}/cmake/sparseplan/sparseplanConfig.cmake",
        f"{libdir}/cmake/sparseplan/sparseplanConfigVersion.cmake",
        f"{libdir}/cmake/sparseplan/sparseplanTargets.cmake",
        f"{libdir}/pkgconfig/sparseplan.pc",
        "share/sparseplan/proto/sparseplan/v1/planner.proto",
        "share/sparseplan/proto/sparseplan/proposer/v1/proposer.proto",
        "share/sparseplan/models/pointmaze/model.json",
        "share/sparseplan/sim/assets",
    ]
    for rel in expect:
        check((prefix / rel).exists(), f"install: {rel} missing")
    check(not (prefix / "bin/sparseplan-train").exists(), "install: sparseplan-train installed by default")
    check(not (prefix / "include/sparseplan/client/sim_robot.h").exists(), "install: the sim robot's header")


def check_pkg_config(prefix, libdir, work, version):
    env = dict(os.environ, PKG_CONFIG_PATH=str(prefix / libdir / "pkgconfig"))
    r = run(["pkg-config", "--cflags", "--libs", "sparseplan"], "pkg-config --cflags --libs sparseplan", env=env)
    flags = r.stdout.split()
    includes = [Path(f[2:]).resolve() for f in flags if f.startswith("-I")]
    check(prefix.resolve() / "include/sparseplan" in includes, f"pkg-config: no -I<prefix>/include/sparseplan: {flags}")
    check("-lsparseplan_client" in flags and "-lgrpc++" in flags, f"pkg-config: libs {flags}")
    mv = run(["pkg-config", "--modversion", "sparseplan"], "pkg-config --modversion", env=env)
    check(mv.stdout.strip() == version, f"pkg-config version {mv.stdout.strip()!r} != {version!r}")
    # The flags alone build and link a program against the client.
    src = work / "pc_main.cc"
    src.write_text('#include "client/planner_client.h"\n'
                   "int main() {\n  sparseplan::client::PlannerClientOptions o;\n"
                   "  return sparseplan::client::ServiceConfigJson(o).empty() ? 1 : 0;\n}\n")
    exe = work / "pc_main"
    run(["c++", "-std=c++20", str(src), "-o", str(exe), *flags], "compile and link with pkg-config's flags")
    if exe.exists():
        run([str(exe)], "run the pkg-config-built program", timeout=30)


def check_consumer(prefix, work, source, cmake):
    build = work / "consumer-build"
    run([cmake, "-S", str(source / "tests/install/consumer"), "-B", str(build), "-G", "Ninja",
         f"-DCMAKE_PREFIX_PATH={prefix}", "-DCMAKE_BUILD_TYPE=Release"], "configure the consumer")
    cache = (build / "CMakeCache.txt").read_text() if (build / "CMakeCache.txt").exists() else ""
    found = re.search(r"^sparseplan_DIR:PATH=(.*)$", cache, re.M)
    check(found and Path(found.group(1)).resolve().is_relative_to(prefix.resolve()),
          f"consumer found sparseplan outside the prefix: {found.group(1) if found else None}")
    run([cmake, "--build", str(build)], "build the consumer")
    return build / "sparseplan-consumer"


def check_server_and_consumer(prefix, work, consumer):
    port_file = work / "port"
    log_path = work / "server.log"
    # From a folder outside the source tree, with nothing pointing at data: the installed default model.
    cmd = [str(prefix / "bin/sparseplan-server"), "--listen", "127.0.0.1:0", "--port-file", str(port_file),
           "--metrics-listen", "", "--no-calibrate", "--quiet", "--threads", "2"]
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=log, cwd=work)
    try:
        port = wait_port(port_file, proc)
        if not check(port is not None, "installed server did not start:\n" + log_path.read_text()):
            return
        if not consumer.exists():
            return
        r = run([str(consumer), f"127.0.0.1:{port}"], "run the consumer against the installed server", timeout=120)
        print(r.stdout, end="")
        source = re.search(r"^model default v\S+ .* source (\S+)$", r.stdout, re.M)
        expected = (prefix / "share/sparseplan/models/pointmaze").resolve()
        check(source and Path(source.group(1)).resolve() == expected,
              f"default model not loaded from the prefix's share/ ({expected}): {r.stdout}")
        check(re.search(r"^ranked 3 candidates: best [0-2] cost \S+ \(\d+ of \d+ tokens\)$", r.stdout, re.M),
              f"consumer: no ranking in {r.stdout!r}")
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            code = proc.wait(timeout=30)
            check(code == 0, f"installed server exited {code} after SIGTERM:\n" + log_path.read_text())
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            check(False, "installed server did not stop on SIGTERM")


def check_versions(prefix, version):
    for program in PROGRAMS:
        path = prefix / "bin" / program
        if not path.exists():
            continue
        r = run([str(path), "--version"], f"{program} --version", timeout=60)
        check(re.fullmatch(rf"{re.escape(program)} {re.escape(version)} \(git \S+\)\n", r.stdout),
              f"{program} --version printed {r.stdout!r}")


def consumer_main(a, work):
    prefix = work / "prefix"
    build = Path(a.build)
    run([a.cmake, "--install", str(build), "--prefix", str(prefix)], "cmake --install")
    check_layout(prefix, a.libdir)
    check_versions(prefix, a.version)
    check_pkg_config(prefix, a.libdir, work, a.version)
    consumer = check_consumer(prefix, work, Path(a.source), a.cmake)
    check_server_and_consumer(prefix, work, consumer)


def provided_names(package):
    """The virtual package names `package` (installed) provides."""
    out = subprocess.run(["dpkg-query", "-W", "-f=${Provides}", package], capture_output=True, text=True).stdout
    return {p.strip().split(" ")[0] for p in out.split(",") if p.strip()}


def owning_package(lib_path):
    real = os.path.realpath(lib_path)
    for candidate in (real, real.removeprefix("/usr"), lib_path):
        r = subprocess.run(["dpkg", "-S", candidate], capture_output=True, text=True)
        if r.returncode == 0:
            return r.stdout.split(":", 1)[0].strip()
    return None


def resolve_needed(lib, ldconfig):
    m = re.search(rf"^\s*{re.escape(lib)} \(libc6,x86-64[^)]*\) => (\S+)$", ldconfig, re.M)
    return m.group(1) if m else None


def deb_main(a, work):
    out = work / "packages"
    run([a.cpack, "--config", str(Path(a.build) / "CPackConfig.cmake"), "-G", "DEB", "-B", str(out)],
        "cpack -G DEB", timeout=600)
    debs = sorted(out.glob("*.deb"))
    if not check(len(debs) == 1, f"cpack wrote {[d.name for d in debs]}, not one .deb"):
        return
    deb = debs[0]
    print(f"{deb.name}: {deb.stat().st_size / 1e6:.1f} MB")
    fields = {f: run(["dpkg-deb", "-f", str(deb), f], f"dpkg-deb -f {f}").stdout.strip()
              for f in ("Package", "Version", "Depends")}
    print("Depends:", fields["Depends"])
    check(fields["Package"] == "sparseplan", f"Package {fields['Package']!r}")
    check(fields["Version"].startswith(a.version), f"Version {fields['Version']!r}")
    depends = {d.strip().split(" ")[0] for alt in fields["Depends"].split(",") for d in alt.split("|") if d.strip()}
    check(depends, "Depends is empty")
    # dpkg-shlibdeps writes versioned dependencies from the symbols files, libc6 among them.
    check(re.search(r"(^|, )libc6 \(>= [0-9.]+\)", fields["Depends"]), f"no versioned libc6 in {fields['Depends']}")

    root = work / "root"
    run(["dpkg-deb", "-x", str(deb), str(root)], "dpkg-deb -x")
    for rel in ["usr/bin/sparseplan-server", "usr/bin/sparseplan", "usr/lib/cmake/sparseplan/sparseplanConfig.cmake",
                "usr/lib/pkgconfig/sparseplan.pc", "usr/include/sparseplan/client/planner_client.h",
                "usr/share/sparseplan/models/pointmaze/model.json", "usr/share/sparseplan/proto/sparseplan/v1/planner.proto"]:
        check((root / rel).exists(), f"deb: {rel} missing")
    check(not (root / "usr/bin/sparseplan-train").exists(), "deb: holds sparseplan-train (libtorch)")

    # Every shared library a packaged ELF file needs is provided by a package in Depends.
    ldconfig = subprocess.run(["/sbin/ldconfig", "-p"], capture_output=True, text=True).stdout
    needed = set()
    for f in root.rglob("*"):
        if f.is_file() and f.read_bytes()[:4] == b"\x7fELF":
            dyn = subprocess.run(["readelf", "-d", str(f)], capture_output=True, text=True).stdout
            needed.update(re.findall(r"\(NEEDED\)\s+Shared library: \[(\S+)\]", dyn))
    check(needed, "no packaged ELF file needs a shared library")
    for lib in sorted(needed):
        path = resolve_needed(lib, ldconfig)
        pkg = owning_package(path) if path else None
        if check(pkg is not None, f"{lib}: no owning Debian package found ({path})"):
            name = pkg.split(":")[0]
            # A dependency may name a virtual package the owner provides (libspdlog1.10 provides
            # libspdlog1.10-fmt9, which its shlibs file names).
            check(name in depends or provided_names(name) & depends, f"{lib} (package {pkg}) is not in Depends")
    print(f"{len(needed)} shared libraries needed, {len(depends)} packages in Depends")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["consumer", "deb"])
    ap.add_argument("--build", required=True, help="the build tree")
    ap.add_argument("--source", required=True, help="the source tree")
    ap.add_argument("--version", required=True, help="the project version")
    ap.add_argument("--libdir", default="lib", help="CMAKE_INSTALL_LIBDIR")
    ap.add_argument("--cmake", default="cmake")
    ap.add_argument("--cpack", default="cpack")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    a = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix=f"sparseplan-install-{a.mode}-"))
    try:
        (consumer_main if a.mode == "consumer" else deb_main)(a, work)
    finally:
        if a.keep or FAILURES:
            print(f"kept {work}", file=sys.stderr)
        else:
            shutil.rmtree(work, ignore_errors=True)
    if FAILURES:
        print(f"{len(FAILURES)} check(s) failed", file=sys.stderr)
        return 1
    print(f"install_test {a.mode}: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
