#!/usr/bin/python3
"""Writes a random-weight model bundle and the reference cases the C++ engine tests compare against.

  /usr/bin/python3 tests/reference/make_reference.py --preset tiny --out /tmp/ref_tiny [--seed 0]

Output: OUT/bundle/model.json, OUT/bundle/weights.safetensors and (unless --bundle-only, implied for the
"dinowm" preset) OUT/cases.safetensors with inputs and expected outputs (float32; indices/groups I64,
frames U8). Tensor names: enc.*, enc_resize.*, pred.f{f}.{full,half,grouped}.*, roll.f0_{1,hist}_{full,half}.*,
cem.*, rng.check, rng.normal (see make_cases()). --fp16 / --weights-dtype store F16 / BF16 weights; the expected
outputs then come from the rounded weights.
"""

import argparse
import copy
import json
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import reference_model as rm  # noqa: E402
from safetensors_io import save_file  # noqa: E402

_TINY = {
    "format": "sparseplan.bundle/1",
    "name": "tiny",
    "weights": "weights.safetensors",
    "encoder": {"variant": "dino_v1", "image_size": 32, "patch_size": 8, "width": 32, "depth": 2, "heads": 2,
                "mlp_width": 64, "layer_norm_eps": 1e-6, "pos_embed_grid": 4, "interpolate_offset": 0.1,
                # Distinct per-channel statistics so channel-order bugs show up (DINO-WM uses 0.5 / 0.5).
                "pixel_mean": [0.5, 0.45, 0.4], "pixel_std": [0.5, 0.55, 0.6]},
    "predictor": {"depth": 2, "heads": 4, "dim_head": 8, "mlp_width": 96, "layer_norm_eps": 1e-5,
                  "pos_embedding": "spatiotemporal", "num_hist": 3},
    "action": {"dim": 2, "frameskip": 5, "emb_dim": 10, "mean": [0.1, -0.2], "std": [0.5, 0.8],
               "low": [-1.0, -1.0], "high": [1.0, 1.0]},
    "proprio": {"dim": 4, "emb_dim": 10, "mean": [0.0, 0.1, 0.2, 0.3], "std": [1.0, 2.0, 0.5, 1.5]},
    "objective": {"alpha": 0.7},
}


def _preset(name):
    cfg = copy.deepcopy(_TINY)
    cfg["name"] = name
    if name == "tiny":
        return cfg
    if name == "tiny_dinov2":
        cfg["encoder"].update({"variant": "dinov2", "image_size": 28, "patch_size": 7, "pos_embed_grid": 6,
                               "interpolate_offset": 0.1})
        cfg["predictor"]["pos_embedding"] = "frame"
        cfg["objective"]["alpha"] = 1.3
        return cfg
    if name == "dinowm":
        cfg["encoder"] = {"variant": "dino_v1", "image_size": 224, "patch_size": 16, "width": 384, "depth": 1,
                          "heads": 6, "mlp_width": 1536, "layer_norm_eps": 1e-6, "pos_embed_grid": 14,
                          "interpolate_offset": 0.1, "pixel_mean": [0.5, 0.5, 0.5], "pixel_std": [0.5, 0.5, 0.5]}
        cfg["predictor"] = {"depth": 6, "heads": 16, "dim_head": 64, "mlp_width": 2048, "layer_norm_eps": 1e-5,
                            "pos_embedding": "spatiotemporal", "num_hist": 3}
        cfg["action"].update({"mean": [0.0, 0.0], "std": [1.0, 1.0]})
        cfg["proprio"].update({"mean": [0.0] * 4, "std": [1.0] * 4})
        cfg["objective"]["alpha"] = 1.0
        return cfg
    raise SystemExit(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}")


PRESETS = ("tiny", "tiny_dinov2", "dinowm")


