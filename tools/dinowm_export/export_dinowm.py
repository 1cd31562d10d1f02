#!/usr/bin/python3
"""Exports a DINO-WM / Sparse Imagination checkpoint to a sparseplan bundle (docs/BUNDLE.md).

Inputs: the run's checkpoint (checkpoints/model_latest.pth: a torch.save'd dict whose values are pickled
modules, or plain state_dicts), the run's hydra.yaml, and the DINO / DINOv2 backbone weights (not inside
DINO-WM checkpoints). Output: DIR/model.json and DIR/weights.safetensors.

Every architecture number is read from the tensor shapes and cross-checked against hydra.yaml; all
problems are reported together and nothing is written when there is any. Run with --help for the flags.
"""

import argparse
import json
import math
import os
import re
import sys
import types

_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)

import numpy as np  # noqa: E402

import hydra_config  # noqa: E402
import st_io  # noqa: E402

COMPONENTS = ("encoder", "predictor", "proprio_encoder", "action_encoder", "decoder")
# Standard widths and head counts of the DINO / DINOv2 ViT sizes (head dim 64 throughout).
VIT_SIZES = {"s": (384, 6), "b": (768, 12), "l": (1024, 16), "g": (1536, 24)}
# DINO-WM sizes the encoder input as (img_size // 16) * patch_size (16 = its VQ-VAE decoder's scale),
# which gives 224 for ViT-S/16 and 196 for DINOv2 ViT-S/14.
DECODER_SCALE = 16


class ExportError(Exception):
    """A problem that stops the export; `problems` lists all of them."""

    def __init__(self, problems):
        self.problems = list(problems)
        super().__init__("; ".join(self.problems))


def warn(msg):
    print(f"warning: {msg}", file=sys.stderr)


# ---------------------------------------------------------------------------------------------------------
# Loading checkpoints


class _StubModules:
    """Stand-ins for Python modules a checkpoint's pickles name but that cannot be imported: each is a
    package whose every attribute is a generic nn.Module subclass. Unpickled objects of those classes keep
    their parameters, buffers and submodules, so state_dict() works. Removed from sys.modules afterwards.
    (torch 1.13's torch.load ignores its pickle_module argument, hence sys.modules rather than a custom
    Unpickler.)"""

    def __init__(self):
        import torch

        class _Stub(torch.nn.Module):
            def __init__(self, *args, **kwargs):  # reached when a pickle reconstructs by calling the class
                super().__init__()

            def __setstate__(self, state):
                if isinstance(state, dict):
                    torch.nn.Module.__setstate__(self, state)
                else:
                    torch.nn.Module.__init__(self)
                    self._stub_state = state

        self._base = _Stub
        self.names = []
        self.classes = set()

    def add(self, name):
        mod = types.ModuleType(name)
        mod.__path__ = []  # a package, so that 'models.vit' is looked up (and stubbed) in turn
        classes = {}

        def getattr_(attr, _mod=name):
            if attr.startswith("__"):
                raise AttributeError(attr)
            if attr not in classes:
                classes[attr] = type(attr, (self._base,), {"__module__": _mod})
                self.classes.add(f"{_mod}.{attr}")
            return classes[attr]

        mod.__getattr__ = getattr_
        sys.modules[name] = mod
        self.names.append(name)

    def remove(self):
        for n in self.names:
            sys.modules.pop(n, None)


def torch_load(path, what):
    """torch.load on CPU; when pickled classes' modules cannot be imported, retries with stand-ins."""
    import torch

    if path.endswith(".safetensors"):
        arrays, _ = st_io.load_file(path)
        return {k: torch.from_numpy(v) for k, v in arrays.items()}
    stubs, first_error = None, None
    try:
        for _ in range(64):
            try:
                obj = torch.load(path, map_location="cpu")
                break
            except ModuleNotFoundError as e:
                if not e.name or (stubs and e.name in stubs.names):
                    raise
                first_error = first_error or e
                stubs = stubs or _StubModules()
                stubs.add(e.name)
        else:
            raise ExportError([f"{what} {path}: too many missing modules ({first_error})"])
    except (ImportError, AttributeError) as e:
        raise ExportError([f"{what} {path}: cannot unpickle: {type(e).__name__}: {e}. Pass --code-path with "
                           f"the original code (the DINO-WM checkout) on it"])
    except ExportError:
        raise
    except Exception as e:  # noqa: BLE001
        raise ExportError([f"{what} {path}: cannot load: {type(e).__name__}: {e}"])
    finally:
        if stubs:
            stubs.remove()
    if stubs:
        warn(f"{what} {path}: {first_error}; loaded the objects of {', '.join(sorted(stubs.classes))} as "
             f"generic modules (parameters only). Pass --code-path DIR (the DINO-WM checkout) to unpickle "
             f"with the original classes.")
    return obj


