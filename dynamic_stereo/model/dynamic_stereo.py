"""DynamicStereo (Karaev et al., CVPR 2023) as released: the module tree matches the
released state_dict key for key, and the forward pass reproduces the released one,
quirks included (docs/MODEL.md)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

from .attention import FeatureTransformer, TimeAttention, sine_position_encoding
from .correlation import CorrelationPyramid1D
from .encoder import FeatureEncoder
from .update import UpdateBlock3D


@dataclass(frozen=True)
class ModelConfig:
    """The released configuration (the only one its checkpoints fit)."""

    num_frames: int = 5      # length of the learned time embedding
    feature_dim: int = 256
    hidden_dim: int = 128
    sst_blocks: int = 4
    heads: int = 8
    corr_levels: int = 4
    corr_radius: int = 4

    def to_dict(self) -> dict:
        return asdict(self)


def convex_upsample(flow: torch.Tensor, mask: torch.Tensor, rate: int = 4) -> torch.Tensor:
    """(N, 2, H, W) flow and (N, 9 rate^2, H, W) mask -> (N, 2, rate H, rate W) flow in the
    finer grid's pixels: each fine pixel is a softmax-weighted mix of its coarse 3x3 neighbours."""
    n, _, h, w = flow.shape
    weights = torch.softmax(mask.view(n, 1, 9, rate, rate, h, w), dim=2)
    neighbours = F.unfold(rate * flow, [3, 3], padding=1).view(n, 2, 9, 1, 1, h, w)
    up = torch.sum(weights * neighbours, dim=2).permute(0, 1, 4, 2, 5, 3)
    return up.reshape(n, 2, rate * h, rate * w)


