#!/usr/bin/python3
"""The Python client without a server: typed errors, arrays, images, settings, frames, the channel's
options, the action queue, and the stream session's loop driven by a scripted transport on a fake clock.

Usage: unit_test.py [--server BIN] [unittest args]   (PYTHONPATH: the build tree's python/lib)
"""
import collections
import json
import os
import struct
import subprocess
import sys
import unittest
import zlib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import grpc  # noqa: E402

import server_process  # noqa: E402
import sparseplan  # noqa: E402
from sparseplan import arrays, channel, errors, frames, images, settings  # noqa: E402
from sparseplan.action_queue import ActionQueue  # noqa: E402
from sparseplan.stream import StreamSession  # noqa: E402
from sparseplan.stream_options import StreamOptions  # noqa: E402
from sparseplan.stream_transport import CHUNK, CLOSED, OPENED, Event  # noqa: E402
from sparseplan.v1 import planner_pb2, types_pb2  # noqa: E402

try:
    import numpy
except ImportError:  # pragma: no cover
    numpy = None


class ErrorsTest(unittest.TestCase):
    def test_field_paths_are_parsed_from_the_message(self):
        self.assertEqual(errors.parse_fields("settings.drop_ratio: 1 outside [0, 1)"), ("settings.drop_ratio",))
        self.assertEqual(errors.parse_fields("history.observations[1].image: missing"),
                         ("history.observations[1].image",))
        self.assertEqual(errors.parse_fields("initial_backoff, max_backoff: need 0 < ..."),
                         ("initial_backoff", "max_backoff"))
        self.assertEqual(errors.parse_fields("unknown API key"), ())
        self.assertEqual(errors.parse_fields("planner queue is full (1 jobs); retry later"), ())

    def test_codes_map_to_classes_with_details_and_retry_hint(self):
        e = errors.make_error(grpc.StatusCode.INVALID_ARGUMENT, "candidates.shape[1]: 4 actions ...", "Planner.Rank")
        self.assertIsInstance(e, sparseplan.InvalidArgument)
        self.assertIsInstance(e, ValueError)
        self.assertTrue(e.permanent)
        self.assertEqual(e.field, "candidates.shape[1]")
        self.assertEqual(str(e), "Planner.Rank: INVALID_ARGUMENT: candidates.shape[1]: 4 actions ...")
        e = errors.make_error(grpc.StatusCode.RESOURCE_EXHAUSTED, "planner overloaded", "Planner.Plan",
                              [("grpc-retry-pushback-ms", "250")])
        self.assertIsInstance(e, sparseplan.ResourceExhausted)
        self.assertFalse(e.permanent)
        self.assertAlmostEqual(e.retry_after, 0.25)
        self.assertIsNone(errors.make_error(grpc.StatusCode.RESOURCE_EXHAUSTED, "x").retry_after)
        for code, cls in [(grpc.StatusCode.UNAVAILABLE, sparseplan.Unavailable),
                          (grpc.StatusCode.DEADLINE_EXCEEDED, sparseplan.DeadlineExceeded),
                          (grpc.StatusCode.UNAUTHENTICATED, sparseplan.Unauthenticated),
                          (grpc.StatusCode.PERMISSION_DENIED, sparseplan.PermissionDenied),
                          (grpc.StatusCode.NOT_FOUND, sparseplan.NotFound),
                          (grpc.StatusCode.FAILED_PRECONDITION, sparseplan.FailedPrecondition)]:
            e = errors.make_error(code, "m")
            self.assertIs(type(e), cls)
            self.assertIsInstance(e, sparseplan.SparseplanError)
            self.assertEqual(e.code, code)


