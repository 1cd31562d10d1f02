"""PyTorch reference of the sparseplan world model (docs/BUNDLE.md), the oracle for the C++ engine tests.

Modules are written from the published DINO / DINOv2 ViT and DINO-WM predictor architectures, with
attribute names chosen so that WorldModel.state_dict() keys are exactly the bundle tensor names:
encoder.*, predictor.*, action_encoder.*, proprio_encoder.*.

Also here: preprocess(), rollout() and cem() as BUNDLE.md / the task brief specify them, the SplitMix64 Rng
of core/ops/rng.h (bit exact, integer arithmetic masked to 64 bits) and random_subset().
Run with Debian's /usr/bin/python3 (torch 1.13, numpy).
"""

import json
import math
import os

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

_MASK64 = (1 << 64) - 1


# ----------------------------------------------------------------------------------------------- RNG
class Rng:
    """SplitMix64 stream, bit-identical to sparseplan::Rng (core/ops/rng.h, rng.cc)."""

    def __init__(self, seed):
        self.state = int(seed) & _MASK64

    def next(self):
        self.state = (self.state + 0x9E3779B97F4A7C15) & _MASK64
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
        return z ^ (z >> 31)

    def uniform(self):
        return float(self.next() >> 11) * (2.0 ** -53)

    def normal(self):
        u1 = 1.0 - self.uniform()  # (0, 1]
        u2 = self.uniform()
        return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)

    def uniform_int(self, n):
        return self.next() % int(n)

    # C++-style aliases.
    Next, Uniform, Normal, UniformInt = next, uniform, normal, uniform_int


def random_subset(rng, p, s):
    """Sorted random s-subset of range(p) by a partial Fisher-Yates shuffle driven by `rng`."""
    idx = list(range(p))
    for i in range(s):
        j = i + rng.uniform_int(p - i)
        idx[i], idx[j] = idx[j], idx[i]
    return sorted(idx[:s])


# ------------------------------------------------------------------------------------------- config
def derived(cfg):
    """Derived sizes of a model.json dict: G, P, E, D, inner, action input width."""
    enc, pred = cfg["encoder"], cfg["predictor"]
    g = enc["image_size"] // enc["patch_size"]
    e = enc["width"]
    return {"G": g, "P": g * g, "E": e, "pe": cfg["proprio"]["emb_dim"], "ae": cfg["action"]["emb_dim"],
            "D": e + cfg["proprio"]["emb_dim"] + cfg["action"]["emb_dim"],
            "inner": pred["heads"] * pred["dim_head"],
            "act_in": cfg["action"]["frameskip"] * cfg["action"]["dim"]}


# ------------------------------------------------------------------------------------------ encoder
class Mlp(nn.Module):
    def __init__(self, dim, hidden):
        super().__init__()
        self.fc1, self.act, self.fc2 = nn.Linear(dim, hidden), nn.GELU(), nn.Linear(hidden, dim)

    def forward(self, x):
        return self.fc2(self.act(self.fc1(x)))


