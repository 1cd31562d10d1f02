"""Synthetic DINO-WM runs for the exporter tests: backbone / predictor / encoder state_dicts with the
published key names and shapes (written independently of the exporter's own table), the hydra.yaml a run
writes, and the tensor names a bundle must hold (docs/BUNDLE.md)."""

import torch


def g(*shape):
    return torch.randn(*shape) * 0.1


def dino_state_dict(E, depth, mlp, patch, grid, dinov2):
    """A DINO (v1) / DINOv2 backbone state_dict as the hub weights files hold it."""
    sd = {"cls_token": g(1, 1, E), "pos_embed": g(1, 1 + grid * grid, E),
          "patch_embed.proj.weight": g(E, 3, patch, patch), "patch_embed.proj.bias": g(E)}
    if dinov2:
        sd["mask_token"] = torch.zeros(1, E)
    for i in range(depth):
        b = f"blocks.{i}."
        sd.update({b + "norm1.weight": 1 + g(E), b + "norm1.bias": g(E),
                   b + "attn.qkv.weight": g(3 * E, E), b + "attn.qkv.bias": g(3 * E),
                   b + "attn.proj.weight": g(E, E), b + "attn.proj.bias": g(E)})
        if dinov2:
            sd.update({b + "ls1.gamma": g(E), b + "ls2.gamma": g(E)})
        sd.update({b + "norm2.weight": 1 + g(E), b + "norm2.bias": g(E),
                   b + "mlp.fc1.weight": g(mlp, E), b + "mlp.fc1.bias": g(mlp),
                   b + "mlp.fc2.weight": g(E, mlp), b + "mlp.fc2.bias": g(E)})
    sd.update({"norm.weight": 1 + g(E), "norm.bias": g(E)})
    return sd


def predictor_state_dict(D, depth, inner, mlp, rows, mask_tokens=None):
    sd = {"pos_embedding": g(1, rows, D)}
    for i in range(depth):
        l = f"transformer.layers.{i}."
        sd.update({l + "0.norm.weight": 1 + g(D), l + "0.norm.bias": g(D),
                   l + "0.to_qkv.weight": g(3 * inner, D),
                   l + "0.to_out.0.weight": g(D, inner), l + "0.to_out.0.bias": g(D),
                   l + "1.net.0.weight": 1 + g(D), l + "1.net.0.bias": g(D),
                   l + "1.net.1.weight": g(mlp, D), l + "1.net.1.bias": g(mlp),
                   l + "1.net.4.weight": g(D, mlp), l + "1.net.4.bias": g(D)})
        if mask_tokens:
            sd[l + "0.bias"] = torch.ones(1, 1, mask_tokens, mask_tokens)
    sd.update({"transformer.norm.weight": 1 + g(D), "transformer.norm.bias": g(D)})
    return sd


def conv1d_state_dict(emb, inp):
    return {"patch_embed.weight": g(emb, inp, 1), "patch_embed.bias": g(emb)}


def decoder_state_dict():
    return {"conv.weight": g(8, 4, 3, 3), "conv.bias": g(8), "quantize.embed": g(16, 8)}


HYDRA_TEMPLATE = """\
ckpt_base_path: ./
training:
  seed: 0
  epochs: 100
  batch_size: 32
  encoder_lr: 1.0e-06
  predictor_lr: 0.0005
img_size: {img_size}
frameskip: {frameskip}
concat_dim: 1
normalize_action: true
action_emb_dim: {action_emb}
num_action_repeat: 1
proprio_emb_dim: {proprio_emb}
num_proprio_repeat: 1
num_hist: {num_hist}
num_pred: 1
has_predictor: true
has_decoder: true
model:
  _target_: models.visual_world_model.VWorldModel
  image_size: ${{img_size}}
  num_hist: ${{num_hist}}
  num_pred: ${{num_pred}}
  train_encoder: false
  train_predictor: true
  train_decoder: true
env:
  name: point_maze
  args: {{}}
  kwargs: {{}}
  dataset:
    _target_: datasets.point_maze_dset.load_point_maze_slice_train_val
    n_rollout: null
    normalize_action: ${{normalize_action}}
    data_path: ${{oc.env:DATASET_DIR}}/point_maze
    split_ratio: 0.9
  decoder_path: null
  num_workers: 16
{env_dims}encoder:
  _target_: models.dino.DinoV2Encoder
  name: {encoder_name}
  feature_key: {feature_key}
action_encoder:
  _target_: models.proprio.ProprioceptiveEmbedding
  num_frames: 1
  tubelet_size: 1
  use_3d_pos: false
proprio_encoder:
  _target_: models.proprio.ProprioceptiveEmbedding
  num_frames: 1
  tubelet_size: 1
  use_3d_pos: false
decoder:
  _target_: models.vqvae.VQVAE
  channel: 384
  n_embed: 2048
predictor:
  _target_: models.vit.ViTPredictor
  depth: {pred_depth}
  heads: {pred_heads}
  mlp_dim: {pred_mlp}
{dim_head}  dropout: 0.1
  emb_dropout: 0
  pool: mean
defaults:
- _self_
- env: point_maze
- encoder: dino
saved_folder: /checkpoint/outputs/point_maze  # where the run wrote its checkpoints
"""


