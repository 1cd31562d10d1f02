#!/usr/bin/python3
"""Typed errors from the real server: INVALID_ARGUMENT naming the field, a wrong or missing API key, a
planning key on an admin call, an unknown model, overload with a retry hint, an expired deadline and an
unreachable server; and arguments the client refuses before any call.

Usage: errors_test.py --server BIN [--models DIR] [unittest args]   (PYTHONPATH: build tree python/lib)
"""
import os
import socket
import sys
import threading
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fixtures  # noqa: E402
import server_process  # noqa: E402
import sparseplan  # noqa: E402


class KeyedServerTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = server_process.ServerProcess(["--quiet", "--api-key", "plan-key", "--admin-key", "admin-key"])
        cls.client = sparseplan.Client(cls.server.address(), api_key="plan-key")

    @classmethod
    def tearDownClass(cls):
        cls.client.close()
        assert cls.server.stop() == 0

    def rank(self, client=None, candidates=None, frame_count=3, **kwargs):
        frames, actions = fixtures.frames(frame_count)
        return (client or self.client).rank(frames, fixtures.goal(), candidates or fixtures.candidates(3, 2),
                                            executed_actions=actions, **kwargs)

    def test_invalid_argument_names_the_field(self):
        self.assertEqual(len(self.rank().ranked), 3)  # the valid request is served
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            self.rank(settings=sparseplan.Settings(drop_ratio=1.0))
        e = cm.exception
        self.assertEqual((e.field, e.rpc), ("settings.drop_ratio", "Planner.Rank"))
        self.assertIn("outside [0, 1)", e.details)
        self.assertTrue(e.permanent)
        self.assertIsInstance(e, ValueError)
        # Chunks of 4 actions are not a multiple of frameskip 5.
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            self.rank(candidates=[[[0.0, 0.0]] * 4])
        self.assertEqual(cm.exception.field, "candidates.shape[1]")
        self.assertIn("multiple of frameskip 5", cm.exception.details)
        # Four frames: the model takes 1..3.
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            self.rank(frame_count=4)
        self.assertEqual(cm.exception.field, "history.observations")
        # Out of the model's action bounds.
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            self.rank(candidates=[[[1.5, 0.0]] * 10])
        self.assertEqual(cm.exception.field, "candidates")
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            self.client.plan(sparseplan.Frame(fixtures.pattern_image(0), [0.0] * 4), fixtures.goal(),
                             settings={"cem": {"samples": 1}})
        self.assertEqual(cm.exception.field, "settings.cem.samples")

    def test_client_refuses_malformed_arguments_before_calling(self):
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            self.rank(candidates=[[[0.0, 0.0]] * 10, [[0.0, 0.0]] * 5])  # ragged
        self.assertIsNone(cm.exception.rpc)
        self.assertEqual(cm.exception.field, "candidates")
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            self.rank(candidates=[[0.0, 0.0]] * 10)  # 2-d, not (K, T, A)
        self.assertEqual(cm.exception.field, "candidates")

    def test_api_keys(self):
        with sparseplan.Client(self.server.address(), api_key="wrong-key") as wrong:
            with self.assertRaises(sparseplan.Unauthenticated) as cm:
                self.rank(client=wrong)
            self.assertIn("unknown API key", cm.exception.details)
            self.assertTrue(cm.exception.permanent)
            self.assertEqual(wrong.health(), "SERVING")  # probes need no key
        with sparseplan.Client(self.server.address()) as keyless:
            with self.assertRaises(sparseplan.Unauthenticated) as cm:
                keyless.list_models()
            self.assertIn("missing API key", cm.exception.details)
            with keyless.stream(fixtures.goal()) as session:  # Stream sessions too
                with self.assertRaises(sparseplan.Unauthenticated):
                    for _ in session.run(lambda: (fixtures.pattern_image(0), [0.0] * 4), max_steps=5):
                        pass
        with self.assertRaises(sparseplan.PermissionDenied):
            self.client.unload_model("default")
        self.assertEqual(self.client.describe_model().state, "READY")  # still loaded

    def test_unknown_model_is_not_found(self):
        with self.assertRaises(sparseplan.NotFound) as cm:
            self.client.describe_model("nosuch")
        self.assertEqual(cm.exception.field, "model.name")
        with self.assertRaises(sparseplan.NotFound):
            self.rank(model="nosuch")

    def test_expired_deadline(self):
        frames, actions = fixtures.frames(3)
        with self.assertRaises(sparseplan.DeadlineExceeded) as cm:
            self.client.plan(frames, fixtures.goal(), executed_actions=actions, timeout=0.001)
        self.assertFalse(cm.exception.permanent)


class OverloadTest(unittest.TestCase):
    def test_full_queue_is_resource_exhausted_with_retry_after(self):
        # One queued job at most and a long batching window: concurrent calls find the queue full.
        server = server_process.ServerProcess(["--quiet", "--max-queued-jobs", "1", "--max-queue-delay-us", "100000"])
        outcomes = []
        lock = threading.Lock()
        try:
            with sparseplan.Client(server.address(), timeout=60) as client:
                frame = sparseplan.Frame(fixtures.pattern_image(0), [0.0] * 4)

                def call(_):
                    try:
                        client.plan(frame, fixtures.goal(), settings=sparseplan.Settings(
                            cem=sparseplan.Cem(horizon=2, samples=16, topk=3, iterations=3)))
                        outcome = "ok"
                    except sparseplan.SparseplanError as e:
                        outcome = e
                    with lock:
                        outcomes.append(outcome)

                fixtures.run_concurrently(call, 16, 90)
        finally:
            self.assertEqual(server.stop(), 0)
        refused = [o for o in outcomes if o != "ok"]
        self.assertEqual(len(outcomes), 16)
        self.assertTrue(refused, "a queue of 1 never refused any of 16 concurrent calls")
        self.assertIn("ok", outcomes)
        for e in refused:
            self.assertIsInstance(e, sparseplan.ResourceExhausted, repr(e))
            self.assertIn("queue is full", e.details)
            self.assertIsNotNone(e.retry_after, e.trailing_metadata)
            self.assertTrue(0 <= e.retry_after <= 10, e.retry_after)
            self.assertFalse(e.permanent)


class UnreachableTest(unittest.TestCase):
    def test_no_server_is_unavailable(self):
        with socket.socket() as s:  # a port nobody listens on
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        with sparseplan.Client("127.0.0.1:%d" % port, max_attempts=2, timeout=10) as client:
            with self.assertRaises(sparseplan.Unavailable) as cm:
                client.health()
            self.assertFalse(cm.exception.permanent)
            self.assertFalse(client.wait_ready(0.2))


if __name__ == "__main__":
    sys.exit(server_process.main(__doc__.splitlines()[0]))