def init_weights(model, seed):
    """Random weights that keep activations O(1) so a bug anywhere changes the outputs visibly."""
    torch.manual_seed(seed)
    with torch.no_grad():
        for name, p in model.named_parameters():
            leaf = name.rsplit(".", 1)[-1]
            if leaf == "gamma":  # LayerScale
                p.copy_(0.5 + 0.1 * torch.randn_like(p))
            elif leaf == "bias":
                p.copy_(0.1 * torch.randn_like(p))
            elif p.dim() == 1:  # LayerNorm weight
                p.copy_(1.0 + 0.1 * torch.randn_like(p))
            elif name in ("encoder.pos_embed", "predictor.pos_embedding"):
                p.copy_(0.2 * torch.randn_like(p))
            elif name == "encoder.cls_token":
                p.copy_(0.5 * torch.randn_like(p))
            else:  # Linear / Conv weights: std 1/sqrt(fan_in)
                fan_in = int(np.prod(p.shape[1:]))
                p.copy_(torch.randn_like(p) / np.sqrt(fan_in))


def write_bundle(model, cfg, out_dir, weights_dtype="F32"):
    """Writes out_dir/model.json + weights; with F16/BF16 the model's weights are rounded in place first."""
    os.makedirs(out_dir, exist_ok=True)
    sd = model.state_dict()
    if weights_dtype != "F32":
        with torch.no_grad():
            for p in model.parameters():
                p.copy_(p.half().float() if weights_dtype == "F16" else p.bfloat16().float())
        sd = model.state_dict()
    save_file(os.path.join(out_dir, cfg["weights"]), {k: v.float().numpy() for k, v in sd.items()},
              metadata={"format": "pt", "generator": "tests/reference/make_reference.py"},
              dtypes={k: weights_dtype for k in sd} if weights_dtype != "F32" else None)
    with open(os.path.join(out_dir, "model.json"), "w") as f:
        json.dump(cfg, f, indent=2)
        f.write("\n")


def _np(t):
    return t.detach().cpu().numpy()


