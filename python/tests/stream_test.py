#!/usr/bin/python3
"""The Python client's Stream session against the real server: the run() iterator over a short episode
(several chunks, every timestep executed once), step() returning at once while the server plans, a
refused open raised as a typed error, resumption after the server is killed and restarted, and
round_robin over two replicas (calls spread; a session on a killed replica fails over to the other).

Usage: stream_test.py --server BIN [--models DIR] [unittest args]   (PYTHONPATH: build tree python/lib)
"""
import os
import sys
import threading
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fixtures  # noqa: E402
import server_process  # noqa: E402
import sparseplan  # noqa: E402

GOAL = sparseplan.Goal(sparseplan.raw_image(fixtures.dot_pixels(0.8, 0.8), 64, 64), [0.8, 0.8, 0.0, 0.0])


class StreamTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = server_process.ServerProcess(["--quiet"])
        cls.client = sparseplan.Client(cls.server.address())

    @classmethod
    def tearDownClass(cls):
        cls.client.close()
        assert cls.server.stop() == 0

    def test_run_iterator_over_a_short_episode(self):
        robot = fixtures.PointRobot()
        with self.client.stream(GOAL, settings=fixtures.small_cem(), session_id="py-episode",
                                control_period=0.05, threshold=0.5) as session:
            for step in session.run(robot.sense, max_steps=60):
                self.assertEqual(step.timestep, session.timestep - 1)
                robot.apply(step)
            report, info = session.report, session.info
        self.assertEqual([t for t, _ in robot.executed], list(range(60)))  # each timestep once, in order
        for _, action in robot.executed:
            self.assertEqual(len(action), 2)
            self.assertTrue(all(-1.0 <= v <= 1.0 for v in action), action)
        self.assertEqual((info.session_id, info.frameskip, info.action_dim, info.num_hist), ("py-episode", 5, 2, 3))
        self.assertEqual(report.steps, 60)
        self.assertGreaterEqual(report.chunks_received, 3, report)
        self.assertEqual(report.must_go_sent >= 1, True)
        self.assertLessEqual(report.observations_sent - report.chunks_received, 1, report)  # one outstanding
        self.assertEqual(len(report.latency_ms), report.chunks_received)
        self.assertTrue(all(ms > 0 for ms in report.latency_ms))
        self.assertGreater(report.queued_actions_sent, 0)  # real-time chunking
        self.assertGreater(report.actions_merged, 0)       # overlapping chunks were merged
        self.assertEqual((report.reconnects, report.reply_timeouts), (0, 0))
        self.assertLess(report.underruns, 30, report)
        self.assertEqual(len(report.observed_costs), report.chunks_received)
        self.assertTrue(all(c >= 0 for c in report.observed_costs))

    def test_step_returns_at_once_while_the_server_plans(self):
        # A first plan of about a second (300 samples x horizon 5 x 3 iterations, all tokens, no budget).
        settings = sparseplan.Settings(drop_ratio=0.0, cem=sparseplan.Cem(horizon=5, samples=300, topk=10,
                                                                          iterations=3))
        robot = fixtures.PointRobot()
        durations, waiting = [], 0
        with self.client.stream(GOAL, settings=settings, latency_budget_fraction=0) as session:
            start = time.monotonic()
            while not session.started and time.monotonic() - start < 60:
                t0 = time.monotonic()
                step = session.step(*robot.sense())
                durations.append(time.monotonic() - t0)
                if step is None:
                    waiting += 1
                time.sleep(0.01)
            self.assertTrue(session.started)
            elapsed = time.monotonic() - start
        self.assertGreater(waiting, 5, "the first plan took %.2f s" % elapsed)
        self.assertEqual(session.report.observations_sent, 1)  # the must-go one; t stayed 0 while waiting
        self.assertLess(max(durations), 0.25, "step() blocked: %.3f s" % max(durations))

    def test_refused_open_raises_a_typed_error(self):
        robot = fixtures.PointRobot()
        with self.client.stream(GOAL, settings=sparseplan.Settings(drop_ratio=1.0)) as session:
            with self.assertRaises(sparseplan.InvalidArgument) as cm:
                for step in session.run(robot.sense, max_steps=10):
                    robot.apply(step)
        self.assertEqual(cm.exception.rpc, "Planner.Stream")
        self.assertIn("drop_ratio", cm.exception.field or "", str(cm.exception))
        self.assertEqual(robot.executed, [])
        with self.assertRaises(sparseplan.InvalidArgument):
            session.step(*robot.sense())  # the session stays failed


