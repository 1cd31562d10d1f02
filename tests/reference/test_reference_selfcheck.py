#!/usr/bin/python3
"""Self-checks of the PyTorch reference (run: /usr/bin/python3 tests/reference/test_reference_selfcheck.py).

Checks: the sparse predictor on gathered tokens equals the full predictor under the two-group (kept /
dropped) mask; frame-causality; group isolation; the Rng matches constants from an independent C program;
rollout window lengths; pos-embed interpolation size; safetensors round trip; CEM determinism.
"""

import os
import sys
import tempfile
import unittest

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_reference as mr  # noqa: E402
import reference_model as rm  # noqa: E402
from safetensors_io import load_file, save_file  # noqa: E402

# First values of SplitMix64 seeded 12345, printed by a standalone C program (gcc, uint64_t arithmetic,
# glibc libm for the Box-Muller normals) written independently of reference_model.py.
C_NEXT_12345 = [2454886589211414944, 3778200017661327597, 2205171434679333405]
C_NEXT5_12345 = 9350289611492784363  # 5th value: top bit set (negative as I64)
C_NORMAL_12345 = [0.14969265397627943, 0.2259230337540872, -0.6183456617937152]


def _model(preset, seed=0):
    cfg = mr._preset(preset)
    m = rm.WorldModel(cfg).eval()
    mr.init_weights(m, seed)
    return cfg, m


