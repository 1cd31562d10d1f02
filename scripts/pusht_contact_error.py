#!/usr/bin/python3
"""Where a PushT predictor's error lies: the agent's patches, the patches only the block's motion changes,
and the static rest, each against copying the last frame.

The held-out validation of `sparseplan-train validate` splits tokens into "changing" and static ones, which
mixes the agent (whose motion the actions and proprio give away) with the pushed block (whose motion is the
contact dynamics a planner needs). This script separates them with the frames' colours: a patch is an
agent patch when the agent's colour is in it in the last observed or the target frame, a block patch when
the block's pixels differ between the two frames and no agent is in it. For each class it prints
sum ||prediction - target||^2 / sum ||last observed - target||^2 over the held-out episodes' windows
(1.0: no better than copying), teacher-forced (H 1) and open loop over H 5 frames, with the windows' own
actions or, with --shuffle-actions, with another episode's (how much of the gain the actions buy).

Runs the PyTorch reference model (tests/reference/reference_model.py) on a work folder that
scripts/make_default_models.sh pusht made (data/ and cache.safetensors). A model is a bundle folder or a
trainer checkpoint (checkpoint.safetensors; its predictor goes into --base's bundle).

  /usr/bin/python3 scripts/pusht_contact_error.py --work build/models-work/pusht-noise0.1-step0.3 \
      models/pusht build/models-work/pusht-noise0.1-step0.3/pred-grouped-long/checkpoint.safetensors
"""

import argparse
import json
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "reference"))
from reference_model import load_bundle, rollout  # noqa: E402
from safetensors_io import load_file, load_rows  # noqa: E402

# Rendered colours of sim/assets/push_t.xml (agent rgba 0.25 0.41 0.88, block rgba 0.47 0.53 0.6).
AGENT_RGB = np.array([64, 105, 224])
BLOCK_RGB = np.array([120, 135, 153])
CLASSES = ("static", "agent", "block-only")


def episode_frames(work, dataset, episode):
    """The episode's uint8 frames (T, size, size, 3) from its shard."""
    first = 0
    for shard in dataset["shards"]:
        if episode < first + shard["episodes"]:
            length = dataset["episode_length"]
            return load_rows(os.path.join(work, "data", shard["file"]), "frames", (episode - first) * length, length)
        first += shard["episodes"]
    raise SystemExit(f"episode {episode} is not in the dataset")


def patch_classes(a, b, grid, patch):
    """Per patch of frames a -> b: 0 static, 1 agent (in either frame), 2 block-only change."""
    near = lambda f, rgb: np.abs(f.astype(int) - rgb).sum(-1) < 40  # noqa: E731
    agent = near(a, AGENT_RGB) | near(b, AGENT_RGB)
    block = near(a, BLOCK_RGB) != near(b, BLOCK_RGB)
    per_patch = lambda m: m.reshape(grid, patch, grid, patch).any(axis=(1, 3)).reshape(-1)  # noqa: E731
    c = np.zeros(grid * grid, int)
    c[per_patch(block)] = 2
    c[per_patch(agent)] = 1
    return c


def load_model(spec, base):
    if not spec.endswith(".safetensors"):
        return load_bundle(spec)
    cfg, model = load_bundle(base)
    tensors, meta = load_file(spec)
    params = {k[len("param/"):]: torch.from_numpy(v.astype(np.float32)) for k, v in tensors.items()
              if k.startswith("param/")}
    result = model.load_state_dict(params, strict=False)
    if result.unexpected_keys:
        raise SystemExit(f"{spec}: tensors {result.unexpected_keys[:3]} are not in {base}'s model")
    print(f"{spec}: checkpoint at step {meta.get('step')}")
    return cfg, model


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="+", help="bundle folders or checkpoint.safetensors files")
    ap.add_argument("--work", required=True, help="work folder with data/ and cache.safetensors")
    ap.add_argument("--base", default="models/pusht", help="bundle whose architecture a checkpoint fills")
    ap.add_argument("--episodes", type=int, default=60, help="held-out episodes to use (from the first)")
    ap.add_argument("--val-fraction", type=float, default=0.1, help="the trainer's held-out fraction")
    ap.add_argument("--shuffle-actions", action="store_true", help="feed another held-out episode's actions")
    args = ap.parse_args()

    dataset = json.load(open(os.path.join(args.work, "data", "dataset.json")))
    total, length = dataset["num_episodes"], dataset["episode_length"]
    first_val = total - max(1, min(total - 1, round(total * args.val_fraction)))
    count = min(args.episodes, total - first_val)
    cache = os.path.join(args.work, "cache.safetensors")
    rows = lambda name: load_rows(cache, name, first_val * length, count * length)  # noqa: E731
    visual, proprio, actions = rows("visual").astype(np.float32), rows("proprio"), rows("actions")
    frames = [episode_frames(args.work, dataset, first_val + e) for e in range(count)]
    print(f"held-out episodes {first_val}..{first_val + count - 1}{', shuffled actions' if args.shuffle_actions else ''}")

    for spec in args.models:
        cfg, model = load_model(spec, args.base)
        enc = cfg["encoder"]
        grid, patch, e_dim = enc["image_size"] // enc["patch_size"], enc["patch_size"], enc["width"]
        fs = cfg["action"]["frameskip"]
        a_mean, a_std = np.float32(cfg["action"]["mean"]), np.float32(cfg["action"]["std"])
        p_mean, p_std = np.float32(cfg["proprio"]["mean"]), np.float32(cfg["proprio"]["std"])
        indices = np.arange(grid * grid)
        for horizon in (1, 5):
            err, copy = np.zeros(3), np.zeros(3)
            for e in range(count):
                src = ((e + 7) % count if args.shuffle_actions else e) * length
                chunk = lambda base, t: ((actions[base + t:base + t + fs] - a_mean) / a_std).reshape(-1)  # noqa
                base = e * length
                for t in range(2 * fs, length - fs * horizon, 15):
                    hist = [base + t - 2 * fs, base + t - fs, base + t]
                    hp = (proprio[hist] - p_mean) / p_std
                    ha = np.stack([chunk(base, t - 2 * fs), chunk(base, t - fs)])
                    cand = np.stack([chunk(src, t + fs * i) for i in range(horizon)])[None]
                    target = visual[base + t + fs * horizon]
                    with torch.no_grad():
                        _, final = rollout(model, visual[hist], hp, ha, cand, target, hp[0], indices)
                    pred, last = final[0, :, :e_dim].numpy(), visual[base + t]
                    c = patch_classes(frames[e][t], frames[e][t + fs * horizon], grid, patch)
                    for k in range(3):
                        m = c == k
                        err[k] += ((pred[m] - target[m]) ** 2).sum()
                        copy[k] += ((last[m] - target[m]) ** 2).sum()
            cells = "  ".join(f"{name} {err[k] / copy[k]:.3f}" for k, name in enumerate(CLASSES))
            share = err / err.sum()
            print(f"{spec}  H {horizon}: model/copy  {cells}   (share of the model's error: "
                  f"{share[0]:.2f} / {share[1]:.2f} / {share[2]:.2f})", flush=True)


if __name__ == "__main__":
    main()