class ArraysTest(unittest.TestCase):
    def test_nested_lists(self):
        a = arrays.float_array([[[1, 2], [3, 4.5]]], "c", ndim=3)
        self.assertEqual(list(a.shape), [1, 2, 2])
        self.assertEqual(list(a.values), [1, 2, 3, 4.5])
        self.assertEqual(arrays.to_nested(a), [[[1, 2], [3, 4.5]]])

    def test_ragged_and_wrong_rank_name_the_field(self):
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            arrays.float_array([[[1, 2]], [[1, 2], [3, 4]]], "candidates")
        self.assertEqual(cm.exception.field, "candidates")
        self.assertIsNone(cm.exception.rpc)
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            arrays.float_array([[1, "x"]], "candidates")
        self.assertEqual(cm.exception.field, "candidates[0][1]")
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            arrays.float_array([[1, 2]], "candidates", ndim=3)
        self.assertIn("expected a 3-d array, got shape (1, 2)", str(cm.exception))

    @unittest.skipIf(numpy is None, "numpy not installed")
    def test_numpy_matches_lists(self):
        data = numpy.arange(24, dtype=numpy.float64).reshape(2, 6, 2) / 10
        a = arrays.float_array(data, "c")
        b = arrays.float_array(data.tolist(), "c")
        self.assertEqual(list(a.shape), [2, 6, 2])
        self.assertEqual(list(a.values), list(b.values))
        numpy.testing.assert_allclose(arrays.to_numpy(a), data, rtol=1e-6)


class ImagesTest(unittest.TestCase):
    def test_png_encoder_writes_a_decodable_png(self):
        pixels = bytes((i * 7) & 255 for i in range(64 * 4 * 3))  # 4 rows x 64 px x RGB
        png = images.encode_png(pixels, 64, 4)
        self.assertTrue(png.startswith(b"\x89PNG\r\n\x1a\n"))
        width, height = struct.unpack(">II", png[16:24])
        self.assertEqual((width, height), (64, 4))
        idat_len = struct.unpack(">I", png[33:37])[0]
        scanlines = zlib.decompress(png[41:41 + idat_len])
        self.assertEqual(b"".join(scanlines[r * 193 + 1:(r + 1) * 193] for r in range(4)), pixels)
        self.assertEqual(images.image_proto(png).encoded, png)

    def test_raw_forms(self):
        nested = [[[1, 2, 3], [4, 5, 6]]]
        img = images.image_proto(nested)
        self.assertEqual((img.raw.width, img.raw.height, img.raw.channels), (2, 1, 3))
        self.assertEqual(img.raw.data, bytes([1, 2, 3, 4, 5, 6]))
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            images.image_proto(b"not an image", "goal.image")
        self.assertEqual(cm.exception.field, "goal.image")
        with self.assertRaises(sparseplan.InvalidArgument):
            images.image_proto([[[1, 2]]])
        if numpy is not None:
            arr = numpy.array(nested, dtype=numpy.uint8)
            self.assertEqual(images.image_proto(arr), img)
            with self.assertRaises(sparseplan.InvalidArgument):
                images.image_proto(numpy.zeros((4, 4)))


class SettingsAndFramesTest(unittest.TestCase):
    def test_settings_forms(self):
        p = settings.settings_proto({"drop_ratio": 0.0, "seed": 3, "cem": {"samples": 8}})
        self.assertTrue(p.HasField("drop_ratio"))  # 0 is sent, not left to the default
        self.assertFalse(p.HasField("latency_budget_ms"))
        self.assertEqual((p.seed, p.cem.samples), (3, 8))
        self.assertFalse(settings.settings_proto(None).HasField("drop_ratio"))
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            settings.settings_proto({"drop": 0.5})
        self.assertEqual(cm.exception.field, "settings")

    def test_history_numbers_unnumbered_frames_by_frameskip(self):
        fs = [sparseplan.Frame(b"\x89PNG\r\n\x1a\nxx", [0, 0, 0, 0]) for _ in range(3)]
        h = frames.history_proto(fs, [[0.0, 0.0]] * 10)
        self.assertEqual([o.timestep for o in h.observations], [0, 5, 10])
        self.assertEqual(list(h.executed_actions.shape), [10, 2])
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            frames.history_proto(fs)
        self.assertEqual(cm.exception.field, "history.executed_actions")
        fs[0].timestep = 0
        with self.assertRaises(sparseplan.InvalidArgument):
            frames.history_proto(fs, [[0.0, 0.0]] * 10)
        one = frames.history_proto(sparseplan.Frame(b"\x89PNG\r\n\x1a\nxx"))
        self.assertEqual(one.observations[0].timestep, 0)


