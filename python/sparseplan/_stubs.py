"""The generated protobuf and gRPC modules (python/build_stubs.py), imported in one place.

They are written at build time, never committed: by `pip install ./python` into the installed package,
and by the CMake target sparseplan_python into build/<preset>/python/lib. Importing the package from
the source folder alone (python/ on sys.path) finds none of them, and says so.
"""
try:
    from sparseplan.v1 import models_pb2, models_pb2_grpc, planner_pb2, planner_pb2_grpc, types_pb2
    from sparseplan._grpc_health.v1 import health_pb2, health_pb2_grpc
except ImportError as e:  # pragma: no cover - only on a broken install
    if getattr(e, "name", "") in ("grpc", "google", "google.protobuf"):
        raise ImportError("sparseplan needs gRPC and protobuf for Python (Debian: apt-get install "
                          "python3-grpcio python3-protobuf): %s" % e) from e
    raise ImportError("sparseplan: the generated protobuf modules are missing (%s). Install the package "
                      "with `pip install ./python` or build the CMake target sparseplan_python and put "
                      "build/<preset>/python/lib on PYTHONPATH; python/sparseplan alone has no stubs." % e) from e

__all__ = ["health_pb2", "health_pb2_grpc", "models_pb2", "models_pb2_grpc", "planner_pb2", "planner_pb2_grpc",
           "types_pb2"]