def make_cases(model, cfg, seed):
    """Inputs and expected outputs (names as in the task brief / tests/reference docs)."""
    d = model.dims
    P, E, D, W = d["P"], d["E"], d["D"], d["act_in"]
    pd, nh = cfg["proprio"]["dim"], cfg["predictor"]["num_hist"]
    isz = cfg["encoder"]["image_size"]
    g = torch.Generator().manual_seed(seed + 1)
    rn = lambda *shape: torch.randn(*shape, generator=g)  # noqa: E731
    c, meta = {}, {"preset": cfg["name"], "seed": str(seed)}

    frames = torch.randint(0, 256, (3, isz, isz, 3), generator=g, dtype=torch.uint8)
    tok, cls, attn = model.encode_frames(frames.numpy())
    c.update({"enc.frames": frames.numpy(), "enc.patch_tokens": _np(tok), "enc.cls": _np(cls),
              "enc.cls_attn": _np(attn)})
    frames = torch.randint(0, 256, (2, isz + 13, isz + 5, 3), generator=g, dtype=torch.uint8)
    c.update({"enc_resize.frames": frames.numpy(), "enc_resize.patch_tokens": _np(model.encode_frames(frames)[0])})

    for f in range(1, nh + 1):
        for subset in ("full", "half"):
            idx = list(range(P)) if subset == "full" else rm.random_subset(rm.Rng(100 + f), P, P // 2)
            x = rn(2, f * len(idx), D)
            pre = f"pred.f{f}.{subset}."
            c[pre + "indices"] = np.array(idx, np.int64)
            c[pre + "input"], c[pre + "output"] = _np(x), _np(model.predictor(x, idx))
    for f in range(1, nh + 1):
        groups = torch.randint(0, 2, (P,), generator=g)
        if groups.min() == groups.max():
            groups[0] = 1 - groups[0]
        x = rn(2, f * P, D)
        pre = f"pred.f{f}.grouped."
        c[pre + "groups"], c[pre + "input"] = _np(groups).astype(np.int64), _np(x)
        c[pre + "output"] = _np(model.predictor(x, list(range(P)), groups))

    k, h = 6, 5
    meta.update({"roll.K": str(k), "roll.H": str(h)})
    cem_inputs = None
    for f0 in sorted({1, nh}):
        hv, hp, ha = rn(f0, P, E), rn(f0, pd), rn(f0 - 1, W)
        cand, gv, gp = rn(k, h, W), rn(P, E), rn(pd)
        tag = "1" if f0 == 1 else "hist"
        for subset in ("full", "half"):
            idx = list(range(P)) if subset == "full" else rm.random_subset(rm.Rng(200 + f0), P, P // 2)
            costs, final = rm.rollout(model, hv, hp, ha, cand, gv, gp, idx)
            pre = f"roll.f0_{tag}_{subset}."
            c.update({pre + "hist_visual": _np(hv), pre + "hist_proprio": _np(hp), pre + "hist_actions": _np(ha),
                      pre + "candidates": _np(cand), pre + "goal_visual": _np(gv), pre + "goal_proprio": _np(gp),
                      pre + "indices": np.array(idx, np.int64), pre + "costs": _np(costs),
                      pre + "final": _np(final)})
            if f0 == 1 and subset == "half":
                cem_inputs = (hv, hp, ha, gv, gp, idx)
    if nh == 1:  # f0_1 and f0_hist coincide; keep the names the tests expect
        for key in [n for n in c if n.startswith("roll.f0_1_")]:
            c[key.replace("roll.f0_1_", "roll.f0_hist_")] = c[key]

    params = {"horizon": 3, "samples": 16, "topk": 4, "iterations": 3, "init_sigma": 1.0, "seed": 7}
    lo, hi = rm.normalized_action_bounds(cfg)
    hv, hp, ha, gv, gp, idx = cem_inputs
    mu, sigma, it_costs = rm.cem(model, hv, hp, ha, gv, gp, idx, lo=lo, hi=hi, **params)
    c.update({"cem.hist_visual": _np(hv), "cem.hist_proprio": _np(hp), "cem.hist_actions": _np(ha),
              "cem.goal_visual": _np(gv), "cem.goal_proprio": _np(gp), "cem.indices": np.array(idx, np.int64),
              "cem.lo": lo, "cem.hi": hi, "cem.mean": mu, "cem.sigma": sigma, "cem.iter_costs": it_costs})
    meta.update({f"cem.{kk}": repr(v) for kk, v in params.items()})
    srt = np.sort(it_costs, axis=1)
    meta["cem.min_rank_gap"] = repr(float(np.min(srt[:, 1:] - srt[:, :-1])))  # any two costs
    k_ = params["topk"]  # the gap that decides the elite set
    meta["cem.topk_boundary_gap"] = repr(float(np.min(srt[:, k_] - srt[:, k_ - 1])))

    r = rm.Rng(12345)
    c["rng.check"] = np.array([r.next() for _ in range(8)], np.uint64).view(np.int64)
    r = rm.Rng(12345)
    c["rng.normal"] = np.array([r.normal() for _ in range(8)], np.float64)
    for name, v in c.items():
        if v.dtype.kind == "f" and v.dtype != np.float64:
            c[name] = v.astype(np.float32)
    return c, meta


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", required=True, choices=PRESETS)
    ap.add_argument("--out", required=True, help="output folder (bundle/ and cases.safetensors)")
    ap.add_argument("--seed", type=int, default=0, help="torch.manual_seed for the weights (inputs: seed+1)")
    ap.add_argument("--bundle-only", action="store_true", help="write only the bundle (implied for dinowm)")
    ap.add_argument("--fp16", action="store_true", help="store weights as F16 (= --weights-dtype F16)")
    ap.add_argument("--weights-dtype", choices=("F32", "F16", "BF16"), default="F32",
                    help="stored weight dtype; expected outputs use the rounded weights")
    args = ap.parse_args(argv)
    wdt = "F16" if args.fp16 else args.weights_dtype
    cfg = _preset(args.preset)
    torch.set_num_threads(max(1, min(4, os.cpu_count() or 1)))
    model = rm.WorldModel(cfg).eval()
    init_weights(model, args.seed)
    write_bundle(model, cfg, os.path.join(args.out, "bundle"), wdt)
    if args.bundle_only or args.preset == "dinowm":
        print(f"wrote {args.out}/bundle ({wdt})")
        return 0
    with torch.no_grad():
        cases, meta = make_cases(model, cfg, args.seed)
    meta["weights_dtype"] = wdt
    save_file(os.path.join(args.out, "cases.safetensors"), cases, metadata=meta)
    print(f"wrote {args.out}/bundle ({wdt}) and {args.out}/cases.safetensors ({len(cases)} tensors)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