def _is_tensor(x):
    import torch

    return isinstance(x, torch.Tensor)


def _is_module(x):
    import torch

    return isinstance(x, torch.nn.Module)


def _is_tensor_dict(x):
    return isinstance(x, dict) and len(x) > 0 and all(_is_tensor(v) for v in x.values())


def _module_hints(prefix, module, hints):
    """Reads architecture attributes that shapes cannot give (head counts, LayerNorm eps) from a module."""
    import torch

    for _, m in module.named_modules():
        if isinstance(m, torch.nn.LayerNorm):
            hints.setdefault(f"eps:{prefix}", float(m.eps))
        if hasattr(m, "to_qkv") and isinstance(getattr(m, "heads", None), int):
            hints.setdefault("predictor.heads", m.heads)
            scale = getattr(m, "scale", None)
            if isinstance(scale, float) and scale > 0:
                hints.setdefault("predictor.dim_head", int(round(scale ** -2)))
        if hasattr(m, "qkv") and isinstance(getattr(m, "num_heads", None), int):
            hints.setdefault("encoder.heads", m.num_heads)


def flatten_checkpoint(obj, hints, notes):
    """Any supported checkpoint form -> flat dict of 'component.name' -> tensor."""
    flat = {}
    if _is_module(obj):
        _module_hints("model", obj, hints)
        obj = obj.state_dict()
    if not isinstance(obj, dict):
        raise ExportError([f"checkpoint: expected a dict or a module, got {type(obj).__name__}"])
    if not any(c in obj for c in COMPONENTS) and not any(_is_tensor(v) for v in obj.values()):
        for wrapper in ("state_dict", "model", "world_model"):
            if isinstance(obj.get(wrapper), dict) or _is_module(obj.get(wrapper)):
                return flatten_checkpoint(obj[wrapper], hints, notes)
    for key, value in obj.items():
        if _is_tensor(value):
            flat[str(key)] = value
            continue
        comp = str(key)
        if comp in COMPONENTS:
            if _is_module(value):
                _module_hints(comp, value, hints)
                value = value.state_dict()
            if isinstance(value, dict):
                for k, v in value.items():
                    if _is_tensor(v):
                        flat[f"{comp}.{k}"] = v
                continue
            notes.append(f"checkpoint['{comp}'] is a {type(value).__name__}; ignored")
        elif _is_module(value) or _is_tensor_dict(value):
            notes.append(f"checkpoint['{comp}'] ignored (not one of {', '.join(COMPONENTS)})")
    # DataParallel / DDP wrappers.
    out = {}
    for k, v in flat.items():
        k = re.sub(r"(^|\.)module\.", r"\1", k)
        out[k] = v
    return out


def _strip_backbone_prefix(sd):
    """Finds the ViT inside a state_dict (keys '<prefix>cls_token') and returns it without the prefix."""
    prefixes = sorted({k[: -len("cls_token")] for k in sd if k.endswith("cls_token")}, key=len)
    if not prefixes:
        return None
    prefix = prefixes[0]
    return {k[len(prefix):]: v for k, v in sd.items() if k.startswith(prefix)}


def load_dino_weights(path, hints):
    obj = torch_load(path, "DINO weights")
    if _is_module(obj):
        _module_hints("encoder", obj, hints)
        obj = obj.state_dict()
    if isinstance(obj, dict) and not _is_tensor_dict(obj):
        for key in ("teacher", "model", "state_dict", "student"):  # DINO training checkpoints: the teacher
            if isinstance(obj.get(key), dict):
                obj = obj[key]
                break
    if not isinstance(obj, dict):
        raise ExportError([f"DINO weights {path}: expected a state_dict, got {type(obj).__name__}"])
    sd = _strip_backbone_prefix({str(k): v for k, v in obj.items() if _is_tensor(v)})
    if sd is None:
        raise ExportError([f"DINO weights {path}: no 'cls_token' tensor; not a DINO / DINOv2 ViT state_dict"])
    return sd


def _flatten_block_chunks(sd):
    """DINOv2 'block chunks' (blocks.<chunk>.<i>.*) -> blocks.<i>.*"""
    out = {}
    for k, v in sd.items():
        m = re.match(r"^blocks\.\d+\.(\d+)\.(.*)$", k)
        out[f"blocks.{m.group(1)}.{m.group(2)}" if m else k] = v
    return out


# ---------------------------------------------------------------------------------------------------------
# hydra.yaml