class VitAttention(nn.Module):
    """DINO ViT attention (qkv with bias). Returns (output, softmax probabilities (B, heads, N, N))."""

    def __init__(self, dim, heads):
        super().__init__()
        self.heads, self.scale = heads, (dim // heads) ** -0.5
        self.qkv, self.proj = nn.Linear(dim, 3 * dim), nn.Linear(dim, dim)

    def forward(self, x):
        b, n, c = x.shape
        qkv = self.qkv(x).reshape(b, n, 3, self.heads, c // self.heads).permute(2, 0, 3, 1, 4)
        q, k, v = qkv[0], qkv[1], qkv[2]
        attn = torch.softmax(torch.matmul(q, k.transpose(-2, -1)) * self.scale, dim=-1)
        out = torch.matmul(attn, v).transpose(1, 2).reshape(b, n, c)
        return self.proj(out), attn


class LayerScale(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.gamma = nn.Parameter(torch.ones(dim))

    def forward(self, x):
        return x * self.gamma


class VitBlock(nn.Module):
    def __init__(self, dim, heads, mlp, eps, layerscale):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=eps)
        self.attn = VitAttention(dim, heads)
        self.ls1 = LayerScale(dim) if layerscale else nn.Identity()
        self.norm2 = nn.LayerNorm(dim, eps=eps)
        self.mlp = Mlp(dim, mlp)
        self.ls2 = LayerScale(dim) if layerscale else nn.Identity()

    def forward(self, x):
        a, attn = self.attn(self.norm1(x))
        x = x + self.ls1(a)
        x = x + self.ls2(self.mlp(self.norm2(x)))
        return x, attn


class PatchEmbed(nn.Module):
    def __init__(self, patch, dim):
        super().__init__()
        self.proj = nn.Conv2d(3, dim, kernel_size=patch, stride=patch)

    def forward(self, x):
        return self.proj(x).flatten(2).transpose(1, 2)  # (N, G*G, E), row-major grid


class VitEncoder(nn.Module):
    """DINO v1 / DINOv2 ViT. forward -> (patch tokens (N,P,E), cls (N,E), last CLS attention (N,heads,P))."""

    def __init__(self, enc):
        super().__init__()
        e, self.g_stored = enc["width"], enc["pos_embed_grid"]
        self.grid = enc["image_size"] // enc["patch_size"]
        self.offset = float(enc.get("interpolate_offset", 0.0))
        self.patch_embed = PatchEmbed(enc["patch_size"], e)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, e))
        self.pos_embed = nn.Parameter(torch.zeros(1, 1 + self.g_stored ** 2, e))
        ls = enc["variant"] == "dinov2"
        self.blocks = nn.ModuleList(
            [VitBlock(e, enc["heads"], enc["mlp_width"], enc["layer_norm_eps"], ls) for _ in range(enc["depth"])])
        self.norm = nn.LayerNorm(e, eps=enc["layer_norm_eps"])

    def interpolated_pos_embed(self):
        g, G = self.g_stored, self.grid
        if g == G:
            return self.pos_embed
        e = self.pos_embed.shape[-1]
        grid = self.pos_embed[:, 1:].reshape(1, g, g, e).permute(0, 3, 1, 2)
        if self.offset > 0:
            sf = (G + self.offset) / g
            grid = F.interpolate(grid, scale_factor=(sf, sf), mode="bicubic", align_corners=False)
        else:
            grid = F.interpolate(grid, size=(G, G), mode="bicubic", align_corners=False)
        assert tuple(grid.shape[-2:]) == (G, G), f"pos_embed interpolated to {tuple(grid.shape[-2:])}, want {G}"
        grid = grid.permute(0, 2, 3, 1).reshape(1, G * G, e)
        return torch.cat([self.pos_embed[:, :1], grid], dim=1)

    def forward(self, x):
        t = self.patch_embed(x)
        t = torch.cat([self.cls_token.expand(t.shape[0], -1, -1), t], dim=1) + self.interpolated_pos_embed()
        attn = None
        for blk in self.blocks:
            t, attn = blk(t)
        t = self.norm(t)
        # Softmax over all 1+P keys (CLS included); the CLS query's probabilities on the P patch keys.
        return t[:, 1:], t[:, 0], attn[:, :, 0, 1:]


def preprocess(frames, enc):
    """uint8 (N,H,W,3) RGB -> float32 (N,3,S,S): /255, per-channel (x-mean)/std, then bilinear resize."""
    x = torch.as_tensor(np.asarray(frames)).to(torch.float32) / 255.0
    mean = torch.tensor(enc["pixel_mean"], dtype=torch.float32)
    std = torch.tensor(enc["pixel_std"], dtype=torch.float32)
    x = ((x - mean) / std).permute(0, 3, 1, 2).contiguous()
    s = enc["image_size"]
    if tuple(x.shape[-2:]) != (s, s):
        x = F.interpolate(x, size=(s, s), mode="bilinear", align_corners=False)
    return x