class Spec:
    """One synthetic run: architecture numbers plus what hydra.yaml says."""

    def __init__(self, **kw):
        self.E, self.enc_depth, self.enc_heads, self.enc_mlp = 32, 2, 2, 64
        self.patch, self.img_size, self.grid, self.dinov2 = 8, 64, 4, False
        self.encoder_name = "dino_vitt8"
        self.pred_depth, self.pred_heads, self.dim_head, self.pred_mlp = 2, 3, 8, 64
        self.num_hist, self.frame_pos = 3, False
        self.action_dim, self.frameskip, self.action_emb = 2, 5, 4
        self.proprio_dim, self.proprio_emb = 4, 6
        self.hydra_dims = True           # write env.action_dim / env.proprio_dim into hydra.yaml
        self.hydra_dim_head = True       # write predictor.dim_head (DINO-WM's hydra.yaml has none: default 64)
        self.hydra_overrides = {}
        self.feature_key = "x_norm_patchtokens"
        self.__dict__.update(kw)

    @property
    def G(self):
        return (self.img_size // 16 * self.patch) // self.patch

    @property
    def P(self):
        return self.G * self.G

    @property
    def D(self):
        return self.E + self.proprio_emb + self.action_emb

    @property
    def visual_tokens(self):
        return "cls" if self.feature_key == "x_norm_clstoken" else "patch"

    @property
    def rows(self):
        return self.num_hist if self.frame_pos or self.visual_tokens == "cls" else self.num_hist * self.P

    def hydra_text(self):
        v = dict(img_size=self.img_size, frameskip=self.frameskip, action_emb=self.action_emb,
                 proprio_emb=self.proprio_emb, num_hist=self.num_hist, encoder_name=self.encoder_name,
                 feature_key=self.feature_key, pred_depth=self.pred_depth, pred_heads=self.pred_heads,
                 pred_mlp=self.pred_mlp)
        v.update(self.hydra_overrides)
        v["env_dims"] = (f"  action_dim: {self.action_dim}\n  proprio_dim: {self.proprio_dim}\n"
                         if self.hydra_dims else "")
        v["dim_head"] = f"  dim_head: {self.dim_head}\n" if self.hydra_dim_head else ""
        return HYDRA_TEMPLATE.format(**v)  # env_dims land inside env: (indented, right after its block)

    def dino(self):
        return dino_state_dict(self.E, self.enc_depth, self.enc_mlp, self.patch, self.grid, self.dinov2)

    def predictor(self):
        return predictor_state_dict(self.D, self.pred_depth, self.pred_heads * self.dim_head, self.pred_mlp,
                                    self.rows)

    def action_encoder(self):
        return conv1d_state_dict(self.action_emb, self.frameskip * self.action_dim)

    def proprio_encoder(self):
        return conv1d_state_dict(self.proprio_emb, self.proprio_dim)


def expected_names(spec):
    """The bundle's tensor names per docs/BUNDLE.md."""
    names = ["encoder.cls_token", "encoder.pos_embed", "encoder.patch_embed.proj.weight",
             "encoder.patch_embed.proj.bias"]
    for i in range(spec.enc_depth):
        b = f"encoder.blocks.{i}."
        names += [b + x for x in ("norm1.weight", "norm1.bias", "attn.qkv.weight", "attn.qkv.bias",
                                  "attn.proj.weight", "attn.proj.bias")]
        if spec.dinov2:
            names += [b + "ls1.gamma", b + "ls2.gamma"]
        names += [b + x for x in ("norm2.weight", "norm2.bias", "mlp.fc1.weight", "mlp.fc1.bias",
                                  "mlp.fc2.weight", "mlp.fc2.bias")]
    names += ["encoder.norm.weight", "encoder.norm.bias", "predictor.pos_embedding"]
    for i in range(spec.pred_depth):
        l = f"predictor.transformer.layers.{i}."
        names += [l + x for x in ("0.norm.weight", "0.norm.bias", "0.to_qkv.weight", "0.to_out.0.weight",
                                  "0.to_out.0.bias", "1.net.0.weight", "1.net.0.bias", "1.net.1.weight",
                                  "1.net.1.bias", "1.net.4.weight", "1.net.4.bias")]
    names += ["predictor.transformer.norm.weight", "predictor.transformer.norm.bias",
              "action_encoder.patch_embed.weight", "action_encoder.patch_embed.bias",
              "proprio_encoder.patch_embed.weight", "proprio_encoder.patch_embed.bias"]
    return names
