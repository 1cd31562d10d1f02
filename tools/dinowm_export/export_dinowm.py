#!/usr/bin/python3
"""Exports a DINO-WM / Sparse Imagination checkpoint to a sparseplan bundle (docs/BUNDLE.md).

Inputs: the run's checkpoint (checkpoints/model_latest.pth: a torch.save'd dict whose values are pickled
modules, or plain state_dicts), the run's hydra.yaml, and the DINO / DINOv2 backbone weights (not inside
DINO-WM checkpoints). Output: DIR/model.json and DIR/weights.safetensors.

Every architecture number is read from the tensor shapes and cross-checked against hydra.yaml; all
problems are reported together and nothing is written when there is any. Run with --help for the flags.

Modules (all in this folder): checkpoint_io (loading checkpoints and DINO weights), infer_encoder and
infer_predictor (architecture from shapes, cross-checked with hydra.yaml), dataset_stats (normalization),
bundle_writer (the bundle's tensor contract and writing), exporter (one export), export_common (shared);
hydra_config and st_io read hydra.yaml and read/write safetensors.
"""

import argparse
import os
import sys

_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)

from export_common import ExportError  # noqa: E402
from exporter import export  # noqa: E402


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