# ---------------------------------------------------------------------------------------- predictor
class PredAttention(nn.Module):
    """DINO-WM predictor attention: pre-norm, to_qkv without bias, to_out.0 linear, masked logits -inf."""

    def __init__(self, dim, heads, dim_head, eps):
        super().__init__()
        inner = heads * dim_head
        self.heads, self.dim_head, self.scale = heads, dim_head, dim_head ** -0.5
        self.norm = nn.LayerNorm(dim, eps=eps)
        self.to_qkv = nn.Linear(dim, 3 * inner, bias=False)
        self.to_out = nn.Sequential(nn.Linear(inner, dim), nn.Dropout(0.0))

    def forward(self, x, mask):
        b, n, _ = x.shape
        qkv = self.to_qkv(self.norm(x)).reshape(b, n, 3, self.heads, self.dim_head).permute(2, 0, 3, 1, 4)
        q, k, v = qkv[0], qkv[1], qkv[2]
        dots = torch.matmul(q, k.transpose(-2, -1)) * self.scale
        dots = dots.masked_fill(~mask, float("-inf"))
        out = torch.matmul(torch.softmax(dots, dim=-1), v)
        return self.to_out(out.transpose(1, 2).reshape(b, n, self.heads * self.dim_head))


class FeedForward(nn.Module):
    def __init__(self, dim, hidden, eps):
        super().__init__()
        self.net = nn.Sequential(nn.LayerNorm(dim, eps=eps), nn.Linear(dim, hidden), nn.GELU(), nn.Dropout(0.0),
                                 nn.Linear(hidden, dim), nn.Dropout(0.0))

    def forward(self, x):
        return self.net(x)


class Transformer(nn.Module):
    def __init__(self, dim, depth, heads, dim_head, mlp, eps):
        super().__init__()
        self.layers = nn.ModuleList([nn.ModuleList([PredAttention(dim, heads, dim_head, eps),
                                                    FeedForward(dim, mlp, eps)]) for _ in range(depth)])
        self.norm = nn.LayerNorm(dim, eps=eps)

    def forward(self, x, mask):
        for attn, ff in self.layers:
            x = attn(x, mask) + x
            x = ff(x) + x
        return self.norm(x)


def predictor_mask(frames, s, groups=None):
    """Bool (F*S, F*S), True = may attend: frame-causal, and within the same group when groups is given."""
    f_of = torch.arange(frames).repeat_interleave(s)
    mask = f_of[None, :] <= f_of[:, None]
    if groups is not None:
        g = torch.as_tensor(groups).reshape(-1).repeat(frames)
        mask = mask & (g[None, :] == g[:, None])
    return mask


class Predictor(nn.Module):
    """DINO-WM ViT predictor over F frames x S kept patches (frame-major tokens)."""

    def __init__(self, cfg):
        super().__init__()
        d, pred = derived(cfg), cfg["predictor"]
        self.P, self.num_hist, self.kind = d["P"], pred["num_hist"], pred["pos_embedding"]
        rows = self.num_hist * self.P if self.kind == "spatiotemporal" else self.num_hist
        assert self.kind in ("spatiotemporal", "frame"), self.kind
        self.pos_embedding = nn.Parameter(torch.zeros(1, rows, d["D"]))
        self.transformer = Transformer(d["D"], pred["depth"], pred["heads"], pred["dim_head"], pred["mlp_width"],
                                       pred["layer_norm_eps"])

    def pos_rows(self, frames, indices):
        idx = torch.as_tensor(np.asarray(indices), dtype=torch.long)
        f = torch.arange(frames).repeat_interleave(idx.numel())
        if self.kind == "spatiotemporal":
            return f * self.P + idx.repeat(frames)
        return f

    def forward(self, x, indices, groups=None):
        """x (B, F*S, D); indices (S,) kept patch ids; groups optional (S,) 0/1 -> (B, F*S, D)."""
        s = len(indices)
        frames = x.shape[1] // s
        assert frames * s == x.shape[1] and 1 <= frames <= self.num_hist, (x.shape, s)
        x = x + self.pos_embedding[0, self.pos_rows(frames, indices)]
        return self.transformer(x, predictor_mask(frames, s, groups).to(x.device))


