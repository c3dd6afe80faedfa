"""Recurrent update blocks: motion encoder, a GRU with separable 3-D gates over
(W, H, T), a 3-D head for the disparity step and a 2-D head for the convex upsampling mask."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .attention import SpaceAttention, TimeAttention


class MotionEncoder(nn.Module):
    """Correlation (36) and current flow (2) -> 128 motion features (126 + the flow itself)."""

    def __init__(self, corr_channels: int = 36):
        super().__init__()
        self.convc1 = nn.Conv2d(corr_channels, 256, 1)
        self.convc2 = nn.Conv2d(256, 192, 3, padding=1)
        self.convf1 = nn.Conv2d(2, 128, 7, padding=3)
        self.convf2 = nn.Conv2d(128, 64, 3, padding=1)
        self.conv = nn.Conv2d(64 + 192, 128 - 2, 3, padding=1)

    def forward(self, flow: torch.Tensor, corr: torch.Tensor) -> torch.Tensor:
        cor = F.relu(self.convc2(F.relu(self.convc1(corr))))
        flo = F.relu(self.convf2(F.relu(self.convf1(flow))))
        return torch.cat([F.relu(self.conv(torch.cat([cor, flo], dim=1))), flow], dim=1)


class SeparableConvGRU3D(nn.Module):
    """GRU over (B, C, T, H, W) whose gates are three passes of 5-tap convolutions:
    along W, then H, then T."""

    KERNELS = {"1": (1, 1, 5), "2": (1, 5, 1), "3": (5, 1, 1)}

    def __init__(self, hidden_dim: int = 128, input_dim: int = 256):
        super().__init__()
        for suffix, kernel in self.KERNELS.items():
            padding = tuple(k // 2 for k in kernel)
            for gate in "zrq":
                setattr(self, f"conv{gate}{suffix}", nn.Conv3d(hidden_dim + input_dim, hidden_dim, kernel, padding=padding))

    def forward(self, h: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        for suffix in self.KERNELS:
            hx = torch.cat([h, x], dim=1)
            z = torch.sigmoid(getattr(self, f"convz{suffix}")(hx))
            r = torch.sigmoid(getattr(self, f"convr{suffix}")(hx))
            q = torch.tanh(getattr(self, f"convq{suffix}")(torch.cat([r * h, x], dim=1)))
            h = (1 - z) * h + z * q
        return h


class FlowHead3D(nn.Module):
    def __init__(self, input_dim: int = 128, hidden_dim: int = 256):
        super().__init__()
        self.conv1 = nn.Conv3d(input_dim, hidden_dim, 3, padding=1)
        self.conv2 = nn.Conv3d(hidden_dim, 2, 3, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv2(F.relu(self.conv1(x)))


def to_video(x: torch.Tensor, n_frames: int) -> torch.Tensor:
    """(B*T, C, H, W) -> (B, C, T, H, W)."""
    bt, c, h, w = x.shape
    return x.view(bt // n_frames, n_frames, c, h, w).transpose(1, 2)


def from_video(x: torch.Tensor) -> torch.Tensor:
    """(B, C, T, H, W) -> (B*T, C, H, W)."""
    b, c, t, h, w = x.shape
    return x.transpose(1, 2).reshape(b * t, c, h, w)


class UpdateBlock3D(nn.Module):
    """One refinement step for a whole clip: returns the new hidden state, the convex
    upsampling mask (x0.25, as released; None unless ``with_mask``) and the flow step, all
    (B*T, ., H, W).
    ``with_attention`` adds time then space attention on the GRU input (the 1/16 block)."""

    def __init__(self, hidden_dim: int = 128, corr_channels: int = 36, upsample: int = 4, with_attention: bool = False):
        super().__init__()
        self.encoder = MotionEncoder(corr_channels)
        self.gru = SeparableConvGRU3D(hidden_dim, 128 + hidden_dim)
        self.flow_head = FlowHead3D(hidden_dim, 256)
        self.mask = nn.Sequential(nn.Conv2d(hidden_dim, hidden_dim + 128, 3, padding=1), nn.ReLU(inplace=True),
                                  nn.Conv2d(hidden_dim + 128, upsample**2 * 9, 1))
        self.with_attention = with_attention
        if with_attention:
            self.time_attn = TimeAttention(hidden_dim + 128)
            self.space_attn = SpaceAttention(hidden_dim + 128)

    def forward(self, net, inp, corr, flow, n_frames: int, with_mask: bool = True):
        x = torch.cat([inp, self.encoder(flow, corr)], dim=1)
        if self.with_attention:
            x = self.space_attn(self.time_attn(x, n_frames))
        net = self.gru(to_video(net, n_frames), to_video(x, n_frames))
        delta = from_video(self.flow_head(net))
        net = from_video(net)
        return net, 0.25 * self.mask(net) if with_mask else None, delta
