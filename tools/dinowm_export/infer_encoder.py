"""The encoder config, read from the DINO / DINOv2 weights' shapes and cross-checked with hydra.yaml's
encoder name, feature key and img_size."""

import math
import re

from export_common import indices_of, shape_of

# Standard widths and head counts of the DINO / DINOv2 ViT sizes (head dim 64 throughout).
VIT_SIZES = {"s": (384, 6), "b": (768, 12), "l": (1024, 16), "g": (1536, 24)}
# DINO-WM sizes the encoder input as (img_size // 16) * patch_size (16 = its VQ-VAE decoder's scale),
# which gives 224 for ViT-S/16 and 196 for DINOv2 ViT-S/14.
DECODER_SCALE = 16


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

    cls = shape_of(enc, "cls_token")
    E = cls[-1]
    qkv = shape_of(enc, "blocks.0.attn.qkv.weight")
    if qkv != (3 * E, E):
        problems.append(f"DINO weights: blocks.0.attn.qkv.weight shape {qkv}, expected ({3 * E}, {E}) from "
                        f"cls_token width {E}")
    pw = shape_of(enc, "patch_embed.proj.weight")
    if len(pw) != 4 or pw[2] != pw[3] or pw[1] != 3:
        problems.append(f"DINO weights: patch_embed.proj.weight shape {pw}, expected (E, 3, p, p)")
        return None
    patch = pw[2]
    depth_idx = indices_of(enc, r"^blocks\.(\d+)\.")
    depth = len(depth_idx)
    if depth_idx != list(range(depth)):
        problems.append(f"DINO weights: block indices {depth_idx} are not 0..{depth - 1}")
    mlp = shape_of(enc, "blocks.0.mlp.fc1.weight")[0]
    pos = shape_of(enc, "pos_embed")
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
