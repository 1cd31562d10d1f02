#!/usr/bin/python3
"""Interoperability: Debian's python3-grpcio client against the C++ sparseplan-server.

Stubs are generated at test time from the project's .proto files with the system protoc and
grpc_python_plugin (python3-grpc-tools bundles a protoc too old for proto3 `optional`). Debian has no
grpc_health / grpc_reflection Python modules, so those are generated from /usr/share/grpc-proto too,
copied under grpc_health/ and grpc_reflection/ first: a generated top-level `grpc/` package would
shadow the installed grpc module.

Usage: python_interop_test.py --server BIN --protoc BIN --grpc-python-plugin BIN --proto-dir DIR
                              [--grpc-proto-dir /usr/share/grpc-proto]
Exits 0 when every check passes; prints one line per check.
"""
import argparse
import glob
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

# The one server launcher of the project's Python tests (python/tests/server_process.py).
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python", "tests"))
import server_process  # noqa: E402

ARGS = None
STUBS = None  # dict of generated modules


def generate_stubs(out_dir):
    """Generates the Python modules into out_dir and imports them."""
    extra = os.path.join(out_dir, "protos")
    for src, dst in [("grpc/health/v1/health.proto", "grpc_health/v1/health.proto"),
                     ("grpc/reflection/v1alpha/reflection.proto", "grpc_reflection/v1alpha/reflection.proto")]:
        os.makedirs(os.path.dirname(os.path.join(extra, dst)), exist_ok=True)
        shutil.copy(os.path.join(ARGS.grpc_proto_dir, src), os.path.join(extra, dst))
    gen = os.path.join(out_dir, "gen")
    os.makedirs(gen)
    protos = sorted(glob.glob(os.path.join(ARGS.proto_dir, "sparseplan", "v1", "*.proto")))
    protos += [os.path.join(extra, "grpc_health/v1/health.proto"),
               os.path.join(extra, "grpc_reflection/v1alpha/reflection.proto")]
    subprocess.run([ARGS.protoc, "--proto_path=" + ARGS.proto_dir, "--proto_path=" + extra,
                    "--python_out=" + gen, "--grpc_out=" + gen,
                    "--plugin=protoc-gen-grpc=" + ARGS.grpc_python_plugin] + protos, check=True)
    sys.path.insert(0, gen)
    import grpc  # noqa: F401  (the installed module, not shadowed)
    from sparseplan.v1 import planner_pb2, planner_pb2_grpc, types_pb2, models_pb2, models_pb2_grpc
    from grpc_health.v1 import health_pb2, health_pb2_grpc
    from grpc_reflection.v1alpha import reflection_pb2, reflection_pb2_grpc
    return dict(grpc=grpc, planner_pb2=planner_pb2, planner_pb2_grpc=planner_pb2_grpc, types_pb2=types_pb2,
                models_pb2=models_pb2, models_pb2_grpc=models_pb2_grpc, health_pb2=health_pb2,
                health_pb2_grpc=health_pb2_grpc, reflection_pb2=reflection_pb2,
                reflection_pb2_grpc=reflection_pb2_grpc)


def raw_image(seed, size=64):
    t = STUBS["types_pb2"]
    data = bytes(((x * 4 + y + seed * 13) & 255) for y in range(size) for x in range(size) for _ in range(3))
    return t.Image(raw=t.RawImage(data=data, width=size, height=size, channels=3))


def rank_request(k=5, h=2):
    t, p = STUBS["types_pb2"], STUBS["planner_pb2"]
    history = p.History()
    for i in range(3):
        history.observations.append(t.Observation(image=raw_image(i), proprio=[0.1 * i, 0.0, -0.2, 0.3],
                                                  timestep=5 * i))
    history.executed_actions.shape.extend([10, 2])
    history.executed_actions.values.extend([((i * 37) % 19) / 10.0 - 0.9 for i in range(20)])
    candidates = t.FloatArray(shape=[k, h * 5, 2],
                              values=[((i * 53) % 17) / 10.0 - 0.8 for i in range(k * h * 5 * 2)])
    return p.RankRequest(history=history, goal=t.Goal(image=raw_image(42), proprio=[0.0, 0.1, 0.2, 0.3]),
                         candidates=candidates, settings=t.PlanningSettings(seed=3))


class InteropTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = server_process.ServerProcess(binary=ARGS.server)
        grpc = STUBS["grpc"]
        cls.channel = grpc.insecure_channel("127.0.0.1:%d" % cls.server.port)
        grpc.channel_ready_future(cls.channel).result(timeout=10)

    @classmethod
    def tearDownClass(cls):
        cls.channel.close()
        assert cls.server.stop() == 0

    def test_rank(self):
        stub = STUBS["planner_pb2_grpc"].PlannerStub(self.channel)
        response = stub.Rank(rank_request(k=5, h=2), timeout=30)
        self.assertEqual(len(response.ranked), 5)
        costs = [r.cost for r in response.ranked]
        self.assertEqual(costs, sorted(costs))
        self.assertEqual(sorted(r.index for r in response.ranked), list(range(5)))
        self.assertEqual(response.best.candidate_index, response.ranked[0].index)
        self.assertEqual(list(response.best.actions.shape), [10, 2])
        self.assertEqual(response.best.start_timestep, 10)
        self.assertEqual(response.model_version, "1")
        self.assertEqual(response.imagination.tokens_total, 64)

    def test_rank_bad_input_is_invalid_argument(self):
        grpc = STUBS["grpc"]
        stub = STUBS["planner_pb2_grpc"].PlannerStub(self.channel)
        request = rank_request()
        request.settings.drop_ratio = 1.0  # proto3 optional: needs a protoc that knows it
        with self.assertRaises(grpc.RpcError) as err:
            stub.Rank(request, timeout=30)
        self.assertEqual(err.exception.code(), grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIn("settings.drop_ratio", err.exception.details())

    def test_health_check(self):
        h = STUBS["health_pb2"]
        stub = STUBS["health_pb2_grpc"].HealthStub(self.channel)
        self.assertEqual(stub.Check(h.HealthCheckRequest(service=""), timeout=5).status,
                         h.HealthCheckResponse.SERVING)
        self.assertEqual(stub.Check(h.HealthCheckRequest(service="sparseplan.v1.Planner"), timeout=5).status,
                         h.HealthCheckResponse.SERVING)

    def test_reflection_lists_services(self):
        r = STUBS["reflection_pb2"]
        stub = STUBS["reflection_pb2_grpc"].ServerReflectionStub(self.channel)
        responses = list(stub.ServerReflectionInfo(iter([r.ServerReflectionRequest(list_services="")]), timeout=10))
        names = {s.name for s in responses[0].list_services_response.service}
        self.assertTrue({"sparseplan.v1.Planner", "sparseplan.v1.Models", "grpc.health.v1.Health"} <= names, names)

    def test_models_list(self):
        stub = STUBS["models_pb2_grpc"].ModelsStub(self.channel)
        response = stub.List(STUBS["models_pb2"].ListModelsRequest(), timeout=5)
        self.assertIn("default", [m.name for m in response.models])


def main():
    global ARGS, STUBS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", required=True)
    parser.add_argument("--protoc", required=True)
    parser.add_argument("--grpc-python-plugin", required=True)
    parser.add_argument("--proto-dir", required=True)
    parser.add_argument("--grpc-proto-dir", default="/usr/share/grpc-proto")
    ARGS, rest = parser.parse_known_args()
    work = tempfile.mkdtemp(prefix="sparseplan-pystubs-")
    try:
        STUBS = generate_stubs(work)
        program = unittest.main(argv=[sys.argv[0]] + rest, exit=False, verbosity=2)
        return 0 if program.result.wasSuccessful() else 1
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