def resize(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    return F.interpolate(x, size=size, mode="bilinear", align_corners=True)


def hidden_and_context(features: torch.Tensor, hidden_dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Context comes from the left features themselves: tanh half for the GRU state, relu half as input."""
    net, inp = torch.split(features, [hidden_dim, features.shape[1] - hidden_dim], dim=1)
    return torch.tanh(net), F.relu(inp)


class DynamicStereo(nn.Module):
    """Disparity for stereo clips. ``forward(left, right)`` takes (B, T, 3, H, W) in
    [0, 255], H and W multiples of 16, W >= 256, and returns the x-component of the
    left-to-right flow, i.e. *negative* disparity: in test mode the final estimate
    (T, B, 1, H, W); in training mode every estimate of the cascade
    (2 (iters // 2) + iters, T, B, 1, H, W)."""

    def __init__(self, config: ModelConfig = ModelConfig()):
        super().__init__()
        c = self.config = config
        corr_channels = c.corr_levels * (2 * c.corr_radius + 1)
        self.fnet = FeatureEncoder(c.feature_dim)
        self.time_embed = nn.Parameter(torch.zeros(1, c.num_frames, c.feature_dim))
        self.update_block16 = UpdateBlock3D(c.hidden_dim, corr_channels, with_attention=True)
        self.update_block08 = UpdateBlock3D(c.hidden_dim, corr_channels)
        self.update_block04 = UpdateBlock3D(c.hidden_dim, corr_channels)
        self.self_attn_blocks = nn.ModuleList([FeatureTransformer("self", c.feature_dim, c.heads) for _ in range(c.sst_blocks)])
        self.cross_attn_blocks = nn.ModuleList([FeatureTransformer("cross", c.feature_dim, c.heads) for _ in range(c.sst_blocks)])
        self.time_attn_blocks = nn.ModuleList([TimeAttention(c.feature_dim, c.heads) for _ in range(c.sst_blocks)])

    def no_weight_decay(self) -> set[str]:
        return {"time_embed"}

    def _time_embedding(self, n_frames: int) -> torch.Tensor:
        """(1, T, C); other lengths than the trained one resize it by nearest neighbour, as released."""
        if n_frames == self.config.num_frames:
            return self.time_embed
        return F.interpolate(self.time_embed.transpose(1, 2), size=n_frames, mode="nearest").transpose(1, 2)

    def _sst(self, left: torch.Tensor, right: torch.Tensor, n_frames: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Position and time embedding, then the stacked self / stereo-cross / temporal attention."""
        bt, c, h, w = left.shape
        pos = sine_position_encoding(c, h, w, left.device)
        time = self._time_embedding(n_frames)[0].repeat(bt // n_frames, 1)[..., None, None]  # (B*T, C, 1, 1)
        left, right = left + pos + time, right + pos + time
        for self_attn, cross_attn, time_attn in zip(self.self_attn_blocks, self.cross_attn_blocks, self.time_attn_blocks):
            tl, tr = (x.flatten(2).transpose(1, 2) for x in (left, right))
            tl, tr = cross_attn(*self_attn(tl, tr))
            left, right = (x.transpose(1, 2).reshape(bt, c, h, w) for x in (tl, tr))
            left, right = time_attn(left, n_frames), time_attn(right, n_frames)
        return left, right

    @staticmethod
    def _refine(block, net, inp, corr, flow, n_frames: int, steps: int, keep_all: bool):
        """``steps`` updates of one stage: the hidden state, the last estimate convex-upsampled
        x4, and (when ``keep_all``) every upsampled estimate; masks only where they are used."""
        upsampled = []
        for i in range(steps):
            needed = keep_all or i == steps - 1
            flow = flow.detach()
            net, mask, delta = block(net, inp, corr(flow), flow, n_frames, with_mask=needed)
            flow = flow + delta
            if needed:
                up = convex_upsample(flow, mask)
                if keep_all:
                    upsampled.append(up)
        return net, up, upsampled

    def forward(self, left: torch.Tensor, right: torch.Tensor, iters: int = 10, test_mode: bool = False):
        b, t, _, h, w = left.shape
        if h % 16 or w % 16 or w < 256:
            raise ValueError(f"input {w}x{h}: width and height must be multiples of 16 and the width at least 256 "
                             "(pad it, as dynamic_stereo.inference.infer_video does)")
        if iters < 2:
            raise ValueError(f"iters must be at least 2 (the coarse stages run iters // 2 steps), got {iters}")
        hd, cfg = self.config.hidden_dim, self.config
        images = 2 * (torch.cat([left.reshape(b * t, 3, h, w), right.reshape(b * t, 3, h, w)]) / 255.0) - 1.0
        fmap_left, fmap_right = self.fnet(images).split(b * t)
        net04, inp04 = hidden_and_context(fmap_left, hd)

        f16_left, f16_right = self._sst(F.avg_pool2d(fmap_left, 4, stride=4), F.avg_pool2d(fmap_right, 4, stride=4), t)
        net16, inp16 = hidden_and_context(f16_left, hd)
        size08 = (fmap_left.shape[2] // 2, fmap_left.shape[3] // 2)
        f08_left = (F.avg_pool2d(fmap_left, 2, stride=2) + resize(f16_left, size08)) / 2
        f08_right = (F.avg_pool2d(fmap_right, 2, stride=2) + resize(f16_right, size08)) / 2
        net08, inp08 = hidden_and_context(f08_left, hd)

        levels = dict(levels=cfg.corr_levels, radius=cfg.corr_radius)
        corr04 = CorrelationPyramid1D(fmap_left, fmap_right, **levels)
        corr08 = CorrelationPyramid1D(f08_left, f08_right, **levels)
        corr16 = CorrelationPyramid1D(f16_left, f16_right, **levels)
        # Test mode computes only what its one output needs (the same numbers): upsampling
        # masks and full-size estimates at each stage's last step, where they carry over.
        keep_all = not test_mode

        # 1/16: estimates upsampled x4 convexly (to 1/4), then x4 bilinearly.
        flow16 = torch.zeros(b * t, 2, *f16_left.shape[2:], device=left.device)
        net16, flow, ups16 = self._refine(self.update_block16, net16, inp16, corr16, flow16, t, iters // 2, keep_all)
        # Carry-over to the next stage is sign-flipped in the released model (and trained so).
        flow08 = -(size08[0] / flow.shape[2]) * resize(flow, size08)
        net08 = (net08 + resize(net16, (2 * net16.shape[2], 2 * net16.shape[3]))) / 2

        # 1/8: convex x4 (to 1/2), then x2 bilinearly.
        net08, flow, ups08 = self._refine(self.update_block08, net08, inp08, corr08, flow08, t, iters // 2, keep_all)
        flow04 = -(fmap_left.shape[2] / flow.shape[2]) * resize(flow, fmap_left.shape[2:])
        net04 = (net04 + resize(net08, (2 * net08.shape[2], 2 * net08.shape[3]))) / 2

        # 1/4: convex x4 to full resolution.
        _, flow, ups04 = self._refine(self.update_block04, net04, inp04, corr04, flow04, t, iters, keep_all)

        per_clip = lambda x: x.view(b, t, *x.shape[1:]).transpose(0, 1)  # noqa: E731  (B*T, ...) -> (T, B, ...)
        if test_mode:
            return per_clip(flow[:, :1])
        predictions = ([4 * resize(f, (4 * f.shape[2], 4 * f.shape[3])) for f in ups16]
                       + [2 * resize(f, (2 * f.shape[2], 2 * f.shape[3])) for f in ups08] + ups04)
        return torch.stack([per_clip(p[:, :1]) for p in predictions])
