"""1-D (same-row) correlation pyramid: the model's hot spot behind one signature, so a
faster implementation can replace it. Built once per forward pass from both views'
features; each call looks up ``2 * radius + 1`` samples per level around ``x + flow_x``."""

from __future__ import annotations

import torch
import torch.nn.functional as F


class CorrelationPyramid1D:
    """fmap_left, fmap_right (N, C, H, W) -> lookups (N, levels * (2 radius + 1), H, W).

    Level 0 holds the dot products of every left pixel with every right pixel of its row,
    divided by sqrt(C); level i averages pairs of right pixels i times (odd widths drop
    their last column). Samples are linear interpolations between right pixels, zero
    outside the row. Channel order: level-major, offsets -radius..radius."""

    def __init__(self, fmap_left: torch.Tensor, fmap_right: torch.Tensor, levels: int = 4, radius: int = 4):
        n, c, h, w = fmap_left.shape
        if fmap_right.shape[-1] < 2**levels:  # the coarsest level needs two samples to interpolate
            raise ValueError(f"features {fmap_right.shape[-1]} px wide are too narrow for {levels} correlation "
                             f"levels: give at least {2**levels}")
        self.levels, self.radius = levels, radius
        corr = torch.einsum("nchx,nchy->nhxy", fmap_left, fmap_right) / torch.sqrt(torch.tensor(float(c)))
        corr = corr.reshape(n * h * w, 1, 1, fmap_right.shape[-1])
        self.pyramid = [corr]
        for _ in range(levels - 1):
            corr = F.avg_pool2d(corr, [1, 2], stride=[1, 2])
            self.pyramid.append(corr)
        self.x = torch.arange(w, device=fmap_left.device, dtype=torch.float32).expand(n, 1, h, w)

    def __call__(self, flow: torch.Tensor) -> torch.Tensor:
        """flow (N, 2+, H, W): only its x-component moves the lookup."""
        n, _, h, w = flow.shape
        x = (self.x + flow[:, :1]).permute(0, 2, 3, 1).reshape(n * h * w, 1, 1, 1)
        offsets = torch.linspace(-self.radius, self.radius, 2 * self.radius + 1, device=flow.device).view(1, 1, -1, 1)
        samples = []
        for level, corr in enumerate(self.pyramid):
            x_level = offsets + x / 2**level
            width = corr.shape[-1]
            grid = torch.cat([2 * x_level / (width - 1) - 1, torch.zeros_like(x_level)], dim=-1)
            samples.append(F.grid_sample(corr, grid, align_corners=True).view(n, h, w, -1))
        return torch.cat(samples, dim=-1).permute(0, 3, 1, 2).contiguous().float()