class ResumeTest(unittest.TestCase):
    def test_resumes_after_the_server_is_killed_and_restarted(self):
        first = server_process.ServerProcess(["--quiet"])
        servers = [first]
        client = sparseplan.Client(first.address())
        robot = fixtures.PointRobot()

        def restart():  # off the control loop: the robot keeps executing its queue meanwhile
            first.proc.kill()
            first.proc.wait()
            servers.append(server_process.ServerProcess(["--quiet"], listen=first.address()))

        restarter, origins = None, []
        try:
            with client.stream(GOAL, settings=fixtures.small_cem(), session_id="py-resume", chunk_size=10,
                               reconnect_timeout=40) as session:
                for step in session.run(robot.sense, max_steps=100):
                    robot.apply(step)
                    origins.append(step.chunk_observation)
                    if step.timestep == 30 and restarter is None:
                        restarter = threading.Thread(target=restart)
                        restarter.start()
                report = session.report
            restarter.join(60)
        finally:
            client.close()
            for s in servers:
                s.stop()
        self.assertEqual(len(servers), 2, "the server was not restarted")
        self.assertEqual([t for t, _ in robot.executed], list(range(100)))  # none twice, none skipped
        self.assertGreaterEqual(report.reconnects, 1, report)
        self.assertEqual(report.session_id, "py-resume")
        # Observations after timestep 31 can only have been answered by the restarted server.
        self.assertGreater(max(origins), 31, origins)
        self.assertGreater(report.chunks_received, 4, report)


class LoadBalancingTest(unittest.TestCase):
    def test_round_robin_spreads_calls_and_sessions_fail_over(self):
        servers = [server_process.ServerProcess(), server_process.ServerProcess()]
        target = "ipv4:" + ",".join(s.address() for s in servers)
        client = sparseplan.Client(target)  # round_robin is the default policy
        results, failures = {}, []
        try:
            frames, actions = fixtures.frames(3)
            for _ in range(6):
                client.rank(frames, fixtures.goal(), fixtures.candidates(2, 2), executed_actions=actions)
            served = [s.log().count('"method":"Rank"') for s in servers]
            self.assertEqual(sum(served), 6)
            self.assertTrue(all(n >= 2 for n in served), served)  # both replicas, in turn

            def episode(name):
                robot = fixtures.PointRobot()
                try:
                    with client.stream(GOAL, settings=fixtures.small_cem(), session_id=name,
                                       reconnect_timeout=40) as session:
                        for step in session.run(robot.sense, max_steps=80):
                            robot.apply(step)
                        results[name] = (robot.executed, session.report)
                except Exception as e:  # asserted on the main thread
                    failures.append((name, e))

            threads = [threading.Thread(target=episode, args=("py-lb-%d" % i,)) for i in range(2)]
            for t in threads:
                t.start()
            time.sleep(1.5)  # both sessions are acting, one on each replica
            servers[0].proc.kill()
            for t in threads:
                t.join(90)
        finally:
            client.close()
            for s in servers:
                s.stop()
        self.assertEqual(failures, [])
        self.assertEqual(sorted(results), ["py-lb-0", "py-lb-1"])
        for name, (executed, report) in results.items():
            self.assertEqual([t for t, _ in executed], list(range(80)), name)  # none twice, none skipped
        self.assertGreaterEqual(sum(report.reconnects for _, report in results.values()), 1,
                                "no session was on the killed replica")


if __name__ == "__main__":
    sys.exit(server_process.main(__doc__.splitlines()[0]))