class Conv1dEmbed(nn.Module):
    """DINO-WM ProprioceptiveEmbedding: Conv1d kernel 1 over the last axis (a per-vector linear map)."""

    def __init__(self, in_dim, emb_dim):
        super().__init__()
        self.patch_embed = nn.Conv1d(in_dim, emb_dim, kernel_size=1, stride=1)

    def forward(self, x):
        x = torch.as_tensor(x, dtype=torch.float32)
        lead, cin = x.shape[:-1], x.shape[-1]
        y = self.patch_embed(x.reshape(-1, cin).t().unsqueeze(0))  # (1, emb, M)
        return y[0].t().reshape(*lead, -1)


class WorldModel(nn.Module):
    """encoder + predictor + action/proprio encoders; state_dict keys are the bundle tensor names."""

    def __init__(self, cfg):
        super().__init__()
        self.cfg, self.dims = cfg, derived(cfg)
        self.encoder = VitEncoder(cfg["encoder"])
        self.predictor = Predictor(cfg)
        self.action_encoder = Conv1dEmbed(self.dims["act_in"], cfg["action"]["emb_dim"])
        self.proprio_encoder = Conv1dEmbed(cfg["proprio"]["dim"], cfg["proprio"]["emb_dim"])

    def encode_frames(self, frames_u8):
        return self.encoder(preprocess(frames_u8, self.cfg["encoder"]))


# -------------------------------------------------------------------------------------- rollout / cost
def rollout(model, hist_visual, hist_proprio, hist_actions, candidates, goal_visual, goal_proprio, indices,
            predict=None):
    """Imagines K candidate chunks from F0 observed frames; returns (costs (K,), final tokens (K,S,D)).

    hist_visual (F0,P,E); hist_proprio (F0,Pd) normalized; hist_actions (F0-1, fs*A) normalized;
    candidates (K,H,fs*A) normalized; goal_visual (P,E); goal_proprio (Pd,) normalized; indices (S,).
    `predict(x, indices)` defaults to model.predictor (tests pass a wrapper to record window lengths).
    """
    predict = predict or model.predictor
    d, nh = model.dims, model.cfg["predictor"]["num_hist"]
    e, pe = d["E"], d["pe"]
    t32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    hv, hp, ha, cand, gv, gp = map(t32, (hist_visual, hist_proprio, hist_actions, candidates, goal_visual,
                                         goal_proprio))
    idx = torch.as_tensor(np.asarray(indices), dtype=torch.long)
    k, h = cand.shape[0], cand.shape[1]
    f0, s = hv.shape[0], idx.numel()
    assert 1 <= f0 <= nh and ha.shape[0] == f0 - 1, (hv.shape, ha.shape)
    vis = hv[:, idx]                                   # (F0, S, E)
    pemb = model.proprio_encoder(hp)                   # (F0, pe)
    aemb_c = model.action_encoder(cand)                # (K, H, ae)
    aemb_h = model.action_encoder(ha) if f0 > 1 else None
    frames = []
    for t in range(f0):
        a = aemb_h[t].expand(k, s, -1) if t < f0 - 1 else aemb_c[:, 0:1].expand(k, s, -1)
        frames.append(torch.cat([vis[t].expand(k, s, e), pemb[t].expand(k, s, pe), a], dim=-1))
    for t in range(h):
        w = min(nh, len(frames))
        y = predict(torch.cat(frames[-w:], dim=1), idx)
        new = y[:, -s:].clone()
        if t + 1 < h:
            new[..., e + pe:] = aemb_c[:, t + 1:t + 2].expand(k, s, -1)
        frames.append(new)
    final = frames[-1]
    vis_cost = ((final[..., :e] - gv[idx]) ** 2).mean(dim=(1, 2))
    prop_cost = ((final[:, 0, e:e + pe] - model.proprio_encoder(gp)) ** 2).mean(dim=-1)
    return vis_cost + float(model.cfg["objective"]["alpha"]) * prop_cost, final


