"""The predictor, action and proprio configs, read from the checkpoint's tensor shapes and cross-checked
with hydra.yaml."""

from export_common import indices_of, shape_of, warn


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
        w = shape_of(d, "patch_embed.weight")
        b = shape_of(d, "patch_embed.bias")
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
            pos = shape_of(pred, "pos_embedding")
            if len(pos) != 3 or pos[0] != 1:
                problems.append(f"predictor.pos_embedding shape {pos}: expected (1, rows, D)")
            D = pos[-1]
            qkv = shape_of(pred, "transformer.layers.0.0.to_qkv.weight")
            inner3 = qkv[0]
            if inner3 % 3 or qkv[1] != D:
                problems.append(f"predictor.transformer.layers.0.0.to_qkv.weight shape {qkv}: expected "
                                f"(3*inner, {D}) for pos_embedding width {D}")
            inner = inner3 // 3
            if "transformer.layers.0.0.to_qkv.bias" in pred:
                problems.append("predictor to_qkv has a bias; the DINO-WM predictor (and the engine) has none")
            depth_idx = indices_of(pred, r"^transformer\.layers\.(\d+)\.")
            depth = len(depth_idx)
            if depth_idx != list(range(depth)):
                problems.append(f"predictor: layer indices {depth_idx} are not 0..{depth - 1}")
            mlp = shape_of(pred, "transformer.layers.0.1.net.1.weight")[0]
            h_depth, hd_key = hydra.int(problems, "predictor.depth")
            _check_hydra(problems, h_depth, hd_key, depth, "the checkpoint's predictor.transformer.layers count")
            h_mlp, hm_key = hydra.int(problems, "predictor.mlp_dim", "predictor.mlp_width")
            _check_hydra(problems, h_mlp, hm_key, mlp,
                         f"predictor.transformer.layers.0.1.net.1.weight {shape_of(pred, 'transformer.layers.0.1.net.1.weight')}")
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
