#!/usr/bin/python3
"""Tests tools/dinowm_export/export_dinowm.py on synthetic DINO-WM checkpoints with the real key names:
the exports that must work.

    test_export_dinowm.py [--engine PATH/TO/sparseplan-engine] [unittest args]

With --engine (ctest passes it) every exported bundle must also load in the C++ engine
(`sparseplan-engine inspect DIR`); without it those checks are skipped.
"""

import json
import os
import sys
import time
import unittest

import numpy as np
import torch

from export_test_base import FAKE_CODE, ExportTestCase, st_io
from dinowm_synthetic import Spec, decoder_state_dict


class ExportTest(ExportTestCase):  # (the name keeps each test's id, hence its torch seed)
    def test_dict_of_state_dicts_dino_v1(self):
        spec = Spec()
        dino, pred, act, pro = spec.dino(), spec.predictor(), spec.action_encoder(), spec.proprio_encoder()
        ckpt = self.write("model_latest.pth", {"epoch": 7, "predictor": pred, "action_encoder": act,
                                               "proprio_encoder": pro, "decoder": decoder_state_dict()})
        stats = self.write("stats.json", json.dumps({
            "action": {"mean": [0.1, -0.2], "std": [0.5, 2.0], "low": [-3, -4], "high": [3, 4]},
            "proprio": {"mean": [1, 2, 3, 4], "std": [1, 1, 2, 2]}}))
        r = self.export(*self.standard_args(spec, ckpt, self.write("dino.pth", dino),
                                            extra=["--dataset-stats", stats, "--alpha", "0", "--name", "pm"]))
        self.assertNotIn("warning", r.stderr)
        cfg, meta = self.check_bundle(os.path.join(self.dir, "bundle"), spec, self.sources(spec, dino, pred, act, pro))
        self.assertEqual(cfg["name"], "pm")
        self.assertEqual(cfg["objective"]["alpha"], 0.0)
        self.assertEqual(cfg["action"]["mean"], [0.1, -0.2])
        self.assertEqual(cfg["action"]["std"], [0.5, 2.0])
        self.assertEqual(cfg["action"]["low"], [-3.0, -4.0])
        self.assertEqual(cfg["proprio"]["std"], [1.0, 1.0, 2.0, 2.0])
        self.assertEqual(meta.get("epoch"), "7")

    def test_safetensors_dino_weights_and_flat_stats(self):
        spec = Spec()
        dino, pred, act, pro = spec.dino(), spec.predictor(), spec.action_encoder(), spec.proprio_encoder()
        ckpt = self.write("model_latest.pth", {"predictor": pred, "action_encoder": act, "proprio_encoder": pro})
        dino_path = os.path.join(self.dir, "dino.safetensors")
        st_io.save_file(dino_path, {k: v.numpy() for k, v in dino.items()})
        stats = self.write("stats.json", json.dumps({"action_mean": [1, 2], "action_std": [3, 4],
                                                     "proprio_mean": [0, 0, 0, 1], "proprio_std": [2, 2, 2, 2]}))
        r = self.export(*self.standard_args(spec, ckpt, dino_path, extra=["--dataset-stats", stats,
                                                                           "--action-bounds", "-2", "2"]))
        self.assertIn("action.low, action.high", r.stderr)  # bounds defaulted: warned
        self.assertNotIn("action.mean", r.stderr)
        cfg, _ = self.check_bundle(os.path.join(self.dir, "bundle"), spec, self.sources(spec, dino, pred, act, pro))
        self.assertEqual(cfg["name"], "bundle")
        self.assertEqual((cfg["action"]["mean"], cfg["action"]["std"]), ([1.0, 2.0], [3.0, 4.0]))
        self.assertEqual((cfg["action"]["low"], cfg["action"]["high"]), ([-2.0, -2.0], [2.0, 2.0]))
        self.assertEqual(cfg["proprio"]["std"], [2.0] * 4)

    def test_flat_state_dict_dinov2_frame_pos_bf16(self):
        # SI-style sparse predictor (one pos row per window slot), DINOv2 with a 6x6 stored pos grid
        # interpolated to the 4x4 grid, no env dims in hydra.yaml (inferred from the encoders' shapes).
        spec = Spec(E=48, enc_heads=3, enc_mlp=96, patch=14, grid=6, dinov2=True, encoder_name="dinov2_vitt14",
                    pred_depth=3, pred_heads=4, dim_head=16, pred_mlp=96, num_hist=2, frame_pos=True,
                    action_dim=3, frameskip=2, action_emb=10, proprio_dim=5, proprio_emb=10, hydra_dims=False)
        dino, pred, act, pro = spec.dino(), spec.predictor(), spec.action_encoder(), spec.proprio_encoder()
        flat = {}
        for comp, sd in (("predictor", pred), ("action_encoder", act), ("proprio_encoder", pro),
                         ("decoder", decoder_state_dict())):
            flat.update({f"{comp}.{k}": v for k, v in sd.items()})
        ckpt = self.write("flat.pth", flat)
        # DINOv2 training-style wrapper: {"teacher": {"backbone.<name>": ...}}
        dino_path = self.write("dinov2.pth", {"teacher": {f"backbone.{k}": v for k, v in dino.items()}})
        r = self.export(*self.standard_args(spec, ckpt, dino_path, extra=["--dtype", "bf16"]))
        self.assertIn("warning: no dataset statistics", r.stderr)
        cfg, _ = self.check_bundle(os.path.join(self.dir, "bundle"), spec, self.sources(spec, dino, pred, act, pro),
                                   dtype="BF16")
        self.assertEqual(cfg["encoder"]["image_size"], 56)  # (64 // 16) * 14, as DINO-WM's 224 -> 196
        self.assertEqual(cfg["action"]["mean"], [0.0] * 3)
        self.assertEqual(cfg["action"]["low"], [-1.0] * 3)

    def test_cls_token_model(self):
        # DINO-WM's dino_cls encoder config: one CLS token per frame, pos_embedding (1, num_hist, D).
        spec = Spec(feature_key="x_norm_clstoken")
        dino, pred, act, pro = spec.dino(), spec.predictor(), spec.action_encoder(), spec.proprio_encoder()
        self.assertEqual(tuple(pred["pos_embedding"].shape), (1, 3, spec.D))
        ckpt = self.write("model_latest.pth", {"predictor": pred, "action_encoder": act, "proprio_encoder": pro})
        self.export(*self.standard_args(spec, ckpt, self.write("dino.pth", dino)))
        cfg, _ = self.check_bundle(os.path.join(self.dir, "bundle"), spec, self.sources(spec, dino, pred, act, pro))
        self.assertEqual(cfg["predictor"]["visual_tokens"], "cls")
        # A patch-token predictor (48 rows) under a dino_cls config is reported.
        patch_ckpt = self.write("patch.pth", {"predictor": Spec().predictor(), "action_encoder": act,
                                              "proprio_encoder": pro})
        r = self.export(*self.standard_args(spec, patch_ckpt, os.path.join(self.dir, "dino.pth"), out="b2"), ok=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("predictor.pos_embedding has 48 rows but hydra.yaml num_hist = 3 with one CLS token", r.stderr)
        self.assertIn("a patch-token model?", r.stderr)

    def test_pickled_modules_with_code_path_and_without(self):
        sys.path.insert(0, FAKE_CODE)
        try:
            from models.dino import VisionTransformer
            from models.proprio import ProprioceptiveEmbedding
            from models.vit import ViTPredictor
        finally:
            sys.path.remove(FAKE_CODE)
        spec = Spec(pred_heads=4, dim_head=12, hydra_dims=False, hydra_dim_head=False)  # dim_head from the module
        predictor = ViTPredictor(num_patches=spec.P, num_frames=spec.num_hist, dim=spec.D, depth=spec.pred_depth,
                                 heads=spec.pred_heads, mlp_dim=spec.pred_mlp, dim_head=spec.dim_head)
        action_enc = ProprioceptiveEmbedding(in_chans=spec.frameskip * spec.action_dim, emb_dim=spec.action_emb)
        proprio_enc = ProprioceptiveEmbedding(in_chans=spec.proprio_dim, emb_dim=spec.proprio_emb)
        decoder = torch.nn.Sequential(torch.nn.Conv2d(4, 4, 3))
        opt = torch.optim.AdamW(predictor.parameters(), lr=5e-4)
        ckpt = self.write("model_latest.pth", {"epoch": 1, "predictor": predictor, "predictor_optimizer": opt,
                                               "action_encoder": action_enc, "proprio_encoder": proprio_enc,
                                               "decoder": decoder})
        vit = VisionTransformer(patch=spec.patch, dim=spec.E, depth=spec.enc_depth, heads=spec.enc_heads,
                                mlp=spec.enc_mlp, pos_grid=spec.grid)
        dino_path = self.write("dino.pth", vit.state_dict())
        sources = {f"encoder.{k}": v for k, v in vit.state_dict().items()}
        for comp, m in (("predictor", predictor), ("action_encoder", action_enc), ("proprio_encoder", proprio_enc)):
            sources.update({f"{comp}.{k}": v for k, v in m.state_dict().items()})
        # heads / dim_head of the predictor come from hydra.yaml (and are checked against the module).
        args = self.standard_args(spec, ckpt, dino_path, out="with_code", extra=["--code-path", FAKE_CODE])
        self.export(*args)
        self.check_bundle(os.path.join(self.dir, "with_code"), spec, sources)
        # The pickled frame-causal mask buffer (layers.i.0.bias) and the decoder are dropped.
        # Without the code the classes are replaced by stand-ins; the result is identical.
        args = self.standard_args(spec, ckpt, dino_path, out="without_code")
        r = self.export(*args)
        self.assertIn("models.vit.ViTPredictor", r.stderr)
        self.assertIn("--code-path", r.stderr)
        self.check_bundle(os.path.join(self.dir, "without_code"), spec, sources)
        a, _ = st_io.load_file(os.path.join(self.dir, "with_code", "weights.safetensors"))
        b, _ = st_io.load_file(os.path.join(self.dir, "without_code", "weights.safetensors"))
        self.assertEqual(list(a), list(b))
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])

    def test_encoder_pickled_inside_checkpoint(self):
        # A run that saved its (DinoV2Encoder-wrapped) encoder: no --dino-weights needed; base_model. stripped.
        sys.path.insert(0, FAKE_CODE)
        try:
            from models.dino import DinoV2Encoder, VisionTransformer
        finally:
            sys.path.remove(FAKE_CODE)
        spec = Spec(E=48, enc_heads=3, enc_mlp=96, patch=14, grid=6, dinov2=True, encoder_name="dinov2_vitt14")
        vit = VisionTransformer(patch=14, dim=48, depth=2, heads=3, mlp=96, pos_grid=6, dinov2=True)
        encoder = DinoV2Encoder("dinov2_vitt14", "x_norm_patchtokens", vit)
        pred, act, pro = spec.predictor(), spec.action_encoder(), spec.proprio_encoder()
        ckpt = self.write("model_latest.pth", {"epoch": 2, "encoder": encoder, "predictor": pred,
                                               "action_encoder": act, "proprio_encoder": pro})
        hydra = self.write("hydra.yaml", spec.hydra_text())
        out = os.path.join(self.dir, "bundle")
        # No --encoder-heads: the pickled module's num_heads is used.
        self.export("--checkpoint", ckpt, "--hydra", hydra, "--out", out, "--code-path", FAKE_CODE)
        dino = {k: v for k, v in vit.state_dict().items() if k != "mask_token"}
        self.check_bundle(out, spec, self.sources(spec, dino, pred, act, pro))

    def test_true_size_vits16_dinowm(self):
        # DINO ViT-S/16 at 224 (196 patches, pos (1, 197, 384)), predictor 404 wide, 6 layers, 16 x 64, MLP
        # 2048, pos_embedding (1, 588, 404), action 2 x frameskip 5 -> 10, proprio 4 -> 10; stored as F16.
        spec = Spec(E=384, enc_depth=12, enc_heads=6, enc_mlp=1536, patch=16, img_size=224, grid=14,
                    encoder_name="dino_vits16", pred_depth=6, pred_heads=16, dim_head=64, pred_mlp=2048,
                    num_hist=3, action_dim=2, frameskip=5, action_emb=10, proprio_dim=4, proprio_emb=10,
                    hydra_dim_head=False)
        t0 = time.time()
        dino, pred, act, pro = spec.dino(), spec.predictor(), spec.action_encoder(), spec.proprio_encoder()
        self.assertEqual(tuple(pred["pos_embedding"].shape), (1, 588, 404))
        self.assertEqual(tuple(pred["transformer.layers.0.0.to_qkv.weight"].shape), (3072, 404))
        ckpt = self.write("model_latest.pth", {"epoch": 99, "predictor": pred, "action_encoder": act,
                                               "proprio_encoder": pro})
        dino_path = self.write("dino_deitsmall16_pretrain.pth", dino)
        r = self.export(*self.standard_args(spec, ckpt, dino_path, extra=["--dtype", "f16"]))
        self.assertNotIn("dim_head", r.stderr)  # 1024 / 16 heads = 64, DINO-WM's default
        cfg, _ = self.check_bundle(os.path.join(self.dir, "bundle"), spec, self.sources(spec, dino, pred, act, pro),
                                   dtype="F16")
        self.assertEqual(cfg["encoder"]["image_size"], 224)
        self.assertEqual(cfg["encoder"]["heads"], 6)  # from the hub name dino_vits16
        print(f"\n  true-size export + checks: {time.time() - t0:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    unittest.main(verbosity=2)
