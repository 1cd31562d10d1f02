"""pip / setuptools build of the sparseplan Python client.

The protobuf and gRPC modules are generated at build time (build_py) from the .proto files of the source
tree (../proto, or $SPARSEPLAN_PROTO_DIR) with the system protoc and grpc_python_plugin (or
$SPARSEPLAN_PROTOC / $SPARSEPLAN_GRPC_PYTHON_PLUGIN) into the build folder, so they land in the wheel
and are never committed. Runtime dependencies are Debian's python3-grpcio and python3-protobuf; they are
declared but satisfied by the system site packages in a `python3 -m venv --system-site-packages` venv:

    pip install --no-index --no-build-isolation ./python
"""
import os
import sys

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import build_stubs  # noqa: E402  (beside this file)


class BuildPyWithStubs(build_py):
    """build_py, then the generated modules into the same build folder."""

    def run(self):
        super().run()
        if self.dry_run:
            return
        try:
            build_stubs.generate(self.build_lib)
        except build_stubs.StubError as e:
            raise SystemExit("sparseplan: cannot generate the gRPC stubs: %s" % e)


with open(os.path.join(HERE, "README.md")) as readme:
    LONG_DESCRIPTION = readme.read()

setup(
    name="sparseplan",
    version="0.1.0",
    description="Python client for the sparseplan planning server (Rank, Plan, Stream sessions)",
    long_description=LONG_DESCRIPTION,
    long_description_content_type="text/markdown",
    python_requires=">=3.9",
    packages=["sparseplan"],  # + sparseplan.v1 and sparseplan._grpc_health, generated into build_lib
    install_requires=["grpcio>=1.51", "protobuf>=3.21"],
    extras_require={"numpy": ["numpy"]},
    cmdclass={"build_py": BuildPyWithStubs},
    zip_safe=False,
)
