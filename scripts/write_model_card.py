#!/usr/bin/env python3
"""Writes the model cards (models/<name>/README.md) and models/<env>/TRAINING.json for one env from the
work folder of scripts/make_default_models.sh: stage times, training logs, the validation report and the
measured MPC-CEM step time. Run by that script; reruns are harmless."""
import argparse
import json
import os
import re
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "reference"))
from safetensors_io import load_metadata  # noqa: E402

def limits(env, episodes, variant, policy, noise, max_step, extra_sets, px, patch):
    frames = f"{px} px frames and {patch} px patches"
    if env == "wall" and variant in ("", "reference"):
        kind = {"walk": "heading-walk", "random": "random-action"}.get(policy, policy)
        return [
            f"Trained on {kind} trajectories ({episodes} episodes x 100 steps) of the reference layout "
            "(the door in the middle, 4 px reach per step); other door positions are out of distribution.",
            f"{frames} (the reference uses 224 px DINO features): the door's jambs end "
            "inside patches, and contact at a jamb is the finest thing the predictor has to get right.",
        ]
    return {
        "pointmaze": [
            f"Trained on random-action trajectories of the U-maze only ({episodes} episodes x 100 steps); the "
            "medium maze and goals far outside the visited states are out of distribution.",
            f"{frames}: the ball covers about "
            + ("half a patch" if px == 8 * patch else f"{px / patch / 16:.2g} of a patch")
            + ", so most visual tokens are walls "
            "and floor; the proprio term (alpha 1) carries much of the cost's signal (with the simulator's own "
            "dynamics, the visual cost alone plans worse than with alpha 1: docs/RESULTS.md).",
        ],
        "wall": [
            f"Trained on random-action trajectories ({episodes} episodes x 100 steps) of the random-door layout "
            "(a door position drawn per episode); crossings through the door are rare in random data, so "
            "long-horizon plans through it are the weakest part of the model.",
            f"{frames} (the reference uses 224 px DINO features).",
        ],
        "pusht": [
            f"Trained on noisy scripted-expert trajectories ({episodes} episodes x 100 steps, action noise {noise:g}, "
            f"largest step {max_step:g}: segment goals from an expert with other settings are out of distribution)"
            + "".join(f", {x['num_episodes']} {x['policy']} episodes"
                      + (f" (noise {x['action_noise']:g})" if x["policy"] == "expert" else "") for x in extra_sets)
            + f"; {episodes + sum(x['num_episodes'] for x in extra_sets)} episodes in all against the reference's ~18500; "
            "pushes that neither the expert nor random actions make (other contact faces, large rotations) are "
            "rare in the data.",
            f"{frames}: the T block spans a few patches and its angle, which success "
            "requires within pi/9, is resolved coarsely (the reference uses 224 px DINO features).",
        ],
    }.get(env, [])


def read_times(path):
    times = {}
    with open(path) as f:
        for line in f:
            name, seconds = line.split()
            # Reruns append a line per stage; a resumed stage that had nothing left to do takes ~0 s, so the
            # longest entry is the stage's real time.
            times[name] = max(times.get(name, 0.0), float(seconds))
    return times


def fmt_time(s):
    if s < 5:
        return "reused (resumed run)"
    m, sec = divmod(int(round(s)), 60)
    return f"{m} min {sec:02d} s" if m else f"{sec} s"


def held_out_curve(log_path):
    curve = {}  # step -> loss; a resumed run logs again the steps after its last checkpoint: the last wins
    if not os.path.exists(log_path):
        return []
    with open(log_path) as f:
        for line in f:
            m = re.search(r"step (\d+): train loss [0-9.eE+-]+, held-out loss ([0-9.eE+-]+)", line)
            if m:
                curve[int(m.group(1))] = float(m.group(2))
    return sorted(curve.items())


def last_held_out(log_path):
    value = None
    with open(log_path) as f:
        for line in f:
            m = re.search(r"held-out loss ([0-9.eE+-]+)", line)
            if m:
                value = float(m.group(1))
    return value


