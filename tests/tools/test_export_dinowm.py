#!/usr/bin/python3
"""Tests tools/dinowm_export/export_dinowm.py on synthetic DINO-WM checkpoints with the real key names.

    test_export_dinowm.py [--engine PATH/TO/sparseplan-engine] [unittest args]

With --engine (ctest passes it) every exported bundle must also load in the C++ engine
(`sparseplan-engine inspect DIR`); without it those checks are skipped.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import unittest
import zlib

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
EXPORT_DIR = os.path.join(ROOT, "tools", "dinowm_export")
EXPORTER = os.path.join(EXPORT_DIR, "export_dinowm.py")
FAKE_CODE = os.path.join(HERE, "fake_dinowm")
sys.path.insert(0, EXPORT_DIR)

import hydra_config  # noqa: E402
import st_io  # noqa: E402

ENGINE = os.environ.get("SPARSEPLAN_ENGINE")
if "--engine" in sys.argv:
    i = sys.argv.index("--engine")
    ENGINE = sys.argv[i + 1]
    del sys.argv[i:i + 2]


# ---------------------------------------------------------------------------------------------------------
# Synthetic checkpoints, written with the published names (independently of the exporter's own table).


def g(*shape):
    return torch.randn(*shape) * 0.1


def dino_state_dict(E, depth, mlp, patch, grid, dinov2):
    """A DINO (v1) / DINOv2 backbone state_dict as the hub weights files hold it."""
    sd = {"cls_token": g(1, 1, E), "pos_embed": g(1, 1 + grid * grid, E),
          "patch_embed.proj.weight": g(E, 3, patch, patch), "patch_embed.proj.bias": g(E)}
    if dinov2:
        sd["mask_token"] = torch.zeros(1, E)
    for i in range(depth):
        b = f"blocks.{i}."
        sd.update({b + "norm1.weight": 1 + g(E), b + "norm1.bias": g(E),
                   b + "attn.qkv.weight": g(3 * E, E), b + "attn.qkv.bias": g(3 * E),
                   b + "attn.proj.weight": g(E, E), b + "attn.proj.bias": g(E)})
        if dinov2:
            sd.update({b + "ls1.gamma": g(E), b + "ls2.gamma": g(E)})
        sd.update({b + "norm2.weight": 1 + g(E), b + "norm2.bias": g(E),
                   b + "mlp.fc1.weight": g(mlp, E), b + "mlp.fc1.bias": g(mlp),
                   b + "mlp.fc2.weight": g(E, mlp), b + "mlp.fc2.bias": g(E)})
    sd.update({"norm.weight": 1 + g(E), "norm.bias": g(E)})
    return sd


def predictor_state_dict(D, depth, inner, mlp, rows, mask_tokens=None):
    sd = {"pos_embedding": g(1, rows, D)}
    for i in range(depth):
        l = f"transformer.layers.{i}."
        sd.update({l + "0.norm.weight": 1 + g(D), l + "0.norm.bias": g(D),
                   l + "0.to_qkv.weight": g(3 * inner, D),
                   l + "0.to_out.0.weight": g(D, inner), l + "0.to_out.0.bias": g(D),
                   l + "1.net.0.weight": 1 + g(D), l + "1.net.0.bias": g(D),
                   l + "1.net.1.weight": g(mlp, D), l + "1.net.1.bias": g(mlp),
                   l + "1.net.4.weight": g(D, mlp), l + "1.net.4.bias": g(D)})
        if mask_tokens:
            sd[l + "0.bias"] = torch.ones(1, 1, mask_tokens, mask_tokens)
    sd.update({"transformer.norm.weight": 1 + g(D), "transformer.norm.bias": g(D)})
    return sd


def conv1d_state_dict(emb, inp):
    return {"patch_embed.weight": g(emb, inp, 1), "patch_embed.bias": g(emb)}


def decoder_state_dict():
    return {"conv.weight": g(8, 4, 3, 3), "conv.bias": g(8), "quantize.embed": g(16, 8)}


HYDRA_TEMPLATE = """\
ckpt_base_path: ./
training:
  seed: 0
  epochs: 100
  batch_size: 32
  encoder_lr: 1.0e-06
  predictor_lr: 0.0005
img_size: {img_size}
frameskip: {frameskip}
concat_dim: 1
normalize_action: true
action_emb_dim: {action_emb}
num_action_repeat: 1
proprio_emb_dim: {proprio_emb}
num_proprio_repeat: 1
num_hist: {num_hist}
num_pred: 1
has_predictor: true
has_decoder: true
model:
  _target_: models.visual_world_model.VWorldModel
  image_size: ${{img_size}}
  num_hist: ${{num_hist}}
  num_pred: ${{num_pred}}
  train_encoder: false
  train_predictor: true
  train_decoder: true
