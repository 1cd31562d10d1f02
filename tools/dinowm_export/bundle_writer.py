"""The bundle side: the tensors a bundle holds (the contract, mirroring core/io/model_bundle.cc BindSlots),
gathering them from the loaded weights with every missing / misshapen / unexpected one reported, and
writing model.json + weights.safetensors."""

import json
import os
import re

import numpy as np

import st_io

def expected_tensors(cfg, pos_rows=None, inner=None):
    """name -> shape of every bundle tensor, in the engine's order. pos_rows / inner override the values
    the config implies (used to check tensors against the shapes themselves once a hydra.yaml conflict has
    already been reported, so one conflict is not repeated for every layer)."""
    e, p = cfg["encoder"], cfg["predictor"]
    E, ps, g, mlp = e["width"], e["patch_size"], e["pos_embed_grid"], e["mlp_width"]
    out = {"encoder.cls_token": (1, 1, E), "encoder.pos_embed": (1, 1 + g * g, E),
           "encoder.patch_embed.proj.weight": (E, 3, ps, ps), "encoder.patch_embed.proj.bias": (E,)}
    for i in range(e["depth"]):
        b = f"encoder.blocks.{i}"
        out.update({f"{b}.norm1.weight": (E,), f"{b}.norm1.bias": (E,),
                    f"{b}.attn.qkv.weight": (3 * E, E), f"{b}.attn.qkv.bias": (3 * E,),
                    f"{b}.attn.proj.weight": (E, E), f"{b}.attn.proj.bias": (E,)})
        if e["variant"] == "dinov2":
            out.update({f"{b}.ls1.gamma": (E,), f"{b}.ls2.gamma": (E,)})
        out.update({f"{b}.norm2.weight": (E,), f"{b}.norm2.bias": (E,),
                    f"{b}.mlp.fc1.weight": (mlp, E), f"{b}.mlp.fc1.bias": (mlp,),
                    f"{b}.mlp.fc2.weight": (E, mlp), f"{b}.mlp.fc2.bias": (E,)})
    out.update({"encoder.norm.weight": (E,), "encoder.norm.bias": (E,)})
    G = e["image_size"] // ps
    P = 1 if p.get("visual_tokens") == "cls" else G * G  # T: the predictor's tokens per frame
    D = E + cfg["proprio"]["emb_dim"] + cfg["action"]["emb_dim"]
    inner = inner or p["heads"] * p["dim_head"]
    rows = pos_rows or (p["num_hist"] * P if p["pos_embedding"] == "spatiotemporal" else p["num_hist"])
    out["predictor.pos_embedding"] = (1, rows, D)
    for i in range(p["depth"]):
        l = f"predictor.transformer.layers.{i}"
        out.update({f"{l}.0.norm.weight": (D,), f"{l}.0.norm.bias": (D,),
                    f"{l}.0.to_qkv.weight": (3 * inner, D),
                    f"{l}.0.to_out.0.weight": (D, inner), f"{l}.0.to_out.0.bias": (D,),
                    f"{l}.1.net.0.weight": (D,), f"{l}.1.net.0.bias": (D,),
                    f"{l}.1.net.1.weight": (p["mlp_width"], D), f"{l}.1.net.1.bias": (p["mlp_width"],),
                    f"{l}.1.net.4.weight": (D, p["mlp_width"]), f"{l}.1.net.4.bias": (D,)})
    out.update({"predictor.transformer.norm.weight": (D,), "predictor.transformer.norm.bias": (D,)})
    a, pr = cfg["action"], cfg["proprio"]
    out.update({"action_encoder.patch_embed.weight": (a["emb_dim"], cfg["action"]["frameskip"] * a["dim"], 1),
                "action_encoder.patch_embed.bias": (a["emb_dim"],),
                "proprio_encoder.patch_embed.weight": (pr["emb_dim"], pr["dim"], 1),
                "proprio_encoder.patch_embed.bias": (pr["emb_dim"],)})
    return out


def collect_tensors(config, enc, sd, enc_source, problems, shape_rows, shape_inner):
    """The bundle's tensors (name -> float32 array) in contract order, and the names of the dropped ones.
    enc: the encoder's ViT state_dict (no prefix); sd: the flattened checkpoint. Appends to `problems`."""
    import torch

    # Gather the tensors in contract order; report every missing / misshapen / unexpected one.
    available = {f"encoder.{k}": v for k, v in enc.items()}
    available.update({k: v for k, v in sd.items() if not k.startswith("encoder.")})
    expected = expected_tensors(config)
    if problems:  # already reported conflicts: check the remaining tensors against the shapes themselves
        expected = expected_tensors(config, pos_rows=shape_rows, inner=shape_inner)
    dropped, out = [], {}
    for name, shape in expected.items():
        t = available.get(name)
        if t is None:
            problems.append(f"{name}: missing (expected shape {shape})")
            continue
        got = tuple(int(s) for s in t.shape)
        if got != shape:
            problems.append(f"{name}: shape {got}, expected {shape}")
            continue
        arr = t.detach().to(torch.float32).cpu().numpy()
        if not np.isfinite(arr).all():
            problems.append(f"{name}: contains NaN or Inf")
        out[name] = arr
    for name in sorted(set(available) - set(expected)):
        if (name.startswith("decoder.") or name in ("encoder.mask_token",) or name.startswith("encoder.head.")
                or re.match(r"^predictor\.transformer\.layers\.\d+\.0\.bias$", name)):  # the mask buffer
            dropped.append(name)
        elif name.startswith("encoder.") and enc_source != "checkpoint":
            problems.append(f"DINO weights: unexpected tensor {name[len('encoder.'):]} "
                            f"{tuple(available[name].shape)}")
        else:
            problems.append(f"{name}: unexpected tensor {tuple(available[name].shape)} (not part of the "
                            f"DINO-WM layout the engine runs)")
    return out, dropped


def write_bundle(out_dir, config, tensors, dtype, meta):
    """Writes out_dir/weights.safetensors (through a temporary file) and out_dir/model.json."""
    os.makedirs(out_dir, exist_ok=True)
    st_dtype = {"f32": "F32", "f16": "F16", "bf16": "BF16"}[dtype]
    tmp = os.path.join(out_dir, "weights.safetensors.tmp")
    st_io.save_file(tmp, tensors, dtype=st_dtype, metadata=meta)
    os.replace(tmp, os.path.join(out_dir, "weights.safetensors"))
    with open(os.path.join(out_dir, "model.json"), "w", encoding="utf-8") as f:
        json.dump(config, f, indent=2)
        f.write("\n")