class PredictorMasks(unittest.TestCase):
    def setUp(self):
        torch.set_num_threads(1)
        self.models = [_model("tiny"), _model("tiny_dinov2")]

    def test_sparse_equals_two_group_full(self):
        for cfg, m in self.models:
            p, d = m.dims["P"], m.dims["D"]
            idx = rm.random_subset(rm.Rng(101), p, p // 2)
            groups = torch.ones(p, dtype=torch.long)
            groups[idx] = 0
            x = torch.randn(2, 3 * p, d, generator=torch.Generator().manual_seed(1))
            with torch.no_grad():
                full = m.predictor(x, list(range(p)), groups).reshape(2, 3, p, d)[:, :, idx]
                sparse = m.predictor(x.reshape(2, 3, p, d)[:, :, idx].reshape(2, -1, d), idx)
            torch.testing.assert_close(sparse.reshape(2, 3, len(idx), d), full, rtol=1e-5, atol=1e-5)

    def test_frame_causal(self):
        for cfg, m in self.models:
            p, d = m.dims["P"], m.dims["D"]
            x = torch.randn(1, 3 * p, d)
            y = x.clone()
            y[:, p:] += torch.randn(1, 2 * p, d)  # change frames 1 and 2
            with torch.no_grad():
                a, b = m.predictor(x, list(range(p))), m.predictor(y, list(range(p)))
            self.assertTrue(torch.equal(a[:, :p], b[:, :p]))
            self.assertFalse(torch.allclose(a[:, p:], b[:, p:]))
            z = x.clone()
            z[:, 2 * p:] += 1.0  # frame 2 only: frames 0, 1 unchanged
            with torch.no_grad():
                c = m.predictor(z, list(range(p)))
            self.assertTrue(torch.equal(a[:, :2 * p], c[:, :2 * p]))

    def test_two_group_isolation(self):
        for cfg, m in self.models:
            p, d = m.dims["P"], m.dims["D"]
            groups = torch.tensor([i % 3 == 0 for i in range(p)], dtype=torch.long)
            one = groups.repeat(2).bool()
            x = torch.randn(2, 2 * p, d)
            y = x.clone()
            y[:, one] += torch.randn(2, int(one.sum()), d)
            with torch.no_grad():
                a, b = m.predictor(x, list(range(p)), groups), m.predictor(y, list(range(p)), groups)
            self.assertTrue(torch.equal(a[:, ~one], b[:, ~one]))
            self.assertFalse(torch.allclose(a[:, one], b[:, one]))


class RngChecks(unittest.TestCase):
    def test_matches_c_program(self):
        r = rm.Rng(12345)
        vals = [r.next() for _ in range(5)]
        self.assertEqual(vals[:3], C_NEXT_12345)
        self.assertEqual(vals[4], C_NEXT5_12345)
        r = rm.Rng(12345)
        self.assertEqual([r.normal() for _ in range(3)], C_NORMAL_12345)

    def test_subset(self):
        s = rm.random_subset(rm.Rng(3), 196, 98)
        self.assertEqual(len(set(s)), 98)
        self.assertEqual(s, sorted(s))
        self.assertTrue(0 <= s[0] and s[-1] < 196)
        self.assertEqual(s, rm.random_subset(rm.Rng(3), 196, 98))


class RolloutChecks(unittest.TestCase):
    def _run(self, f0, preset="tiny"):
        cfg, m = _model(preset)
        d = m.dims
        g = torch.Generator().manual_seed(5)
        rn = lambda *s: torch.randn(*s, generator=g)  # noqa: E731
        seen = []

        def predict(x, idx):
            seen.append(x.shape[1] // len(idx))
            return m.predictor(x, idx)

        idx = rm.random_subset(rm.Rng(9), d["P"], d["P"] // 2)
        args = (rn(f0, d["P"], d["E"]), rn(f0, 4), rn(f0 - 1, d["act_in"]), rn(4, 5, d["act_in"]), rn(d["P"], d["E"]),
                rn(4), idx)
        with torch.no_grad():
            costs, final = rm.rollout(m, *args, predict=predict)
            costs2, _ = rm.rollout(m, *args)
        self.assertEqual(tuple(costs.shape), (4,))
        self.assertEqual(tuple(final.shape), (4, len(idx), d["D"]))
        self.assertTrue(torch.equal(costs, costs2))
        return seen

    def test_window_lengths(self):
        self.assertEqual(self._run(1), [1, 2, 3, 3, 3])
        self.assertEqual(self._run(2, "tiny_dinov2"), [2, 3, 3, 3, 3])
        self.assertEqual(self._run(3), [3, 3, 3, 3, 3])

    def test_cem_deterministic(self):
        cfg, m = _model("tiny")
        d = m.dims
        hv, hp, ha = torch.randn(1, d["P"], d["E"]), torch.randn(1, 4), torch.zeros(0, d["act_in"])
        gv, gp = torch.randn(d["P"], d["E"]), torch.randn(4)
        lo, hi = rm.normalized_action_bounds(cfg)
        kw = dict(horizon=2, samples=6, topk=3, iterations=2, init_sigma=1.0, seed=7, lo=lo, hi=hi)
        a = rm.cem(m, hv, hp, ha, gv, gp, list(range(d["P"])), **kw)
        b = rm.cem(m, hv, hp, ha, gv, gp, list(range(d["P"])), **kw)
        for x, y in zip(a, b):
            self.assertTrue(np.array_equal(x, y))
        self.assertEqual(a[2].shape, (2, 6))
        self.assertTrue(np.all(a[0] >= np.tile(lo, 5)) and np.all(a[0] <= np.tile(hi, 5)))


class MiscChecks(unittest.TestCase):
    def test_pos_embed_interpolation(self):
        cfg, m = _model("tiny_dinov2")
        self.assertEqual(tuple(m.encoder.interpolated_pos_embed().shape), (1, 17, 32))
        m.encoder.offset = 0.0  # size mode
        self.assertEqual(tuple(m.encoder.interpolated_pos_embed().shape), (1, 17, 32))
        with torch.no_grad():
            tok, cls, attn = m.encode_frames(np.zeros((2, 40, 30, 3), np.uint8))
        self.assertEqual((tuple(tok.shape), tuple(cls.shape), tuple(attn.shape)), ((2, 16, 32), (2, 32), (2, 2, 16)))
        self.assertTrue(torch.all(attn.sum(-1) < 1.0))

    def test_bicubic_matches_bundle_formula(self):
        """F.interpolate's bicubic equals BUNDLE.md's description (A=-0.75, clamped taps, source coordinate)."""
        def cubic(t, a=-0.75):
            t = abs(t)
            return ((a + 2) * t - (a + 3)) * t * t + 1 if t <= 1 else (((t - 5) * t + 8) * t - 4) * a if t < 2 else 0.0

        def weights(g, big_g, offset):
            w = np.zeros((big_g, g))
            for dst in range(big_g):
                src = (dst + 0.5) * g / (big_g + offset) - 0.5
                i0 = int(np.floor(src))
                for k in range(-1, 3):
                    w[dst, min(max(i0 + k, 0), g - 1)] += cubic(src - (i0 + k))
            return w

        for offset in (0.1, 0.0):
            cfg, m = _model("tiny_dinov2")
            m.encoder.offset = offset
            grid = m.encoder.pos_embed[0, 1:].detach().numpy().reshape(6, 6, -1).astype(np.float64)
            w = weights(6, 4, offset)
            want = np.einsum("yi,xj,ijc->yxc", w, w, grid).reshape(16, -1)
            got = m.encoder.interpolated_pos_embed()[0, 1:].detach().numpy()
            np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)

    def test_state_dict_names(self):
        cfg, m = _model("tiny_dinov2")
        keys = set(m.state_dict())
        for k in ("predictor.transformer.layers.0.0.to_qkv.weight", "predictor.transformer.layers.1.1.net.4.bias",
                  "predictor.transformer.layers.0.0.to_out.0.weight", "encoder.blocks.1.ls2.gamma",
                  "encoder.blocks.0.attn.qkv.weight", "action_encoder.patch_embed.weight", "predictor.pos_embedding",
                  "proprio_encoder.patch_embed.bias", "encoder.norm.weight", "encoder.patch_embed.proj.weight"):
            self.assertIn(k, keys)
        self.assertNotIn("predictor.transformer.layers.0.0.to_qkv.bias", keys)
        self.assertEqual(tuple(m.state_dict()["predictor.pos_embedding"].shape), (1, 3, 52))

    def test_safetensors_round_trip(self):
        t = {"a": np.arange(6, dtype=np.float32).reshape(2, 3), "b": np.array([-1, 2**62], np.int64),
             "c": np.zeros((0, 4), np.float32), "d": np.array([1, 255], np.uint8), "e": np.array([0.1], np.float64),
             "h": np.array([1.5, -2.25, 1.0 / 3], np.float32), "bf": np.array([1.0, 3.0 + 2**-9, -0.5], np.float32)}
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "x.safetensors")
            save_file(path, t, metadata={"k": "v"}, dtypes={"h": "F16", "bf": "BF16"})
            with open(path, "rb") as f:
                self.assertEqual(int.from_bytes(f.read(8), "little") % 8, 0)
            r, meta = load_file(path)
        self.assertEqual(meta, {"k": "v"})
        for k in "abcde":
            self.assertTrue(np.array_equal(r[k], t[k]) and r[k].dtype == t[k].dtype, k)
        self.assertTrue(np.array_equal(r["h"], t["h"].astype(np.float16).astype(np.float32)))
        self.assertEqual(list(r["bf"]), [1.0, 3.0, -0.5])  # 3 + 2^-9 ties to even -> 3


if __name__ == "__main__":
    unittest.main(verbosity=2)