env:
  name: point_maze
  args: {{}}
  kwargs: {{}}
  dataset:
    _target_: datasets.point_maze_dset.load_point_maze_slice_train_val
    n_rollout: null
    normalize_action: ${{normalize_action}}
    data_path: ${{oc.env:DATASET_DIR}}/point_maze
    split_ratio: 0.9
  decoder_path: null
  num_workers: 16
{env_dims}encoder:
  _target_: models.dino.DinoV2Encoder
  name: {encoder_name}
  feature_key: {feature_key}
action_encoder:
  _target_: models.proprio.ProprioceptiveEmbedding
  num_frames: 1
  tubelet_size: 1
  use_3d_pos: false
proprio_encoder:
  _target_: models.proprio.ProprioceptiveEmbedding
  num_frames: 1
  tubelet_size: 1
  use_3d_pos: false
decoder:
  _target_: models.vqvae.VQVAE
  channel: 384
  n_embed: 2048
predictor:
  _target_: models.vit.ViTPredictor
  depth: {pred_depth}
  heads: {pred_heads}
  mlp_dim: {pred_mlp}
{dim_head}  dropout: 0.1
  emb_dropout: 0
  pool: mean
defaults:
- _self_
- env: point_maze
- encoder: dino
saved_folder: /checkpoint/outputs/point_maze  # where the run wrote its checkpoints
"""


class Spec:
    """One synthetic run: architecture numbers plus what hydra.yaml says."""

    def __init__(self, **kw):
        self.E, self.enc_depth, self.enc_heads, self.enc_mlp = 32, 2, 2, 64
        self.patch, self.img_size, self.grid, self.dinov2 = 8, 64, 4, False
        self.encoder_name = "dino_vitt8"
        self.pred_depth, self.pred_heads, self.dim_head, self.pred_mlp = 2, 3, 8, 64
        self.num_hist, self.frame_pos = 3, False
        self.action_dim, self.frameskip, self.action_emb = 2, 5, 4
        self.proprio_dim, self.proprio_emb = 4, 6
        self.hydra_dims = True           # write env.action_dim / env.proprio_dim into hydra.yaml
        self.hydra_dim_head = True       # write predictor.dim_head (DINO-WM's hydra.yaml has none: default 64)
        self.hydra_overrides = {}
        self.feature_key = "x_norm_patchtokens"
        self.__dict__.update(kw)

    @property
    def G(self):
        return (self.img_size // 16 * self.patch) // self.patch

    @property
    def P(self):
        return self.G * self.G

    @property
    def D(self):
        return self.E + self.proprio_emb + self.action_emb

    @property
    def visual_tokens(self):
        return "cls" if self.feature_key == "x_norm_clstoken" else "patch"

    @property
    def rows(self):
        return self.num_hist if self.frame_pos or self.visual_tokens == "cls" else self.num_hist * self.P

    def hydra_text(self):
        v = dict(img_size=self.img_size, frameskip=self.frameskip, action_emb=self.action_emb,
                 proprio_emb=self.proprio_emb, num_hist=self.num_hist, encoder_name=self.encoder_name,
                 feature_key=self.feature_key, pred_depth=self.pred_depth, pred_heads=self.pred_heads,
                 pred_mlp=self.pred_mlp)
        v.update(self.hydra_overrides)
        v["env_dims"] = (f"  action_dim: {self.action_dim}\n  proprio_dim: {self.proprio_dim}\n"
                         if self.hydra_dims else "")
        v["dim_head"] = f"  dim_head: {self.dim_head}\n" if self.hydra_dim_head else ""
        return HYDRA_TEMPLATE.format(**v)  # env_dims land inside env: (indented, right after its block)

    def dino(self):
        return dino_state_dict(self.E, self.enc_depth, self.enc_mlp, self.patch, self.grid, self.dinov2)

    def predictor(self):
        return predictor_state_dict(self.D, self.pred_depth, self.pred_heads * self.dim_head, self.pred_mlp,
                                    self.rows)

    def action_encoder(self):
        return conv1d_state_dict(self.action_emb, self.frameskip * self.action_dim)

    def proprio_encoder(self):
        return conv1d_state_dict(self.proprio_emb, self.proprio_dim)


def expected_names(spec):
    """The bundle's tensor names per docs/BUNDLE.md."""
    names = ["encoder.cls_token", "encoder.pos_embed", "encoder.patch_embed.proj.weight",
             "encoder.patch_embed.proj.bias"]
    for i in range(spec.enc_depth):
        b = f"encoder.blocks.{i}."
        names += [b + x for x in ("norm1.weight", "norm1.bias", "attn.qkv.weight", "attn.qkv.bias",
                                  "attn.proj.weight", "attn.proj.bias")]
        if spec.dinov2:
            names += [b + "ls1.gamma", b + "ls2.gamma"]
        names += [b + x for x in ("norm2.weight", "norm2.bias", "mlp.fc1.weight", "mlp.fc1.bias",
                                  "mlp.fc2.weight", "mlp.fc2.bias")]
    names += ["encoder.norm.weight", "encoder.norm.bias", "predictor.pos_embedding"]
    for i in range(spec.pred_depth):
        l = f"predictor.transformer.layers.{i}."
        names += [l + x for x in ("0.norm.weight", "0.norm.bias", "0.to_qkv.weight", "0.to_out.0.weight",
                                  "0.to_out.0.bias", "1.net.0.weight", "1.net.0.bias", "1.net.1.weight",
                                  "1.net.1.bias", "1.net.4.weight", "1.net.4.bias")]
    names += ["predictor.transformer.norm.weight", "predictor.transformer.norm.bias",
              "action_encoder.patch_embed.weight", "action_encoder.patch_embed.bias",
              "proprio_encoder.patch_embed.weight", "proprio_encoder.patch_embed.bias"]
    return names