class Hydra:
    def __init__(self, cfg, path):
        self.cfg, self.path = cfg, path

    def get(self, *keys):
        """(value, key) of the first present key, or (None, None)."""
        for k in keys:
            v = hydra_config.lookup(self.cfg, k)
            if v is not None:
                return v, k
        return None, None

    def int(self, problems, *keys):
        v, k = self.get(*keys)
        if v is None:
            return None, None
        if isinstance(v, bool) or not (isinstance(v, int) or (isinstance(v, str) and re.match(r"^-?\d+$", v))):
            problems.append(f"hydra.yaml {k}: expected an integer, got {v!r}")
            return None, k
        return int(v), k


# ---------------------------------------------------------------------------------------------------------
# The bundle contract (mirrors core/io/model_bundle.cc BindSlots)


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


# ---------------------------------------------------------------------------------------------------------
# Inference and cross-checks


def _shape(sd, name):
    t = sd.get(name)
    return tuple(int(s) for s in t.shape) if t is not None else None


def _indices(sd, pattern):
    rx = re.compile(pattern)
    return sorted({int(m.group(1)) for k in sd for m in [rx.match(k)] if m})


def parse_encoder_name(name):
    """'dinov2_vits14' -> ('dinov2', 's', 14, registers?) or None."""
    m = re.match(r"^(dinov2|dino)_vit([a-z]+?)(\d+)(_reg\d*)?(_lc)?$", str(name))
    if not m:
        return None
    return ("dinov2" if m.group(1) == "dinov2" else "dino_v1"), m.group(2), int(m.group(3)), bool(m.group(4))