class ChannelTest(unittest.TestCase):
    def test_service_config(self):
        config = json.loads(channel.service_config_json(sparseplan.ChannelOptions()))
        self.assertEqual(config["loadBalancingConfig"], [{"round_robin": {}}])  # the default, as in C++
        policy = config["methodConfig"][0]["retryPolicy"]
        self.assertEqual(policy["retryableStatusCodes"], ["UNAVAILABLE"])
        self.assertEqual(policy["maxAttempts"], 5)
        names = config["methodConfig"][0]["name"]
        self.assertNotIn({"service": "sparseplan.v1.Planner", "method": "Stream"}, names)
        config = json.loads(channel.service_config_json(sparseplan.ChannelOptions(max_attempts=1,
                                                                                  load_balancing="pick_first")))
        self.assertNotIn("retryPolicy", config["methodConfig"][0])
        self.assertEqual(config["loadBalancingConfig"], [{"pick_first": {}}])

    def test_bad_options_name_the_option(self):
        for kwargs, field in [({"max_attempts": 6}, "max_attempts"), ({"timeout": 0}, "timeout"),
                              ({"tls_cert_file": "c.pem"}, "tls_cert_file"),
                              ({"load_balancing": "random"}, "load_balancing")]:
            with self.assertRaises(sparseplan.InvalidArgument) as cm:
                sparseplan.Client("127.0.0.1:1", **kwargs)
            self.assertEqual(cm.exception.field, field)
        with self.assertRaises(sparseplan.NotFound) as cm:
            sparseplan.Client("127.0.0.1:1", tls_ca_file="/nonexistent/ca.pem")
        self.assertEqual(cm.exception.field, "tls_ca_file")
        with self.assertRaises(TypeError):
            sparseplan.Client("127.0.0.1:1", api_kee="x")


class ActionQueueTest(unittest.TestCase):
    def test_merge_by_timestep(self):
        q = ActionQueue(2)
        s = q.merge(0, [[1, 1], [2, 2], [3, 3]])
        self.assertEqual((s.added, s.merged, s.stale), (3, 0, 0))
        self.assertEqual(q.pop_next(), [1, 1])
        s = q.merge(0, [[9, 9], [10, 10], [20, 20], [30, 30]])  # row 0 is stale, 1-2 merge, 3 is new
        self.assertEqual((s.added, s.merged, s.stale), (1, 2, 1))
        self.assertAlmostEqual(q.find(1)[0], 0.3 * 2 + 0.7 * 10)
        self.assertEqual(q.head(1, 10), [q.find(1), q.find(2), q.find(3)])
        self.assertEqual(q.head(1, 2), [q.find(1), q.find(2)])
        self.assertEqual(len(q), 3)
        latest = ActionQueue(1, "latest_only")
        latest.merge(0, [[1]])
        latest.merge(0, [[5]])
        self.assertEqual(latest.pop_next(), [5])
        self.assertIsNone(latest.pop_next())  # an underrun still advances
        self.assertEqual(latest.next_timestep, 2)
        with self.assertRaises(sparseplan.InvalidArgument):
            ActionQueue(2, "median")


class WithoutNumpyTest(unittest.TestCase):
    SCRIPT = r"""
import sys
sys.modules["numpy"] = None  # import numpy now raises ImportError
import sparseplan
from sparseplan import arrays, images
assert not arrays.has_numpy()
a = arrays.float_array([[[0.5, -0.5]] * 10] * 2, "candidates", ndim=3)
assert list(a.shape) == [2, 10, 2] and len(a.values) == 40
assert images.image_proto([[[1, 2, 3]] * 4] * 4).raw.width == 4
chunk = sparseplan.ActionChunk(0, [[1.0, 2.0]], 0.0, -1)
try:
    chunk.array()
    raise SystemExit("array() without numpy")
except ImportError:
    pass
print("ok")
"""

    def test_the_package_works_without_numpy(self):
        result = subprocess.run([sys.executable, "-c", self.SCRIPT], capture_output=True, text=True, timeout=60)
        self.assertEqual((result.returncode, result.stdout.strip()), (0, "ok"), result.stderr)