_CLS_SUPPORT = None


def engine_knows_cls_tokens():
    """Whether the engine reads predictor.visual_tokens (its inspect output of a preset bundle has it)."""
    global _CLS_SUPPORT
    if _CLS_SUPPORT is None and ENGINE:
        d = tempfile.mkdtemp()
        try:
            subprocess.run([ENGINE, "make-bundle", "--preset", "small", "--out", d], capture_output=True, timeout=120)
            r = subprocess.run([ENGINE, "inspect", d], capture_output=True, text=True, timeout=120)
            _CLS_SUPPORT = r.returncode == 0 and "visual_tokens" in json.loads(r.stdout).get("predictor", {})
        finally:
            shutil.rmtree(d, ignore_errors=True)
        if not _CLS_SUPPORT:
            print("\n  note: this sparseplan-engine has no predictor.visual_tokens; CLS bundles not loaded",
                  file=sys.stderr)
    return bool(_CLS_SUPPORT)


class ExportTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="export_dinowm_test_")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def setUp(self):
        torch.manual_seed(zlib.crc32(self.id().encode()))
        self.dir = os.path.join(self.tmp, self.id().split(".")[-1])
        os.makedirs(self.dir)

    # -- helpers --------------------------------------------------------------------------------------------

    def write(self, name, obj):
        path = os.path.join(self.dir, name)
        if isinstance(obj, str):
            with open(path, "w") as f:
                f.write(obj)
        else:
            torch.save(obj, path)
        return path

    def export(self, *args, ok=True):
        cmd = [sys.executable, EXPORTER, *[str(a) for a in args]]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        if ok and r.returncode != 0:
            self.fail(f"exporter failed ({r.returncode}):\nstdout: {r.stdout}\nstderr: {r.stderr}")
        return r

    def standard_args(self, spec, ckpt, dino=None, out="bundle", extra=()):
        hydra = self.write("hydra.yaml", spec.hydra_text())
        args = ["--checkpoint", ckpt, "--hydra", hydra, "--out", os.path.join(self.dir, out)]
        if dino is not None:
            args += ["--dino-weights", dino]
        if spec.encoder_name.startswith(("dino_vitt", "dinov2_vitt")):
            args += ["--encoder-heads", spec.enc_heads]
        return args + list(extra)

    def engine_inspect(self, bundle):
        if not ENGINE:
            self.skipTest("no --engine given")  # pragma: no cover
        r = subprocess.run([ENGINE, "inspect", bundle], capture_output=True, text=True, timeout=300)
        self.assertEqual(r.returncode, 0, f"sparseplan-engine inspect {bundle} failed:\n{r.stdout}\n{r.stderr}")
        return json.loads(r.stdout)

    def check_bundle(self, bundle, spec, sources, dtype="F32"):
        """Names (in order), shapes and values of the exported bundle; then loads it in the engine."""
        with open(os.path.join(bundle, "model.json")) as f:
            cfg = json.load(f)
        tensors, meta = st_io.load_file(os.path.join(bundle, "weights.safetensors"))
        self.assertEqual(list(tensors), expected_names(spec))
        with open(os.path.join(bundle, "weights.safetensors"), "rb") as f:
            n = int.from_bytes(f.read(8), "little")
            header = json.loads(f.read(n))
        self.assertTrue(all(v["dtype"] == dtype for k, v in header.items() if k != "__metadata__"))
        for name, arr in tensors.items():
            src = sources[name].detach().float().numpy()
            self.assertEqual(arr.shape, src.shape, name)
            if dtype == "F32":
                np.testing.assert_array_equal(arr, src, err_msg=name)
            elif dtype == "F16":
                np.testing.assert_array_equal(arr, src.astype(np.float16).astype(np.float32), err_msg=name)
            else:
                np.testing.assert_allclose(arr, src, rtol=1 / 128, atol=1e-30, err_msg=name)
        e, p = cfg["encoder"], cfg["predictor"]
        self.assertEqual(cfg["format"], "sparseplan.bundle/1")
        self.assertEqual(cfg["weights"], "weights.safetensors")
        self.assertEqual(e["variant"], "dinov2" if spec.dinov2 else "dino_v1")
        self.assertEqual((e["image_size"], e["patch_size"], e["width"], e["depth"], e["heads"], e["mlp_width"],
                          e["pos_embed_grid"]),
                         (spec.G * spec.patch, spec.patch, spec.E, spec.enc_depth, spec.enc_heads, spec.enc_mlp,
                          spec.grid))
        self.assertEqual(e["interpolate_offset"], 0.1)
        self.assertEqual(e["pixel_mean"], [0.5] * 3)
        self.assertEqual(e["pixel_std"], [0.5] * 3)
        self.assertAlmostEqual(e["layer_norm_eps"], 1e-6)
        self.assertEqual(p.get("visual_tokens", "patch"), spec.visual_tokens)
        self.assertEqual((p["depth"], p["heads"], p["dim_head"], p["mlp_width"], p["num_hist"], p["pos_embedding"]),
                         (spec.pred_depth, spec.pred_heads, spec.dim_head, spec.pred_mlp, spec.num_hist,
                          "frame" if spec.frame_pos else "spatiotemporal"))
        self.assertAlmostEqual(p["layer_norm_eps"], 1e-5)
        a, q = cfg["action"], cfg["proprio"]
        self.assertEqual((a["dim"], a["frameskip"], a["emb_dim"]), (spec.action_dim, spec.frameskip, spec.action_emb))
        self.assertEqual((q["dim"], q["emb_dim"]), (spec.proprio_dim, spec.proprio_emb))
        for k in ("mean", "std", "low", "high"):
            self.assertEqual(len(a[k]), spec.action_dim)
        for k in ("mean", "std"):
            self.assertEqual(len(q[k]), spec.proprio_dim)
        if spec.visual_tokens == "cls" and not engine_knows_cls_tokens():
            return cfg, meta  # pragma: no cover (an engine from before predictor.visual_tokens)
        inspected = self.engine_inspect(bundle)
        self.assertEqual(inspected["encoder"]["width"], spec.E)
        self.assertEqual(inspected["predictor"].get("visual_tokens", "patch"), spec.visual_tokens)
        self.assertEqual(inspected["predictor"]["pos_embedding"], p["pos_embedding"])
        return cfg, meta

    @staticmethod
    def sources(spec, dino, pred, act, pro):
        out = {f"encoder.{k}": v for k, v in dino.items()}
        out.update({f"predictor.{k}": v for k, v in pred.items()})
        out.update({f"action_encoder.{k}": v for k, v in act.items()})
        out.update({f"proprio_encoder.{k}": v for k, v in pro.items()})
        return out

    # -- exports that must work -----------------------------------------------------------------------------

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

    # -- errors ---------------------------------------------------------------------------------------------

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


