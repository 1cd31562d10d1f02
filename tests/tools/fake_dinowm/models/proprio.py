"""Action / proprio encoder stand-in: patch_embed is a Conv1d (emb_dim, in, 1)."""
from torch import nn


class ProprioceptiveEmbedding(nn.Module):
    def __init__(self, num_frames=1, tubelet_size=1, in_chans=8, emb_dim=10, use_3d_pos=False):
        super().__init__()
        self.num_frames = num_frames
        self.emb_dim = emb_dim
        self.patch_embed = nn.Conv1d(in_chans, emb_dim, kernel_size=tubelet_size, stride=tubelet_size)