def last_loss(log_path):
    value = None
    with open(log_path) as f:
        for line in f:
            m = re.search(r"\(smoothed ([0-9.eE+-]+)\)", line)
            if m:
                value = float(m.group(1))
    return value


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--env", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--models", required=True)
    ap.add_argument("--episodes", type=int, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--steps-encoder", type=int, required=True)
    ap.add_argument("--steps-predictor", type=int, required=True)
    ap.add_argument("--continue-steps", type=int, default=0,
                    help="steps of each predictor's continued run (pred-<mode>-cont), 0: none")
    ap.add_argument("--runs-suffix", default="",
                    help="the predictor run folders' suffix (pred-<mode><suffix>; non-default predictor sizes, "
                         "data or training settings)")
    ap.add_argument("--mix-suffix", default="", help="the feature cache's suffix (cache<suffix>: extra datasets)")
    ap.add_argument("--settings", default=None,
                    help="the script's settings this run was given (VAR=value ...), for the card's command; "
                         "without it the command is derived from the data and the models")
    a = ap.parse_args()

    w = a.work
    # The cache's datasets in order (the extra ones, then the main one; caches from before several datasets
    # could be cached together record only "dataset").
    cache_meta = load_metadata(os.path.join(w, f"cache{a.mix_suffix}.safetensors"))
    extra_sets = json.loads(cache_meta.get("datasets", "[]"))[:-1]
    # This generation's stages only (shown without its suffixes): the shared ones and its cache and runs.
    stages = {"datagen": "datagen", "encoder": "encoder"}
    # An extra dataset's stage is named by its index and the pieces of the cache's suffix (its policy, noise and
    # episodes as the script was given them), so another mix in the same work folder keeps its own times.
    pieces = a.mix_suffix.removeprefix("-plus-").split("-") if a.mix_suffix else []
    stages.update({f"datagen-extra{i}-{piece}": f"datagen-extra{i}" for i, piece in enumerate(pieces, 1)})
    stages["cache" + a.mix_suffix] = "cache"
    stages.update({f"predictor-{m}{a.runs_suffix}": f"predictor-{m}"
                   for m in ("grouped", "full", "cls", "grouped-continued", "full-continued", "cls-continued")})
    stage_seconds = {k: v for k, v in read_times(os.path.join(w, "times")).items() if k in stages}
    times = {stages[k]: v for k, v in stage_seconds.items()}
    validation = json.load(open(os.path.join(w, f"validation{a.runs_suffix}.json")))
    def cem(name):
        path = os.path.join(w, f"{name}{a.runs_suffix}.json")
        return json.load(open(path))["mpc_step"] if os.path.exists(path) else None
    cem_full, cem_half = cem("cem_full"), cem("cem_half")
    def was_continued(mode):  # its continued run's bundle is in this work folder
        return a.continue_steps > 0 and os.path.exists(
            os.path.join(w, f"pred-{mode}-cont{a.runs_suffix}", "bundle", "model.json"))
    continued = was_continued("grouped")
    grouped_run = f"pred-grouped{'-cont' if continued else ''}{a.runs_suffix}"  # the run models/<env> ships
    model = json.load(open(os.path.join(w, grouped_run, "bundle", "model.json")))
    # The training settings as the run recorded them (its checkpoint's "config").
    run_config = load_metadata(os.path.join(w, grouped_run, "checkpoint.safetensors"))["config"]
    def knob(name, default):  # absent when the run used the trainer's default (change_weight)
        m = re.search(rf" {name} (\S+)", run_config)
        return float(m.group(1)) if m else default
    dropout, change_weight, val_fraction = knob("dropout", 0.1), knob("change_weight", 0.0), knob("val", 0.1)
    dataset = json.load(open(os.path.join(w, "data", "dataset.json")))
    # The datagen flags beyond the defaults (a layout variant, a non-default policy), and the script's.
    default_policy = {"pusht": "expert", "blockpush": "expert", "wall": "walk"}.get(a.env, "random")
    default_variant = {"pointmaze": "umaze", "wall": "reference"}.get(a.env, "")
    extra = {k: dataset.get(k, "") for k in ("variant", "policy")}
    if extra["policy"] == default_policy:
        extra["policy"] = ""
    if extra["variant"] == default_variant:
        extra["variant"] = ""
    layout = "".join(f" --{k} {v}" for k, v in extra.items() if v)
    script_env = "".join(f"{k.upper()}={v} " for k, v in extra.items() if v)
    # The expert's settings (files from before expert_max_step existed: the only speed then, 1.0).
    noise, max_step = dataset["action_noise"], dataset.get("expert_max_step", 1.0)
    if dataset.get("policy") == "expert":  # spelled out always
        layout += f" --noise {noise:g} --expert-max-step {max_step:g}"
        script_env += f"EXPERT_NOISE={noise:g} EXPERT_MAX_STEP={max_step:g} "
    enc, pred = model["encoder"], model["predictor"]
    px = enc["image_size"]
    trained = [m for m in ("grouped", "full", "cls") if m in validation]
    # The script's settings that differ from its defaults, so the card's command remakes these models.
    if trained != ["grouped", "full", "cls"]:
        script_env += 'MODES="' + " ".join(trained) + '" '
    if a.continue_steps == 0:
        script_env += "CONTINUE_STEPS=0 "
    if (px, enc["patch_size"]) != (64, 8):  # the script's default frames
        script_env += f"IMAGE_SIZE={px} PATCH={enc['patch_size']} "
    if (pred["depth"], pred["mlp_width"]) != (3, 128):  # the script's default predictor size
        script_env += f"PREDICTOR_DEPTH={pred['depth']} PREDICTOR_MLP={pred['mlp_width']} "
    without_modes = lambda settings: re.sub(r'MODES=("[^"]*"|\S+) ', "", settings)
    if a.settings is not None:  # what the script was given, but MODES as the models in the work folder say
        script_env = without_modes(a.settings)
        if trained != ["grouped", "full", "cls"]:
            script_env = 'MODES="' + " ".join(trained) + '" ' + script_env
    sizes = {m: os.path.getsize(os.path.join(a.models, n, "weights.safetensors"))
             for m, n in (("grouped", a.env), ("full", a.env + "-full"), ("cls", a.env + "-cls")) if m in trained}
    training = {
        "env": a.env, "seed": a.seed, "episodes": a.episodes, "steps_per_episode": 100, "image_size": px,
        "encoder_steps": a.steps_encoder, "predictor_steps": a.steps_predictor,
        "predictor_continued_steps": a.continue_steps if continued else 0,
        "extra_datasets": [{"policy": x["policy"], "noise": x["action_noise"], "episodes": x["num_episodes"],
                            "seed": x["seed"]} for x in extra_sets],
        "dropout": dropout, "change_weight": change_weight, "val_fraction": val_fraction,
        "stage_seconds": stage_seconds, "validation": validation,
        "mpc_cem_step_seconds": ({"full_tokens": cem_full["seconds"], "drop_0.5": cem_half["seconds"]}
                                 if cem_full and cem_half else None),
        "weights_bytes": sizes,
        "command": f"{script_env}bash scripts/make_default_models.sh {a.env}",
    }
    with open(os.path.join(a.models, a.env, "TRAINING.json"), "w") as f:
        json.dump(training, f, indent=2)
        f.write("\n")

    def match(mode, g):
        return next((r for r in validation.get(mode, []) if abs(r["drop_ratio"] - g["drop_ratio"]) < 1e-9), None)

    def val(row, key):
        return f"{row[key]:.4f}" if row and key in row else "-"
    rows = []
    for g in validation["grouped"]:
        rows.append(f"| {g['drop_ratio']:.1f} | {g['kept']} | {g['error']:.4f} | "
                    f"{val(match('full', g), 'error')} | {g['copy']:.4f} |")
    changed_rows = []
    for g in validation["grouped"]:
        if "changed_error" in g:
            changed_rows.append(f"| {g['drop_ratio']:.1f} | {g['changed_fraction']:.3f} | {g['changed_error']:.4f} | "
                                f"{val(match('full', g), 'changed_error')} | {g['changed_copy']:.4f} |")
    cls = validation["cls"][0] if "cls" in validation else None
    siblings = [m for m in ("full", "cls") if m in trained]
    stale = [m for m in ("full", "cls") if m not in trained]
    stop = {}
    stop_path = os.path.join(a.models, a.env, "stop.json")
    if os.path.exists(stop_path):
        stop = json.load(open(stop_path))
    # Calibrations since 2026-12-22 set the threshold among the near misses only (stop.json says how many).
    near_text = (f", of which {stop['near_pairs']} near misses (within {stop['near_distance']:.2f} of the goal: "
                 f"{stop.get('near_factor', 2):g}x the farthest arrived pair)" if "near_pairs" in stop else "")
    near_among = " among the near misses" if "near_pairs" in stop else ""
    # The first run's curve (when its log is in this work folder), then the continued run's, at total steps.
    first_log = os.path.join(w, "pred-grouped" + a.runs_suffix, "train.log")
    curve = held_out_curve(first_log) if os.path.exists(first_log) else []
    if continued:
        curve += [(a.steps_predictor + s, v) for s, v in held_out_curve(os.path.join(w, grouped_run, "train.log"))]
    total = sum(times.values())
    # Siblings that exist but were not trained in this work folder are an earlier generation; missing ones
    # were never made.
    old = [m for m in stale if os.path.exists(os.path.join(a.models, a.env + "-" + m, "model.json"))]
    missing = [m for m in stale if m not in old]
    role = "the server's embedded default" if a.env == "pointmaze" else "an embedded model"
    card = f"""# {a.env}: sparse-imagination world model ({role})

Made by `{script_env}bash scripts/make_default_models.sh {a.env}` (seed {a.seed}); this card and `TRAINING.json` are written
by it. Siblings: `{a.env}-full` (full-attention baseline) and `{a.env}-cls` (CLS-token baseline)""" + (
        ", same encoder and data." if not stale else
        (f"; {' and '.join(a.env + '-' + m for m in old)} " +
         ("are" if len(old) > 1 else "is") + " the previous generation, not yet retrained with this recipe (" +
         ("their" if len(old) > 1 else "its") + " README says how " + ("they were" if len(old) > 1 else "it was") +
         " made)" if old else "") +
        (f"; {' and '.join(a.env + '-' + m for m in missing)} not made yet" if missing else "") +
        "; `MODES=\"" + " ".join(stale) + "\" " + without_modes(script_env) +
        "bash scripts/make_default_models.sh " + a.env + "` makes them.") + f"""

## Data
`sparseplan-datagen --env {a.env} --episodes {a.episodes} --steps 100 --size {px} --seed {a.seed}{layout}`:
{dataset['num_episodes']} episodes of the reference policy ({dataset['policy']}), {px} x {px} RGB frames, frameskip
{dataset['frameskip']}.""" + ("".join(
        f"""
Before it in the feature cache (the predictor trains on these too; the encoder learns from the dataset above
only): """ + "; ".join(f"`sparseplan-datagen --env {a.env} --episodes {x['num_episodes']} --steps 100 --size {px} "
                       f"--seed {x['seed']} --policy {x['policy']}"
                       + (f" --noise {x['action_noise']:g} --expert-max-step {x['expert_max_step']:g}"
                          if x["policy"] == "expert" else "") + f"` ({x['num_episodes']} episodes)"
                       for x in extra_sets) + ".") if extra_sets else "") + f"""
The last {100 * val_fraction:g}% of the cache's episodes""" + (
        " (all from the dataset above)" if extra_sets else "") + f""" are held out (validation below); the rest train.

## Architecture
- Encoder: ViT ({enc['variant']} layout), {enc['image_size']} px, patch {enc['patch_size']} ->
  {(enc['image_size'] // enc['patch_size']) ** 2} tokens, width {enc['width']}, depth {enc['depth']},
  {enc['heads']} heads, MLP {enc['mlp_width']}; pre-trained as a masked autoencoder (75% of patches hidden,
  {a.steps_encoder} steps, batch 64), then frozen.
- Predictor: width {enc['width'] + 20} (visual {enc['width']} + proprio 10 + action 10), depth {pred['depth']},
  {pred['heads']} heads x {pred['dim_head']}, MLP {pred['mlp_width']}, {pred['pos_embedding']} positional
  embedding, num_hist {pred['num_hist']}, frameskip {model['action']['frameskip']}; trained {a.steps_predictor}
  steps (batch 32, AdamW, lr 1e-3 warmup + cosine, dropout {dropout:g}, bf16 autocast""" + (
        f", the changing tokens' error weighted {1 + change_weight:g}x" if change_weight > 0 else "") + f""") with
  randomized grouped attention""" + (f""", then {a.continue_steps} more steps from that model (`--init`: a fresh AdamW, lr 5e-4
  warmup + cosine, another batch order)""" if continued else "") + f""". Objective alpha {model['objective']['alpha']}.
- Weights: {sizes['grouped'] / 1e6:.2f} MB (float32).

## Training time (this machine: 2 cores, no GPU)
| stage | time |
|---|---|
""" + "\n".join(f"| {k} | {fmt_time(v)} |" for k, v in times.items()) + f"""
| total | {fmt_time(total)} |

## Validation (held-out episodes)
Normalized L2 error of the kept tokens' next-frame prediction (sum ||pred - target||^2 / sum ||target||^2 over
the visual slice, teacher-forced, a random subset per batch shared by all frames;
`sparseplan-train validate`). "copy" predicts no change, the floor a useful model must beat.""" + (
        f" The CLS-token baseline's error on its single token is {cls['error']:.2g} (copy {cls['copy']:.2g})."
        if cls else "") + f"""

| drop ratio | tokens kept | grouped (this model) | full attention | copy |
|---|---|---|---|---|
""" + "\n".join(rows) + f"""

The same errors on the tokens that change between frames only (squared change above 1% of the token's
squared norm: the agent and what it moves), where copying is no longer nearly right:

| drop ratio | changing share | grouped (this model) | full attention | copy |
|---|---|---|---|---|
""" + "\n".join(changed_rows) + f"""

Learning curve of this model (held-out teacher-forced loss, full attention mask, from `train.log`)""" + (
        """; the continued run draws its held-out batches with its own seed, so its values compare with each
other, not with the first run's (the tables above compare models on the same windows)""" if continued else "") + f""":

| step | held-out loss |
|---|---|
""" + "\n".join(f"| {s} | {v:.6f} |" for s, v in curve) + (
        f"""

Still falling by {100 * (curve[-2][1] - curve[-1][1]) / curve[-2][1]:.1f}% over the last {curve[-1][0] - curve[-2][0]} steps: not converged;
a longer run (`STEPS_PREDICTOR`) should lower it further.""" if len(curve) >= 2 and curve[-1][1] < 0.99 * curve[-2][1] else "") + f"""

## Stopping rule
`stop.json`: a robot stops on its own once the model's cost between its observed frame and the goal is
below {stop.get('threshold', 0):.6g} (`sparseplan-eval calibrate`: that cost between encoded training frames and goals made of
other training frames at rest; {stop.get('arrived_pairs', 0)} pairs within the success radius that stay there after
{stop.get('settle_steps', 0)} idle steps, {stop.get('away_pairs', 0)} others{near_text}; allowing {100 * stop.get('max_false_stop', 0):.0f}% false stops{near_among}; 0 means no threshold
separates them and the robot plans for its whole budget, holding the goal by planning).

## Planning cost
""" + (f"""One MPC-CEM step (100 samples, top 10, 10 iterations, horizon 5) with this model took
{cem_full['seconds']:.2f} s with all tokens and {cem_half['seconds']:.2f} s at 50% drop (medians of 5:
`scripts/measure_cem_step.py build/release/tools/sparseplan-engine models/{a.env} 0|0.5 OUT.json`, 2 threads,
no other work on the machine).""" if cem_full and cem_half else
       "Time per MPC step at each drop ratio: docs/RESULTS.md (measured by `sparseplan-eval` in the closed loop).") + f"""

## Known limits
""" + "\n".join(f"- {x}" for x in limits(a.env, a.episodes, dataset.get("variant", ""), dataset.get("policy", ""),
                                           noise, max_step, extra_sets, px, enc["patch_size"])) + """
- Small, CPU-trained models: they are the project's working defaults, not a reproduction of the paper's
  DINO-based models (no pre-trained DINO weights can be obtained here; `tools/dinowm_export` converts real
  ones when available).
"""
    with open(os.path.join(a.models, a.env, "README.md"), "w") as f:
        f.write(card)
    for mode, what in (("full", "the full-attention baseline (trained without grouped attention)"),
                       ("cls", "the CLS-token baseline (the world model over the encoder's single CLS token)")):
        if mode not in trained:
            continue
        schedule = (f"{a.steps_predictor} steps" +
                    (f", then {a.continue_steps} more from that model" if was_continued(mode) else ""))
        same = ("same data, encoder, predictor size and schedule as" if was_continued(mode) == continued else
                f"trained {schedule}, with the same data, encoder and predictor size as")
        with open(os.path.join(a.models, f"{a.env}-{mode}", "README.md"), "w") as f:
            f.write(f"# {a.env}-{mode}\n\n{what[0].upper() + what[1:]} for `{a.env}`: {same} `models/{a.env}` "
                    f"(see its README.md for data, training time and the validation table).\n")


if __name__ == "__main__":
    main()
