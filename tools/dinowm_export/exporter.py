"""One export, start to end: hydra.yaml, checkpoint and encoder weights in; the inferred and cross-checked
architecture, the gathered tensors and the written bundle out (or an ExportError listing every problem)."""

import os
import sys

import numpy as np

import hydra_config
from bundle_writer import collect_tensors, write_bundle
from checkpoint_io import (flatten_block_chunks, flatten_checkpoint, load_dino_weights, strip_backbone_prefix,
                           torch_load)
from dataset_stats import load_stats
from export_common import ExportError, Hydra, warn
from infer_encoder import infer_encoder
from infer_predictor import infer_rest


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
    ckpt_enc = strip_backbone_prefix(ckpt_enc) if ckpt_enc else None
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
    enc = flatten_block_chunks(enc)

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

    out, dropped = collect_tensors(config, enc, sd, enc_source, problems, shape_rows, shape_inner)
    if problems:
        raise ExportError(problems)
    if args.dtype == "f16":
        big = [n for n, a in out.items() if np.abs(a).max(initial=0) > 65504]
        if big:
            raise ExportError([f"{n}: values exceed the float16 range; use --dtype f32 or bf16" for n in big])

    meta = {"exporter": "tools/dinowm_export/export_dinowm.py", "checkpoint": os.path.basename(args.checkpoint),
            "encoder_source": os.path.basename(enc_source)}
    if epoch is not None:
        meta["epoch"] = epoch
    write_bundle(args.out, config, out, args.dtype, meta)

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