class HydraParserTest(unittest.TestCase):
    def test_minimal_parser_matches_pyyaml(self):
        text = Spec().hydra_text()
        minimal = hydra_config.parse_minimal_yaml(text)
        try:
            import yaml
        except ImportError:  # pragma: no cover
            yaml = None
        if yaml is not None:
            self.assertEqual(minimal, yaml.safe_load(text))
        self.assertEqual(minimal["predictor"]["mlp_dim"], 64)
        self.assertEqual(minimal["env"]["args"], {})
        self.assertEqual(minimal["env"]["dataset"]["n_rollout"], None)
        self.assertEqual(minimal["defaults"], ["_self_", {"env": "point_maze"}, {"encoder": "dino"}])
        self.assertEqual(minimal["saved_folder"], "/checkpoint/outputs/point_maze")

    def test_interpolation_resolved(self):
        path = os.path.join(tempfile.mkdtemp(), "hydra.yaml")
        with open(path, "w") as f:
            f.write(Spec().hydra_text())
        for force in (False, True):
            cfg = hydra_config.load_hydra(path, force_minimal=force)
            self.assertEqual(cfg["model"]["num_hist"], 3)
            self.assertEqual(cfg["model"]["image_size"], 64)
            self.assertEqual(cfg["env"]["dataset"]["data_path"], "${oc.env:DATASET_DIR}/point_maze")
        shutil.rmtree(os.path.dirname(path))


if __name__ == "__main__":
    unittest.main(verbosity=2)