def infer_encoder(enc, hydra, args, hints, problems, notes):
    """enc: the ViT state_dict without prefix. Returns the encoder config dict (or None)."""
    name, name_key = hydra.get("encoder.name", "encoder_name")
    feature_key, fk_key = hydra.get("encoder.feature_key")
    visual_tokens = "patch"
    if feature_key == "x_norm_clstoken":  # DINO-WM's dino_cls encoder config: one CLS token per frame
        visual_tokens = "cls"
    elif feature_key is not None and feature_key != "x_norm_patchtokens":
        problems.append(f"hydra.yaml {fk_key} = {feature_key!r}: expected x_norm_patchtokens (patch tokens, "
                        f"the 'dino' encoder config) or x_norm_clstoken (the CLS token, 'dino_cls')")
    parsed = parse_encoder_name(name) if name is not None else None
    if name is not None and parsed is None:
        notes.append(f"hydra.yaml {name_key} = {name!r} is not a DINO / DINOv2 hub name; "
                     f"using the weights' layout only")
    elif name is None:
        notes.append("hydra.yaml has no encoder.name; the encoder variant comes from the weights")

    for bad, why in (("register_tokens", "DINOv2 register tokens (*_reg models)"),):
        if bad in enc:
            problems.append(f"DINO weights: {bad} present: {why} are not supported by the engine")
    if any(re.match(r"^blocks\.\d+\.mlp\.w12\.", k) for k in enc):
        problems.append("DINO weights: SwiGLU MLP (mlp.w12, DINOv2 ViT-g) is not supported by the engine")

    for req in ("cls_token", "pos_embed", "patch_embed.proj.weight", "blocks.0.attn.qkv.weight",
                "blocks.0.mlp.fc1.weight"):
        if req not in enc:
            problems.append(f"DINO weights: missing {req}")
    if problems and any(p.startswith("DINO weights: missing") for p in problems):
        return None

    cls = _shape(enc, "cls_token")
    E = cls[-1]
    qkv = _shape(enc, "blocks.0.attn.qkv.weight")
    if qkv != (3 * E, E):
        problems.append(f"DINO weights: blocks.0.attn.qkv.weight shape {qkv}, expected ({3 * E}, {E}) from "
                        f"cls_token width {E}")
    pw = _shape(enc, "patch_embed.proj.weight")
    if len(pw) != 4 or pw[2] != pw[3] or pw[1] != 3:
        problems.append(f"DINO weights: patch_embed.proj.weight shape {pw}, expected (E, 3, p, p)")
        return None
    patch = pw[2]
    depth_idx = _indices(enc, r"^blocks\.(\d+)\.")
    depth = len(depth_idx)
    if depth_idx != list(range(depth)):
        problems.append(f"DINO weights: block indices {depth_idx} are not 0..{depth - 1}")
    mlp = _shape(enc, "blocks.0.mlp.fc1.weight")[0]
    pos = _shape(enc, "pos_embed")
    g = int(round(math.sqrt(max(pos[1] - 1, 0))))
    if len(pos) != 3 or g * g + 1 != pos[1]:
        problems.append(f"DINO weights: pos_embed shape {pos} is not (1, 1 + g*g, E)")
    with_ls = [i for i in depth_idx if f"blocks.{i}.ls1.gamma" in enc]
    variant = "dinov2" if with_ls else "dino_v1"
    if with_ls and len(with_ls) != depth:
        problems.append(f"DINO weights: LayerScale (ls1.gamma) in blocks {with_ls} only")

    heads = args.encoder_heads or hints.get("encoder.heads")
    if parsed is not None:
        v_name, size, p_name, _ = parsed
        if v_name != variant:
            problems.append(f"hydra.yaml {name_key} = {name!r} names a {v_name} encoder but the DINO weights are "
                            f"{variant} ({'with' if with_ls else 'without'} LayerScale ls1/ls2)")
        if p_name != patch:
            problems.append(f"hydra.yaml {name_key} = {name!r} has patch size {p_name} but "
                            f"patch_embed.proj.weight {pw} has {patch}")
        if size in VIT_SIZES:
            w_std, h_std = VIT_SIZES[size]
            if w_std != E:
                problems.append(f"hydra.yaml {name_key} = {name!r} is width {w_std} but the DINO weights have "
                                f"width {E} (cls_token {cls})")
            elif heads is None:
                heads = h_std
    if heads is None:
        if E % 64 == 0:
            heads = E // 64
            notes.append(f"encoder heads {heads} assumed from width {E} / head dim 64 (set --encoder-heads)")
        else:
            problems.append(f"encoder heads unknown for width {E}: pass --encoder-heads")
            heads = 1
    if E % heads:
        problems.append(f"encoder width {E} is not a multiple of heads {heads}")

    img_size, img_key = hydra.int(problems, "img_size", "model.image_size", "env.img_size")
    if args.encoder_image_size:
        image_size = args.encoder_image_size
        if img_size is not None and (img_size // DECODER_SCALE) * patch != image_size:
            notes.append(f"--encoder-image-size {image_size} overrides DINO-WM's (img_size {img_size} // "
                         f"{DECODER_SCALE}) * patch {patch} = {(img_size // DECODER_SCALE) * patch}")
    elif img_size is not None:
        image_size = (img_size // DECODER_SCALE) * patch
        if image_size <= 0:
            problems.append(f"hydra.yaml {img_key} = {img_size} is smaller than {DECODER_SCALE}")
            image_size = patch
    else:
        image_size = 224 // DECODER_SCALE * patch
        notes.append(f"hydra.yaml has no img_size; assumed 224 -> encoder input {image_size}")

    eps = hints.get("eps:encoder", 1e-6)
    return {"variant": variant, "image_size": image_size, "patch_size": patch, "width": E, "depth": depth,
            "heads": heads, "mlp_width": mlp, "layer_norm_eps": eps, "pos_embed_grid": g,
            "interpolate_offset": 0.1, "pixel_mean": [0.5, 0.5, 0.5], "pixel_std": [0.5, 0.5, 0.5],
            "_visual_tokens": visual_tokens}


def _check_hydra(problems, hydra_value, hydra_key, shape_value, shape_desc):
    if hydra_value is not None and hydra_value != shape_value:
        problems.append(f"hydra.yaml {hydra_key} = {hydra_value} but {shape_desc} gives {shape_value}")


def infer_rest(sd, enc_cfg, hydra, args, hints, problems, notes):
    """Predictor, action and proprio configs from the checkpoint tensors, cross-checked with hydra.yaml."""
    pred = {k[len("predictor."):]: v for k, v in sd.items() if k.startswith("predictor.")}
    act = {k[len("action_encoder."):]: v for k, v in sd.items() if k.startswith("action_encoder.")}
    pro = {k[len("proprio_encoder."):]: v for k, v in sd.items() if k.startswith("proprio_encoder.")}
    found = sorted({k.split(".")[0] for k in sd})
    if not pred:
        problems.append(f"checkpoint has no predictor weights (found components: {', '.join(found) or 'none'}); "
                        f"DINO-WM saves 'predictor' only for runs with has_predictor / train_predictor")
    for comp, d in (("action_encoder", act), ("proprio_encoder", pro)):
        if not d:
            problems.append(f"checkpoint has no {comp} weights (found components: {', '.join(found) or 'none'})")

    concat_dim, cd_key = hydra.int(problems, "concat_dim")
    if concat_dim is not None and concat_dim != 1:
        problems.append(f"hydra.yaml {cd_key} = {concat_dim}: only concat_dim 1 (proprio and action embeddings "
                        f"concatenated to every patch token) is supported")
    for key in ("num_action_repeat", "num_proprio_repeat", "num_pred"):
        v, k = hydra.int(problems, key, f"model.{key}")
        if v is not None and v != 1:
            problems.append(f"hydra.yaml {k} = {v}: only 1 is supported")

    frameskip, fs_key = hydra.int(problems, "frameskip", "env.frameskip")
    num_hist, nh_key = hydra.int(problems, "num_hist", "model.num_hist")
    if frameskip is None:
        problems.append("hydra.yaml: missing frameskip (needed to split the action encoder's input)")
    if num_hist is None:
        problems.append("hydra.yaml: missing num_hist")

    def enc1d(name, d, hydra_emb_keys, hydra_dim_keys, what):
        w = _shape(d, "patch_embed.weight")
        b = _shape(d, "patch_embed.bias")
        if w is None:
            if d:
                problems.append(f"{name}.patch_embed.weight missing (keys: {', '.join(sorted(d))})")
            return None, (None, None)
        if len(w) != 3 or w[2] != 1:
            problems.append(f"{name}.patch_embed.weight shape {w}: expected (emb_dim, in, 1) (Conv1d, kernel 1)")
            return None, (None, None)
        if b != (w[0],):
            problems.append(f"{name}.patch_embed.bias shape {b}, expected ({w[0]},)")
        emb, ek = hydra.int(problems, *hydra_emb_keys)
        _check_hydra(problems, emb, ek, w[0], f"{name}.patch_embed.weight {w}")
        if emb is None:
            notes.append(f"hydra.yaml has no {hydra_emb_keys[0]}; {what} emb_dim {w[0]} from the weights")
        extra = sorted(set(d) - {"patch_embed.weight", "patch_embed.bias"})
        if extra:
            problems.append(f"{name}: unexpected tensors {', '.join(name + '.' + x for x in extra)}")
        dim, dk = hydra.int(problems, *hydra_dim_keys)
        return w, (dim, dk)

    aw, (a_dim_h, a_dim_k) = enc1d("action_encoder", act, ("action_emb_dim",),
                                   ("env.action_dim", "action_dim", "env.dataset.action_dim"), "action")
    qw, (p_dim_h, p_dim_k) = enc1d("proprio_encoder", pro, ("proprio_emb_dim",),
                                   ("env.proprio_dim", "proprio_dim", "env.dataset.proprio_dim"), "proprio")
    action = proprio = None
    if aw is not None and frameskip:
        fsA = aw[1]
        if fsA % frameskip:
            problems.append(f"action_encoder.patch_embed.weight {aw}: input {fsA} is not a multiple of "
                            f"hydra.yaml {fs_key} = {frameskip}")
        else:
            A = fsA // frameskip
            _check_hydra(problems, a_dim_h, a_dim_k, A, f"action_encoder.patch_embed.weight {aw} / frameskip "
                                                        f"{frameskip}")
            if a_dim_h is None:
                notes.append(f"action dim {A} = action_encoder input {fsA} / frameskip {frameskip}")
            action = {"dim": A, "frameskip": frameskip, "emb_dim": aw[0]}
    if qw is not None:
        _check_hydra(problems, p_dim_h, p_dim_k, qw[1], f"proprio_encoder.patch_embed.weight {qw}")
        proprio = {"dim": qw[1], "emb_dim": qw[0]}
    for what, c in (("action", action), ("proprio", proprio)):
        if c is not None and c["emb_dim"] > 64:
            problems.append(f"{what} emb_dim {c['emb_dim']} is larger than the engine's limit 64")

    predictor = None
    if pred and enc_cfg is not None:
        for req in ("pos_embedding", "transformer.layers.0.0.to_qkv.weight", "transformer.layers.0.0.to_out.0.weight",
                    "transformer.layers.0.1.net.1.weight", "transformer.norm.weight"):
            if req not in pred:
                problems.append(f"checkpoint: predictor.{req} missing (predictor keys start with: "
                                f"{', '.join(sorted(pred)[:5])})")
        if not any(p.startswith("checkpoint: predictor.") for p in problems):
            pos = _shape(pred, "pos_embedding")
            if len(pos) != 3 or pos[0] != 1:
                problems.append(f"predictor.pos_embedding shape {pos}: expected (1, rows, D)")
            D = pos[-1]
            qkv = _shape(pred, "transformer.layers.0.0.to_qkv.weight")
            inner3 = qkv[0]
            if inner3 % 3 or qkv[1] != D:
                problems.append(f"predictor.transformer.layers.0.0.to_qkv.weight shape {qkv}: expected "
                                f"(3*inner, {D}) for pos_embedding width {D}")
            inner = inner3 // 3
            if "transformer.layers.0.0.to_qkv.bias" in pred:
                problems.append("predictor to_qkv has a bias; the DINO-WM predictor (and the engine) has none")
            depth_idx = _indices(pred, r"^transformer\.layers\.(\d+)\.")
            depth = len(depth_idx)
            if depth_idx != list(range(depth)):
                problems.append(f"predictor: layer indices {depth_idx} are not 0..{depth - 1}")
            mlp = _shape(pred, "transformer.layers.0.1.net.1.weight")[0]
            h_depth, hd_key = hydra.int(problems, "predictor.depth")
            _check_hydra(problems, h_depth, hd_key, depth, "the checkpoint's predictor.transformer.layers count")
            h_mlp, hm_key = hydra.int(problems, "predictor.mlp_dim", "predictor.mlp_width")
            _check_hydra(problems, h_mlp, hm_key, mlp,
                         f"predictor.transformer.layers.0.1.net.1.weight {_shape(pred, 'transformer.layers.0.1.net.1.weight')}")
            h_heads, hh_key = hydra.int(problems, "predictor.heads")
            h_dh, hdh_key = hydra.int(problems, "predictor.dim_head")
            heads = h_heads if h_heads is not None else hints.get("predictor.heads")
            if heads is None:
                problems.append("predictor heads unknown: hydra.yaml has no predictor.heads")
                heads = 1
            elif h_heads is not None and "predictor.heads" in hints and hints["predictor.heads"] != h_heads:
                problems.append(f"hydra.yaml {hh_key} = {h_heads} but the pickled predictor module has heads "
                                f"{hints['predictor.heads']}")
            dim_head = h_dh if h_dh is not None else hints.get("predictor.dim_head")
            if dim_head is None:
                if inner % heads:
                    problems.append(f"predictor inner width {inner} (to_qkv {qkv}) is not a multiple of "
                                    f"hydra.yaml predictor.heads = {heads}")
                dim_head = max(inner // heads, 1)
                if dim_head != 64:
                    warn(f"hydra.yaml has no predictor.dim_head (DINO-WM's ViTPredictor default is 64); using "
                         f"to_qkv inner width {inner} / heads {heads} = {dim_head}. Check predictor.heads: a wrong "
                         f"head count loads but computes a different attention")
            if heads * dim_head != inner:
                src = f"hydra.yaml {hdh_key} = {h_dh}" if h_dh is not None else f"dim_head {dim_head}"
                problems.append(f"{src} and {hh_key or 'predictor.heads'} = {heads} give inner width "
                                f"{heads * dim_head} but predictor.transformer.layers.0.0.to_qkv.weight {qkv} "
                                f"gives {inner}")
            # Token width: visual | proprio emb | action emb.
            if proprio and action:
                want_D = enc_cfg["width"] + proprio["emb_dim"] + action["emb_dim"]
                if D != want_D:
                    problems.append(f"predictor.pos_embedding width {D} != encoder width {enc_cfg['width']} + "
                                    f"proprio emb {proprio['emb_dim']} + action emb {action['emb_dim']} = {want_D}")
            G = enc_cfg["image_size"] // enc_cfg["patch_size"]
            cls = enc_cfg["_visual_tokens"] == "cls"
            P = 1 if cls else G * G  # T: tokens per frame
            rows = pos[1] if len(pos) == 3 else -1
            variant = None
            if num_hist is not None:
                if rows == num_hist * P:
                    variant = "spatiotemporal"  # (for CLS models, T = 1, the same as "frame")
                elif rows == num_hist:
                    variant = "frame"
                elif cls:
                    problems.append(f"predictor.pos_embedding has {rows} rows but hydra.yaml {nh_key} = {num_hist} "
                                    f"with one CLS token per frame (encoder.feature_key x_norm_clstoken) needs "
                                    f"{num_hist}" + (f"; {rows} = {rows // (G * G)} x {G * G} patches: a patch-token "
                                                     f"model?" if rows % (G * G) == 0 else ""))
                else:
                    hint = f" (= {rows // P} x {P} patches)" if P and rows % P == 0 else ""
                    problems.append(f"predictor.pos_embedding has {rows} rows{hint} but hydra.yaml {nh_key} = "
                                    f"{num_hist} with {P} patches ({G}x{G}: encoder input {enc_cfg['image_size']} / "
                                    f"patch {enc_cfg['patch_size']}) needs {num_hist * P} (spatio-temporal) or "
                                    f"{num_hist} (frame)")
            predictor = {"depth": depth, "heads": heads, "dim_head": dim_head, "mlp_width": mlp,
                         "layer_norm_eps": hints.get("eps:predictor", 1e-5),
                         "pos_embedding": variant or "spatiotemporal", "num_hist": num_hist or 1,
                         "_rows": rows, "_inner": inner}
            if cls:
                predictor["visual_tokens"] = "cls"
    return predictor, action, proprio


def load_stats(path, action, proprio, args, problems):
    stats = {}
    if path:
        try:
            with open(path, "r", encoding="utf-8") as f:
                stats = json.load(f)
        except (OSError, ValueError) as e:
            problems.append(f"--dataset-stats {path}: {e}")
            stats = {}
    defaulted = []

    def field(group, key, n, default):
        node = stats.get(group) if isinstance(stats.get(group), dict) else {}
        v = node.get(key, stats.get(f"{group}_{key}"))
        if v is None:
            defaulted.append(f"{group}.{key}")
            return [float(default)] * n
        if isinstance(v, (int, float)):
            v = [v] * n
        if not isinstance(v, list) or len(v) != n or not all(isinstance(x, (int, float)) for x in v):
            problems.append(f"--dataset-stats {group}.{key}: expected {n} numbers, got {v!r}")
            return [float(default)] * n
        return [float(x) for x in v]

    lo, hi = args.action_bounds
    if action:
        n = action["dim"]
        action.update(mean=field("action", "mean", n, 0.0), std=field("action", "std", n, 1.0),
                      low=field("action", "low", n, lo), high=field("action", "high", n, hi))
        for i in range(n):
            if not action["std"][i] > 0:
                problems.append(f"--dataset-stats action.std[{i}] = {action['std'][i]}: must be > 0")
            if not action["low"][i] < action["high"][i]:
                problems.append(f"action.low[{i}] = {action['low'][i]} must be < high {action['high'][i]}")
    if proprio:
        n = proprio["dim"]
        proprio.update(mean=field("proprio", "mean", n, 0.0), std=field("proprio", "std", n, 1.0))
        for i in range(n):
            if not proprio["std"][i] > 0:
                problems.append(f"--dataset-stats proprio.std[{i}] = {proprio['std'][i]}: must be > 0")
    if defaulted and action and proprio:
        warn(f"no dataset statistics for {', '.join(defaulted)}: DINO-WM keeps normalization in the dataset, "
             f"not the checkpoint; using mean 0, std 1 and action bounds [{lo}, {hi}] (--action-bounds). "
             f"Pass --dataset-stats with the training dataset's action/proprio mean and std, or planning "
             f"will run on unnormalized values.")


# ---------------------------------------------------------------------------------------------------------


def export(args):
    import torch

    if args.code_path:
        for p in reversed(args.code_path):
            sys.path.insert(0, os.path.abspath(p))
    torch.set_grad_enabled(False)
    problems, notes, hints = [], [], {}

    try:
        cfg = hydra_config.load_hydra(args.hydra)
    except Exception as e:  # noqa: BLE001
        raise ExportError([f"--hydra {args.hydra}: cannot parse: {e}"])
    hydra = Hydra(cfg, args.hydra)

    ckpt = torch_load(args.checkpoint, "checkpoint")
    epoch = ckpt.get("epoch") if isinstance(ckpt, dict) else None
    sd = flatten_checkpoint(ckpt, hints, notes)

    # Encoder: the checkpoint's own (a run that trained the encoder) or --dino-weights.
    ckpt_enc = {k[len("encoder."):]: v for k, v in sd.items() if k.startswith("encoder.")}
    ckpt_enc = _strip_backbone_prefix(ckpt_enc) if ckpt_enc else None
    if ckpt_enc:
        enc = ckpt_enc
        if args.dino_weights:
            warn("the checkpoint holds its own encoder weights (trained with the model); they are used and "
                 "--dino-weights is ignored")
        enc_source = "checkpoint"
    elif args.dino_weights:
        enc = load_dino_weights(args.dino_weights, hints)
        enc_source = args.dino_weights
    else:
        raise ExportError(["the checkpoint has no encoder weights (DINO-WM does not save the frozen backbone): "
                           "pass --dino-weights with the DINO / DINOv2 state_dict (e.g. dino_deitsmall16_pretrain.pth "
                           "or dinov2_vits14_pretrain.pth)"])
    enc = _flatten_block_chunks(enc)

    enc_cfg = infer_encoder(enc, hydra, args, hints, problems, notes)
    predictor, action, proprio = infer_rest(sd, enc_cfg, hydra, args, hints, problems, notes)
    load_stats(args.dataset_stats, action, proprio, args, problems)
    if None in (enc_cfg, predictor, action, proprio):
        raise ExportError(problems or ["could not determine the architecture"])
    shape_rows, shape_inner = predictor.pop("_rows"), predictor.pop("_inner")
    enc_cfg.pop("_visual_tokens")

    config = {"format": "sparseplan.bundle/1", "name": args.name, "weights": "weights.safetensors",
              "encoder": enc_cfg, "predictor": predictor,
              "action": {k: action[k] for k in ("dim", "frameskip", "emb_dim", "mean", "std", "low", "high")},
              "proprio": {k: proprio[k] for k in ("dim", "emb_dim", "mean", "std")},
              "objective": {"alpha": args.alpha}}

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
    if problems:
        raise ExportError(problems)
    if args.dtype == "f16":
        big = [n for n, a in out.items() if np.abs(a).max(initial=0) > 65504]
        if big:
            raise ExportError([f"{n}: values exceed the float16 range; use --dtype f32 or bf16" for n in big])

    os.makedirs(args.out, exist_ok=True)
    meta = {"exporter": "tools/dinowm_export/export_dinowm.py", "checkpoint": os.path.basename(args.checkpoint),
            "encoder_source": os.path.basename(enc_source)}
    if epoch is not None:
        meta["epoch"] = epoch
    st_dtype = {"f32": "F32", "f16": "F16", "bf16": "BF16"}[args.dtype]
    tmp = os.path.join(args.out, "weights.safetensors.tmp")
    st_io.save_file(tmp, out, dtype=st_dtype, metadata=meta)
    os.replace(tmp, os.path.join(args.out, "weights.safetensors"))
    with open(os.path.join(args.out, "model.json"), "w", encoding="utf-8") as f:
        json.dump(config, f, indent=2)
        f.write("\n")

    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    e, p = enc_cfg, predictor
    G = e["image_size"] // e["patch_size"]
    print(f"wrote {args.out}: encoder {e['variant']} {e['image_size']}px/{e['patch_size']} ({G}x{G} = {G * G} "
          f"patches, pos grid {e['pos_embed_grid']}), width {e['width']}, depth {e['depth']}, heads {e['heads']}, "
          f"mlp {e['mlp_width']}; predictor depth {p['depth']}, {p['heads']} x {p['dim_head']}, mlp {p['mlp_width']}, "
          f"{p['pos_embedding']} pos, num_hist {p['num_hist']}, {p.get('visual_tokens', 'patch')} tokens; action {action['dim']} x frameskip "
          f"{action['frameskip']} -> {action['emb_dim']}; proprio {proprio['dim']} -> {proprio['emb_dim']}; "
          f"{len(out)} tensors ({args.dtype}), dropped {len(dropped)}")
    return config


def build_parser():
    ap = argparse.ArgumentParser(
        description="Export a DINO-WM / Sparse Imagination checkpoint (+ hydra.yaml + DINO weights) to a "
                    "sparseplan bundle (model.json + weights.safetensors, docs/BUNDLE.md).",
        epilog="Architecture numbers are read from the tensor shapes and cross-checked with hydra.yaml; every "
               "inconsistency is reported at once (exit status 2) and nothing is written.")
    ap.add_argument("--checkpoint", required=True,
                    help="checkpoints/model_latest.pth (dict of pickled modules, dict of state_dicts, or a flat "
                         "state_dict with component prefixes such as 'predictor.transformer...')")
    ap.add_argument("--hydra", required=True, help="the run's hydra.yaml (or .hydra/config.yaml)")
    ap.add_argument("--dino-weights",
                    help="DINO / DINOv2 backbone state_dict (.pth or .safetensors; keys cls_token, pos_embed, "
                         "patch_embed.proj.*, blocks.i.*, norm.*). Needed unless the checkpoint holds an encoder")
    ap.add_argument("--out", required=True, help="bundle folder to write")
    ap.add_argument("--name", help="model name in model.json (default: the --out folder's name)")
    ap.add_argument("--code-path", action="append", default=[],
                    help="folder added to sys.path before unpickling (the DINO-WM checkout); repeatable. Without "
                         "it, classes that cannot be imported are replaced by stand-ins (parameters only)")
    ap.add_argument("--dataset-stats",
                    help="JSON with the training dataset's normalization: {\"action\": {\"mean\", \"std\", \"low\", "
                         "\"high\"}, \"proprio\": {\"mean\", \"std\"}} (flat action_mean etc. also accepted). "
                         "Default mean 0, std 1 with a warning")
    ap.add_argument("--action-bounds", nargs=2, type=float, default=(-1.0, 1.0), metavar=("LOW", "HIGH"),
                    help="raw action bounds when --dataset-stats has none (default -1 1)")
    ap.add_argument("--alpha", type=float, default=1.0,
                    help="proprio weight in the planning objective (DINO-WM: 0 for PointMaze, 1 for PushT/Wall)")
    ap.add_argument("--encoder-heads", type=int, help="encoder attention heads (default: from encoder.name, or "
                                                      "width / 64)")
    ap.add_argument("--encoder-image-size", type=int,
                    help="encoder input side (default: (img_size // 16) * patch_size, as DINO-WM: 224 for "
                         "ViT-S/16, 196 for DINOv2 ViT-S/14)")
    ap.add_argument("--dtype", choices=("f32", "f16", "bf16"), default="f32", help="stored weight type")
    return ap


def main(argv=None):
    args = build_parser().parse_args(argv)
    if args.name is None:
        args.name = os.path.basename(os.path.normpath(args.out))
    if args.alpha < 0:
        print("export_dinowm: --alpha must be >= 0", file=sys.stderr)
        return 2
    try:
        export(args)
    except ExportError as e:
        n = len(e.problems)
        print(f"export_dinowm: {n} problem(s), nothing written:", file=sys.stderr)
        for p in e.problems:
            print(f"  - {p}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"export_dinowm: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