def normalized_action_bounds(cfg):
    """Per raw action dim: float32((low - mean) / std), (high - mean) / std computed in float64."""
    a = cfg["action"]
    mean, std = np.array(a["mean"], np.float64), np.array(a["std"], np.float64)
    return ((np.array(a["low"], np.float64) - mean) / std).astype(np.float32), \
        ((np.array(a["high"], np.float64) - mean) / std).astype(np.float32)


def cem(model, hist_visual, hist_proprio, hist_actions, goal_visual, goal_proprio, indices, horizon, samples,
        topk, iterations, init_sigma, seed, lo, hi):
    """Cross-entropy method over normalized action chunks (the engine's CEM, bit-exact sampling).

    lo/hi: float32 normalized bounds per raw action dim; fs*A vector dim d uses bound d % A.
    Returns (mu (H, fs*A) f32, sigma (H, fs*A) f32, per-iteration costs (iterations, samples) f32).
    """
    na = model.cfg["action"]["dim"]
    width = model.dims["act_in"]
    lo_t = np.array([lo[d % na] for d in range(width)], np.float32)
    hi_t = np.array([hi[d % na] for d in range(width)], np.float32)
    mu = np.zeros((horizon, width), np.float32)
    sigma = np.full((horizon, width), init_sigma, np.float32)
    rng = Rng(seed)
    all_costs = []
    for _ in range(iterations):
        cand = np.empty((samples, horizon, width), np.float32)
        cand[0] = np.minimum(np.maximum(mu, lo_t), hi_t)
        for k in range(1, samples):
            for t in range(horizon):
                for d in range(width):
                    v = np.float32(float(mu[t, d]) + float(sigma[t, d]) * rng.normal())
                    cand[k, t, d] = min(max(v, lo_t[d]), hi_t[d])
        with torch.no_grad():
            costs, _ = rollout(model, hist_visual, hist_proprio, hist_actions, cand, goal_visual, goal_proprio,
                               indices)
        costs = costs.numpy().astype(np.float32)
        all_costs.append(costs)
        elite = cand[np.argsort(costs, kind="stable")[:topk]].astype(np.float64)
        total = elite[0].copy()
        for i in range(1, topk):  # sequential float64 sums, in elite order
            total = total + elite[i]
        mean64 = total / topk
        if topk > 1:
            sq = (elite[0] - mean64) ** 2
            for i in range(1, topk):
                sq = sq + (elite[i] - mean64) ** 2
            sigma = np.sqrt(sq / (topk - 1)).astype(np.float32)
        else:
            sigma = np.zeros_like(sigma)
        mu = mean64.astype(np.float32)
    return mu, sigma, np.stack(all_costs)


# --------------------------------------------------------------------------------------------- bundle
IGNORED_PREFIXES = ("encoder.mask_token", "encoder.head.")


def load_bundle(bundle_dir):
    """Reads model.json + weights (F32/F16/BF16 -> float32) into a WorldModel in eval mode."""
    from safetensors_io import load_file  # same folder
    with open(os.path.join(bundle_dir, "model.json")) as f:
        cfg = json.load(f)
    tensors, _ = load_file(os.path.join(bundle_dir, cfg.get("weights", "weights.safetensors")))
    sd = {k: torch.from_numpy(v.astype(np.float32)) for k, v in tensors.items()
          if not k.startswith(IGNORED_PREFIXES)}
    model = WorldModel(cfg)
    model.load_state_dict(sd, strict=True)
    return cfg, model.eval()
