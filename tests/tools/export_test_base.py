"""What the exporter tests share: the paths, the --engine argument, and ExportTestCase (a scratch folder
per test, running the exporter, and checking an exported bundle against its sources and in the engine).

Importing this module removes `--engine PATH` from sys.argv (before unittest parses it) and puts
tools/dinowm_export on sys.path.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest
import zlib

import numpy as np
import torch

from dinowm_synthetic import expected_names

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
EXPORT_DIR = os.path.join(ROOT, "tools", "dinowm_export")
EXPORTER = os.path.join(EXPORT_DIR, "export_dinowm.py")
FAKE_CODE = os.path.join(HERE, "fake_dinowm")
sys.path.insert(0, EXPORT_DIR)

import st_io  # noqa: E402

ENGINE = os.environ.get("SPARSEPLAN_ENGINE")
if "--engine" in sys.argv:
    i = sys.argv.index("--engine")
    ENGINE = sys.argv[i + 1]
    del sys.argv[i:i + 2]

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


class ExportTestCase(unittest.TestCase):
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