class FakeTransport:
    """A scripted ChunkTransport: records opens and sends; the test queues the events."""

    def __init__(self, clock):
        self.clock = clock
        self.opens, self.sent, self.events, self.closes = [], [], collections.deque(), 0

    def open(self, open_session):
        self.opens.append(open_session)

    def send(self, observation):
        self.sent.append(observation)

    def poll(self):
        return self.events.popleft() if self.events else None

    def close(self):
        self.closes += 1

    def opened(self, stop_cost=0.0):
        self.events.append(Event(OPENED, self.clock(), opened=planner_pb2.SessionOpened(
            session_id="s-1", num_hist=3, frameskip=5, action_dim=2, proprio_dim=4, stop_cost=stop_cost)))

    def chunk(self, observation_timestep, rows, observed_cost=None):
        reply = planner_pb2.ActionChunkReply(observation_timestep=observation_timestep)
        reply.chunk.start_timestep = observation_timestep
        reply.chunk.actions.CopyFrom(types_pb2.FloatArray(shape=[len(rows), 2], values=[v for r in rows for v in r]))
        if observed_cost is not None:
            reply.observed_cost = observed_cost
        self.events.append(Event(CHUNK, self.clock(), chunk=reply))

    def closed(self, code, message):
        self.events.append(Event(CLOSED, self.clock(), error=errors.make_error(code, message, "Planner.Stream")))


