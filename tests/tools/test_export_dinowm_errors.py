#!/usr/bin/python3
"""Tests tools/dinowm_export/export_dinowm.py on synthetic DINO-WM checkpoints: inconsistent or damaged
inputs (every problem reported at once, exit status 2, nothing written) and --help.

    test_export_dinowm_errors.py [--engine PATH/TO/sparseplan-engine] [unittest args]
"""

import os
import unittest

from export_test_base import ExportTestCase
from dinowm_synthetic import Spec, decoder_state_dict, g


class ExportTest(ExportTestCase):  # (the name keeps each test's id, hence its torch seed)
    def test_inconsistent_hydra_reports_everything(self):
        spec = Spec()
        ckpt = self.write("model_latest.pth", {"predictor": spec.predictor(), "action_encoder": spec.action_encoder(),
                                               "proprio_encoder": spec.proprio_encoder()})
        bad = Spec(hydra_overrides={"pred_depth": 5, "pred_mlp": 100, "action_emb": 7, "num_hist": 4})
        bad.action_dim = 3  # hydra env.action_dim 3 but the encoder input is 10 = 5 x 2
        hydra = self.write("hydra.yaml", bad.hydra_text())
        out = os.path.join(self.dir, "bundle")
        r = self.export("--checkpoint", ckpt, "--hydra", hydra, "--dino-weights", self.write("dino.pth", spec.dino()),
                        "--out", out, "--encoder-heads", 2, ok=False)
        self.assertEqual(r.returncode, 2, r.stderr)
        err = r.stderr
        self.assertIn("hydra.yaml predictor.depth = 5", err)
        self.assertIn("layers count gives 2", err)
        self.assertIn("hydra.yaml predictor.mlp_dim = 100", err)
        self.assertIn("gives 64", err)
        self.assertIn("hydra.yaml action_emb_dim = 7", err)
        self.assertIn("action_encoder.patch_embed.weight (4, 10, 1)", err)
        self.assertIn("hydra.yaml env.action_dim = 3", err)
        self.assertIn("predictor.pos_embedding has 48 rows", err)
        self.assertIn("hydra.yaml num_hist = 4", err)
        self.assertFalse(os.path.exists(out), "nothing may be written on error")

    def test_dino_weights_disagree_with_hydra_name(self):
        spec = Spec()
        ckpt = self.write("model_latest.pth", {"predictor": spec.predictor(), "action_encoder": spec.action_encoder(),
                                               "proprio_encoder": spec.proprio_encoder()})
        hydra_spec = Spec(encoder_name="dinov2_vits14")  # names DINOv2 ViT-S/14: width 384, patch 14, LayerScale
        hydra = self.write("hydra.yaml", hydra_spec.hydra_text())
        r = self.export("--checkpoint", ckpt, "--hydra", hydra, "--dino-weights", self.write("dino.pth", spec.dino()),
                        "--out", os.path.join(self.dir, "b"), ok=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("names a dinov2 encoder but the DINO weights are dino_v1", r.stderr)
        self.assertIn("patch size 14 but patch_embed.proj.weight (32, 3, 8, 8) has 8", r.stderr)
        self.assertIn("is width 384 but the DINO weights have width 32", r.stderr)

    def test_dim_head_not_in_hydra_warns_when_not_64(self):
        spec = Spec(hydra_dim_head=False)
        ckpt = self.write("model_latest.pth", {"predictor": spec.predictor(), "action_encoder": spec.action_encoder(),
                                               "proprio_encoder": spec.proprio_encoder()})
        r = self.export(*self.standard_args(spec, ckpt, self.write("dino.pth", spec.dino())))
        self.assertIn("no predictor.dim_head", r.stderr)
        self.assertIn("inner width 24 / heads 3 = 8", r.stderr)
        # With dim_head in hydra.yaml, a wrong head count is an error.
        bad = Spec(hydra_overrides={"pred_heads": 4})
        hydra = self.write("hydra.yaml", bad.hydra_text())
        r = self.export("--checkpoint", ckpt, "--hydra", hydra, "--dino-weights", os.path.join(self.dir, "dino.pth"),
                        "--out", os.path.join(self.dir, "b2"), "--encoder-heads", 2, ok=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("hydra.yaml predictor.dim_head = 8 and predictor.heads = 4 give inner width 32", r.stderr)
        self.assertIn("to_qkv.weight (72, 42) gives 24", r.stderr)

    def test_missing_predictor(self):
        spec = Spec()
        ckpt = self.write("model_latest.pth", {"epoch": 1, "action_encoder": spec.action_encoder(),
                                               "proprio_encoder": spec.proprio_encoder(),
                                               "decoder": decoder_state_dict()})
        r = self.export(*self.standard_args(spec, ckpt, self.write("dino.pth", spec.dino())), ok=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("checkpoint has no predictor weights", r.stderr)
        self.assertIn("action_encoder, decoder, proprio_encoder", r.stderr)

    def test_missing_dino_weights(self):
        spec = Spec()
        ckpt = self.write("model_latest.pth", {"predictor": spec.predictor(), "action_encoder": spec.action_encoder(),
                                               "proprio_encoder": spec.proprio_encoder()})
        r = self.export(*self.standard_args(spec, ckpt), ok=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("pass --dino-weights", r.stderr)

    def test_damaged_tensors_and_unknown_feature_key(self):
        spec = Spec(feature_key="x_prenorm")
        pred = spec.predictor()
        del pred["transformer.layers.1.1.net.4.bias"]
        pred["transformer.layers.1.0.to_out.0.weight"] = g(spec.D, 5)
        pred["transformer.layers.0.1.net.1.weight"][0, 0] = float("nan")
        pred["extra_head.weight"] = g(3, 3)
        ckpt = self.write("model_latest.pth", {"predictor": pred, "action_encoder": spec.action_encoder(),
                                               "proprio_encoder": spec.proprio_encoder()})
        r = self.export(*self.standard_args(spec, ckpt, self.write("dino.pth", spec.dino())), ok=False)
        self.assertEqual(r.returncode, 2)
        for s in ("hydra.yaml encoder.feature_key = 'x_prenorm'", "predictor.transformer.layers.1.1.net.4.bias: missing",
                  "predictor.transformer.layers.1.0.to_out.0.weight: shape (42, 5), expected (42, 24)",
                  "predictor.transformer.layers.0.1.net.1.weight: contains NaN",
                  "predictor.extra_head.weight: unexpected tensor"):
            self.assertIn(s, r.stderr)

    def test_help(self):
        r = self.export("--help")
        for flag in ("--checkpoint", "--hydra", "--dino-weights", "--out", "--name", "--code-path",
                     "--dataset-stats", "--dtype"):
            self.assertIn(flag, r.stdout)


if __name__ == "__main__":
    unittest.main(verbosity=2)
