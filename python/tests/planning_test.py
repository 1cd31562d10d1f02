#!/usr/bin/python3
"""The Python client's unary calls against the real server: Rank and Plan (lists, numpy and PNG inputs,
drop ratio and latency budget), Models.List / Describe, Health, and concurrent calls on one client.

Usage: planning_test.py --server BIN [--models DIR] [unittest args]   (PYTHONPATH: build tree python/lib)
"""
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fixtures  # noqa: E402
import server_process  # noqa: E402
import sparseplan  # noqa: E402

try:
    import numpy
except ImportError:  # pragma: no cover
    numpy = None


class PlanningTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = server_process.ServerProcess(["--quiet"])
        cls.client = sparseplan.Client(cls.server.address(), timeout=60)
        assert cls.client.wait_ready(10)

    @classmethod
    def tearDownClass(cls):
        cls.client.close()
        assert cls.server.stop() == 0

    def rank_lists(self, **kwargs):
        frames, actions = fixtures.frames(3)
        return self.client.rank(frames, fixtures.goal(), fixtures.candidates(5, 2), executed_actions=actions,
                                settings=sparseplan.Settings(seed=3), **kwargs)

    def test_health_and_models(self):
        self.assertEqual(self.client.health(), "SERVING")
        self.assertEqual(self.client.health("sparseplan.v1.Planner"), "SERVING")
        models = self.client.list_models()
        self.assertEqual([m.name for m in models], ["default"])
        info = self.client.describe_model("default")
        self.assertEqual((info.state, info.frameskip, info.action_dim, info.proprio_dim, info.num_hist),
                         ("READY", 5, 2, 4, 3))
        self.assertEqual(info.action_low, [-1.0, -1.0])
        self.assertEqual(info, models[0])

    def test_rank(self):
        result = self.rank_lists()
        self.assertEqual(len(result.ranked), 5)
        costs = [r.cost for r in result.ranked]
        self.assertEqual(costs, sorted(costs))
        self.assertEqual(sorted(r.index for r in result.ranked), list(range(5)))
        best = result.best
        self.assertEqual(best.candidate_index, result.ranked[0].index)
        self.assertEqual(best.start_timestep, 10)  # numbered from the last observation
        self.assertAlmostEqual(best.cost, costs[0], places=5)
        expected = fixtures.candidates(5, 2)[best.candidate_index]
        self.assertEqual(len(best.actions), 10)
        for got, want in zip(best.actions, expected):
            self.assertEqual(len(got), 2)
            for g, w in zip(got, want):
                self.assertAlmostEqual(g, w, places=6)
        self.assertEqual(result.model_version, "1")
        self.assertEqual((result.imagination.tokens_total, result.imagination.drop_ratio), (64, 0.5))
        self.assertGreater(result.timings.total_ms, 0)
        self.assertEqual(len(result.response.ranked), 5)  # the message is kept

    def test_rank_is_reproducible_and_png_equals_raw(self):
        a, b = self.rank_lists(), self.rank_lists()
        self.assertEqual(a.ranked, b.ranked)  # same seed, same inputs
        frames, actions = fixtures.frames(3)
        png_frames = [sparseplan.Frame(sparseplan.encode_png(fixtures.pattern_pixels(i), 64, 64), f.proprio,
                                       f.timestep) for i, f in enumerate(frames)]
        goal = sparseplan.Goal(sparseplan.encode_png(fixtures.pattern_pixels(42), 64, 64), fixtures.goal().proprio)
        c = self.client.rank(png_frames, goal, fixtures.candidates(5, 2), executed_actions=actions,
                             settings={"seed": 3})
        self.assertEqual([r.index for r in c.ranked], [r.index for r in a.ranked])
        for x, y in zip(c.ranked, a.ranked):
            self.assertAlmostEqual(x.cost, y.cost, places=4)

    @unittest.skipIf(numpy is None, "numpy not installed")
    def test_numpy_inputs_equal_list_inputs(self):
        expected = self.rank_lists()
        frames, actions = fixtures.frames(3)
        np_frames = [sparseplan.Frame(numpy.frombuffer(fixtures.pattern_pixels(i), numpy.uint8).reshape(64, 64, 3),
                                      numpy.array(f.proprio), f.timestep) for i, f in enumerate(frames)]
        goal = sparseplan.Goal(numpy.frombuffer(fixtures.pattern_pixels(42), numpy.uint8).reshape(64, 64, 3),
                               numpy.array(fixtures.goal().proprio))
        result = self.client.rank(np_frames, goal, numpy.array(fixtures.candidates(5, 2)),
                                  executed_actions=numpy.array(actions), settings=sparseplan.Settings(seed=3))
        self.assertEqual(result.ranked, expected.ranked)
        self.assertEqual(result.best.array().shape, (10, 2))

    def test_plan(self):
        frames, actions = fixtures.frames(3)
        result = self.client.plan(frames, fixtures.goal(), executed_actions=actions, settings=fixtures.small_cem())
        chunk = result.chunk
        self.assertEqual((chunk.start_timestep, chunk.candidate_index, len(chunk.actions)), (10, -1, 10))
        for row in chunk.actions:
            self.assertTrue(all(-1.0 <= v <= 1.0 for v in row), row)
        self.assertEqual(len(result.iteration_best_costs), 2)
        self.assertEqual(result.imagination.cem_iterations, 2)
        self.assertAlmostEqual(chunk.cost, min(result.iteration_best_costs), places=4)

    def test_plan_from_one_unnumbered_frame_with_settings(self):
        frame = sparseplan.Frame(fixtures.pattern_image(1), [0.0, 0.0, 0.0, 0.0])
        result = self.client.plan(frame, fixtures.goal(), settings=fixtures.small_cem(drop_ratio=0.25))
        self.assertEqual(result.chunk.start_timestep, 0)
        self.assertEqual((result.imagination.drop_ratio, result.imagination.tokens_kept), (0.25, 48))
        budgeted = self.client.plan(frame, fixtures.goal(), settings=fixtures.small_cem(latency_budget_ms=5000))
        self.assertTrue(budgeted.imagination.chosen_by_budget)

    def test_concurrent_calls_share_the_client(self):
        results, failures = [], []

        def call(_):
            try:
                results.append(self.rank_lists())
            except Exception as e:  # collected: asserted below on the main thread
                failures.append(e)

        fixtures.run_concurrently(call, 4, 60)
        self.assertEqual(failures, [])
        self.assertEqual(len(results), 4)
        for r in results:  # batched together or not, the same answer (up to float summation order)
            for x, y in zip(r.ranked, results[0].ranked):
                self.assertAlmostEqual(x.cost, y.cost, places=4)


if __name__ == "__main__":
    sys.exit(server_process.main(__doc__.splitlines()[0]))