class StreamLoopTest(unittest.TestCase):
    IMAGE = sparseplan.raw_image(bytes(64 * 64 * 3), 64, 64)

    def setUp(self):
        self.now = 0.0
        self.transport = FakeTransport(lambda: self.now)

    def session(self, **options):
        open_session = planner_pb2.OpenSession(session_id="mine")
        defaults = dict(control_period=0.05, reply_timeout=1.0)
        defaults.update(options)
        return StreamSession(self.transport, open_session, StreamOptions(**defaults), clock=lambda: self.now)

    def step(self, session):
        result = session.step(self.IMAGE, [0.0, 0.0, 0.0, 0.0])
        self.now += 0.05
        return result

    def test_must_go_threshold_merge_and_underrun(self):
        s = self.session(threshold=0.5)
        self.assertEqual(len(self.transport.opens), 1)
        self.assertIsNone(self.step(s))  # not opened yet: nothing sent, nothing to execute
        self.assertEqual(self.transport.sent, [])
        self.transport.opened()
        self.assertIsNone(self.step(s))  # opened: the must-go observation at t=0
        self.assertEqual(len(self.transport.sent), 1)
        first = self.transport.sent[0]
        self.assertEqual(first.observation.timestep, 0)
        self.assertAlmostEqual(first.latency_budget_ms, 1000.0 * 0.7)  # no queue yet: reply timeout x 0.7
        self.assertFalse(first.HasField("executed_actions"))
        self.assertIsNone(self.step(s))  # waiting: t stays 0, no second observation
        self.assertEqual((s.timestep, len(self.transport.sent)), (0, 1))
        self.transport.chunk(0, [[0.1 * i, 0.0] for i in range(10)])
        steps = [self.step(s) for _ in range(5)]  # executes t=0..4; queue 10 -> 5
        self.assertEqual([st.timestep for st in steps], [0, 1, 2, 3, 4])
        self.assertAlmostEqual(steps[3].action[0], 0.3)
        self.assertTrue(all(st.chunk_observation == 0 and not st.held for st in steps))
        self.assertEqual(len(self.transport.sent), 1)  # queue 6..10 > 0.5 x 10 until t=5
        st = self.step(s)  # t=5: queue 5 <= 5: observe
        self.assertEqual(len(self.transport.sent), 2)
        second = self.transport.sent[1]
        self.assertEqual(second.observation.timestep, 5)
        self.assertEqual(list(second.executed_actions.shape), [5, 2])  # t=0..4
        self.assertAlmostEqual(second.executed_actions.values[8], 0.4)
        self.assertAlmostEqual(second.latency_budget_ms, 5 * 50 * 0.7)
        self.assertEqual(list(second.queued_actions.shape), [4, 2])  # ceil(175 ms / 50 ms) = 4 rows
        self.assertAlmostEqual(second.queued_actions.values[0], 0.5)
        self.assertEqual(st.timestep, 5)
        self.transport.chunk(5, [[-1.0, 0.0]] * 10)  # row 0 (t=5) is stale; 6..9 merge; 10..14 new
        self.step(s)
        r = s.report
        self.assertEqual((r.actions_stale, r.actions_merged, r.actions_added), (1, 4, 15))
        self.assertEqual(r.chunks_received, 2)
        self.assertEqual(len(r.latency_ms), 2)
        for _ in range(20):
            last = self.step(s)
        self.assertTrue(last.held)  # the queue ran dry (its next observation is unanswered)
        self.assertEqual(last.action, [0.0, 0.0])
        self.assertGreater(s.report.underruns, 0)
        s.close()
        self.assertEqual(self.transport.closes, 1)

    def test_transient_break_reopens_with_history(self):
        s = self.session(threshold=0.2)
        self.transport.opened()
        self.step(s)
        self.transport.chunk(0, [[0.5, 0.5]] * 20)
        for _ in range(12):
            self.step(s)  # t=0..11 executed
        self.transport.closed(grpc.StatusCode.UNAVAILABLE, "server is draining")
        self.step(s)  # broken: executes from the queue, reconnects after the backoff
        self.assertEqual(len(self.transport.opens), 1)
        self.now += 0.2
        self.step(s)
        self.assertEqual(len(self.transport.opens), 2)
        reopen = self.transport.opens[1]
        self.assertEqual(reopen.session_id, "mine")
        stamps = [o.timestep for o in reopen.history.observations]
        self.assertEqual(stamps, [3, 8, 13])  # num_hist frames, frameskip apart, ending at the latest
        self.assertEqual(list(reopen.history.executed_actions.shape), [10, 2])
        self.assertEqual(s.report.reconnect_attempts, 1)
        self.transport.opened()
        sent_before = len(self.transport.sent)
        for _ in range(6):
            self.step(s)
        self.assertEqual(s.report.reconnects, 1)
        self.assertGreater(len(self.transport.sent), sent_before)
        after = self.transport.sent[-1]
        self.assertEqual(after.observation.timestep, 16)  # after the resent history, at the threshold
        self.assertEqual(list(after.executed_actions.shape), [3, 2])  # t=13..15, since the history's end

    def test_permanent_error_ends_the_session(self):
        s = self.session()
        self.transport.closed(grpc.StatusCode.INVALID_ARGUMENT, "settings.drop_ratio: 1 outside [0, 1)")
        with self.assertRaises(sparseplan.InvalidArgument) as cm:
            self.step(s)
        self.assertEqual(cm.exception.field, "settings.drop_ratio")
        with self.assertRaises(sparseplan.InvalidArgument):
            self.step(s)  # and again
        self.assertEqual(self.transport.closes, 1)

    def test_no_chunk_for_reconnect_timeout_is_deadline_exceeded(self):
        s = self.session(reply_timeout=0.2, reconnect_timeout=1.0)
        with self.assertRaises(sparseplan.DeadlineExceeded):
            for _ in range(100):
                self.step(s)
        self.assertGreater(s.report.reply_timeouts, 0)
        self.assertGreater(len(self.transport.opens), 1)

    def test_arrival_holds_and_stops_observing(self):
        s = self.session(stop_cost=None)
        self.transport.opened(stop_cost=0.5)
        self.step(s)
        self.transport.chunk(0, [[0.2, 0.2]] * 10, observed_cost=0.1)
        st = self.step(s)
        self.assertTrue(st.arrived and st.held)
        self.assertEqual(st.action, [0.0, 0.0])
        self.assertEqual(s.report.arrived_step, 0)
        self.assertEqual(s.report.stop_cost, 0.5)
        for _ in range(15):
            self.step(s)
        self.assertEqual(len(self.transport.sent), 1)
        self.assertEqual(s.report.underruns, 0)

    def test_bad_frame_leaves_the_session_usable(self):
        s = self.session()
        with self.assertRaises(sparseplan.InvalidArgument):
            s.step(b"garbage", [0.0] * 4)
        self.transport.opened()
        self.assertIsNone(self.step(s))
        self.assertEqual(len(self.transport.sent), 1)

    def test_run_paces_and_yields_only_executed_steps(self):
        s = self.session()
        self.transport.opened()
        sleeps = []

        def sense():
            if len(sleeps) == 2:
                self.transport.chunk(0, [[0.1, 0.1]] * 10)
            return self.IMAGE, [0.0] * 4

        def sleep(seconds):
            sleeps.append(seconds)
            self.now += seconds

        steps = list(s.run(sense, max_steps=4, sleep=sleep))
        self.assertEqual([st.timestep for st in steps], [0, 1, 2, 3])
        self.assertTrue(all(abs(x - 0.05) < 1e-9 for x in sleeps))
        self.assertEqual(s.report.steps, 4)


if __name__ == "__main__":
    sys.exit(server_process.main(__doc__.splitlines()[0]))
