"""Predictor stand-in: state_dict keys pos_embedding, transformer.layers.i.0.*, .1.net.*, transformer.norm.*"""
import torch
from torch import nn


def frame_causal_mask(num_patches, num_frames):
    rows = torch.arange(num_frames).repeat_interleave(num_patches)
    return (rows[None, :] <= rows[:, None]).float()[None, None]


class FeedForward(nn.Module):
    def __init__(self, dim, hidden_dim, dropout=0.0):
        super().__init__()
        self.net = nn.Sequential(nn.LayerNorm(dim), nn.Linear(dim, hidden_dim), nn.GELU(), nn.Dropout(dropout),
                                 nn.Linear(hidden_dim, dim), nn.Dropout(dropout))

    def forward(self, x):
        return self.net(x)


class Attention(nn.Module):
    def __init__(self, dim, heads=8, dim_head=64, dropout=0.0, num_patches=1, num_frames=1):
        super().__init__()
        inner = heads * dim_head
        self.heads = heads
        self.scale = dim_head ** -0.5
        self.norm = nn.LayerNorm(dim)
        self.attend = nn.Softmax(dim=-1)
        self.dropout = nn.Dropout(dropout)
        self.to_qkv = nn.Linear(dim, inner * 3, bias=False)
        self.to_out = nn.Sequential(nn.Linear(inner, dim), nn.Dropout(dropout))
        # The frame-causal mask as a buffer: appears in state_dict as layers.i.0.bias; the exporter drops it.
        self.register_buffer("bias", frame_causal_mask(num_patches, num_frames))


class Transformer(nn.Module):
    def __init__(self, dim, depth, heads, dim_head, mlp_dim, dropout=0.0, num_patches=1, num_frames=1):
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.layers = nn.ModuleList([
            nn.ModuleList([Attention(dim, heads, dim_head, dropout, num_patches, num_frames),
                           FeedForward(dim, mlp_dim, dropout)]) for _ in range(depth)])


class ViTPredictor(nn.Module):
    def __init__(self, *, num_patches, num_frames, dim, depth, heads, mlp_dim, pool="mean", dim_head=64,
                 dropout=0.0, emb_dropout=0.0, frame_pos=False):
        super().__init__()
        rows = num_frames if frame_pos else num_frames * num_patches
        self.pos_embedding = nn.Parameter(torch.randn(1, rows, dim))
        self.dropout = nn.Dropout(emb_dropout)
        self.transformer = Transformer(dim, depth, heads, dim_head, mlp_dim, dropout, num_patches, num_frames)
        self.pool = pool
