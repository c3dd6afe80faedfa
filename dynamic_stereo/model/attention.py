"""Attention layers of the SST blocks and the coarsest update block.

Spatial and stereo attention are LoFTR-style linear attention layers; temporal attention
is softmax attention over the T frames of each pixel. The released temporal attention owns
a ``qkv`` projection that its forward pass never uses (queries, keys and values are the
normalised input itself): it is kept so checkpoints load strictly, and left unused."""

from __future__ import annotations

import math

import torch
from torch import nn


def sine_position_encoding(channels: int, height: int, width: int, device=None) -> torch.Tensor:
    """LoFTR's 2-D sine encoding (its corrected variant), (1, channels, height, width):
    channel 4k/4k+1 hold sin/cos of x * f_k, 4k+2/4k+3 of y * f_k, positions counted from 1."""
    freqs = torch.exp(torch.arange(0, channels // 2, 2, device=device).float() * (-math.log(10000.0) / (channels // 2)))
    freqs = freqs[:, None, None]
    x = torch.arange(1, width + 1, device=device).float()[None, None, :].expand(1, height, width)
    y = torch.arange(1, height + 1, device=device).float()[None, :, None].expand(1, height, width)
    pe = torch.zeros(channels, height, width, device=device)
    pe[0::4], pe[1::4] = torch.sin(x * freqs), torch.cos(x * freqs)
    pe[2::4], pe[3::4] = torch.sin(y * freqs), torch.cos(y * freqs)
    return pe[None]


def linear_attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
    """Linear attention ("Transformers are RNNs") with the elu(x)+1 feature map.
    q (N, L, H, D), k and v (N, S, H, D) -> (N, L, H, D)."""
    q, k = nn.functional.elu(q) + 1, nn.functional.elu(k) + 1
    length = v.shape[1]
    kv = torch.einsum("nshd,nshv->nhdv", k, v / length)
    z = 1 / (torch.einsum("nlhd,nhd->nlh", q, k.sum(dim=1)) + eps)
    return torch.einsum("nlhd,nhdv,nlh->nlhv", q, kv, z) * length


class LinearAttentionLayer(nn.Module):
    """One LoFTR encoder layer: x attends to source; message -> LayerNorm -> MLP on
    [x, message] -> LayerNorm -> residual. x (N, L, C), source (N, S, C)."""

    def __init__(self, dim: int = 256, heads: int = 8):
        super().__init__()
        self.heads = heads
        self.q_proj = nn.Linear(dim, dim, bias=False)
        self.k_proj = nn.Linear(dim, dim, bias=False)
        self.v_proj = nn.Linear(dim, dim, bias=False)
        self.merge = nn.Linear(dim, dim, bias=False)
        self.mlp = nn.Sequential(nn.Linear(2 * dim, 2 * dim, bias=False), nn.ReLU(), nn.Linear(2 * dim, dim, bias=False))
        self.norm1 = nn.LayerNorm(dim)
        self.norm2 = nn.LayerNorm(dim)

    def forward(self, x: torch.Tensor, source: torch.Tensor) -> torch.Tensor:
        n, _, c = x.shape
        split = lambda t: t.view(n, -1, self.heads, c // self.heads)  # noqa: E731
        message = linear_attention(split(self.q_proj(x)), split(self.k_proj(source)), split(self.v_proj(source)))
        message = self.norm1(self.merge(message.reshape(n, -1, c)))
        return x + self.norm2(self.mlp(torch.cat([x, message], dim=2)))


class FeatureTransformer(nn.Module):
    """One self or cross linear-attention layer applied to both views (N, L, C).
    ``cross`` is sequential: left attends to right, then right to the updated left."""

    def __init__(self, kind: str, dim: int = 256, heads: int = 8):
        super().__init__()
        if kind not in ("self", "cross"):
            raise ValueError(f"kind must be 'self' or 'cross', got {kind!r}")
        self.kind = kind
        self.layers = nn.ModuleList([LinearAttentionLayer(dim, heads)])
        for p in self.parameters():
            if p.dim() > 1:
                nn.init.xavier_uniform_(p)

    def forward(self, left: torch.Tensor, right: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        for layer in self.layers:
            if self.kind == "self":
                left, right = layer(left, left), layer(right, right)
            else:
                left = layer(left, right)
                right = layer(right, left)
        return left, right


class TemporalSelfAttention(nn.Module):
    """The released "Attention" module: heads of the input itself, softmax over T."""

    def __init__(self, dim: int = 256, heads: int = 8):
        super().__init__()
        self.heads = heads
        self.scale = (dim // heads) ** -0.5
        self.qkv = nn.Linear(dim, 3 * dim, bias=False)  # in the checkpoint, unused by the released forward
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, t, c = x.shape
        heads = x.reshape(n, t, self.heads, c // self.heads).permute(0, 2, 1, 3)
        weights = (heads @ heads.transpose(-2, -1) * self.scale).softmax(dim=-1)
        return self.proj((weights @ heads).transpose(1, 2).reshape(n, t, c))


class TimeAttention(nn.Module):
    """Residual attention across the T frames of every pixel: (B*T, C, h, w) -> same.
    The output layer starts at zero, so a fresh block is the identity."""

    def __init__(self, dim: int = 256, heads: int = 8):
        super().__init__()
        self.temporal_attn = TemporalSelfAttention(dim, heads)
        self.temporal_fc = nn.Linear(dim, dim)
        self.temporal_norm1 = nn.LayerNorm(dim)
        nn.init.zeros_(self.temporal_fc.weight)
        nn.init.zeros_(self.temporal_fc.bias)

    def forward(self, x: torch.Tensor, n_frames: int) -> torch.Tensor:
        bt, c, h, w = x.shape
        per_pixel = x.view(bt // n_frames, n_frames, c, h * w).permute(0, 3, 1, 2).reshape(-1, n_frames, c)
        per_pixel = per_pixel + self.temporal_fc(self.temporal_attn(self.temporal_norm1(per_pixel)))
        return per_pixel.view(bt // n_frames, h * w, n_frames, c).permute(0, 2, 3, 1).reshape(bt, c, h, w)


class SpaceAttention(nn.Module):
    """Linear self-attention over the pixels of each frame: (N, C, h, w) -> same."""

    def __init__(self, dim: int = 256, heads: int = 8):
        super().__init__()
        self.encoder_layer = LinearAttentionLayer(dim, heads)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, c, h, w = x.shape
        tokens = x.flatten(2).transpose(1, 2)
        return self.encoder_layer(tokens, tokens).transpose(1, 2).reshape(n, c, h, w)
