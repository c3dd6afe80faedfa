"""Disparity for stereo videos of any length: sliding windows as the released evaluator
uses them, replicate padding, and no frame lost (docs/MODEL.md)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from .model import DynamicStereo

MIN_WIDTH = 256  # the coarsest correlation level needs 16 feature columns at 1/16


@dataclass(frozen=True)
class Window:
    """Frames [start, stop) go through the model together; [keep_from, keep_to) of them
    (relative to start) are kept."""

    start: int
    stop: int
    keep_from: int
    keep_to: int

    @property
    def kept(self) -> range:
        return range(self.start + self.keep_from, self.start + self.keep_to)


def plan_windows(n_frames: int, window: int = 20) -> list[Window]:
    """The released evaluator's windows: length ``window``, stride ``window // 2``; the first
    window drops its last ``stride // 2`` frames, later full windows both borders, the last
    window only its first ``stride // 2``, and a tail shorter than the stride is not run.
    Videos shorter than a window (where the released code loses frames) are one window."""
    if n_frames < 1:
        raise ValueError(f"need at least one frame, got {n_frames}")
    if window < 4 or window % 4:
        raise ValueError(f"window must be a multiple of 4 (its kept middle then equals the stride), got {window}")
    if n_frames < window:
        return [Window(0, n_frames, 0, n_frames)]
    stride = window // 2
    margin = stride // 2
    plan = []
    for start in range(0, n_frames, stride):
        length = min(window, n_frames - start)
        if not plan:
            plan.append(Window(start, start + length, 0, length - margin))
        elif length >= stride:
            plan.append(Window(start, start + length, margin, length if length < window else length - margin))
    return plan


def pad_amounts(height: int, width: int, multiple: int = 32, min_width: int = MIN_WIDTH) -> tuple[int, int, int, int]:
    """(left, right, top, bottom) padding to multiples of ``multiple`` (and ``min_width``),
    split evenly with the odd pixel on the right / bottom, as the released InputPadder does."""
    pad_h = -height % multiple
    pad_w = max(-width % multiple, min_width - width)
    return pad_w // 2, pad_w - pad_w // 2, pad_h // 2, pad_h - pad_h // 2


@torch.no_grad()
def infer_video(model: DynamicStereo, left: torch.Tensor, right: torch.Tensor, iters: int = 20,
                window: int = 20, device: str | torch.device | None = None, progress=None) -> torch.Tensor:
    """left, right (T, 3, H, W) in [0, 255] -> positive disparity (T, H, W) float32 on the CPU.

    ``window`` frames are held in memory at once (memory grows linearly with it: see
    docs/MODEL.md for the figures); the released setting is 20. ``progress`` is called with
    the number of frames kept after each window."""
    if left.shape != right.shape or left.dim() != 4 or left.shape[1] != 3:
        raise ValueError(f"expected left and right of shape (T, 3, H, W), got {tuple(left.shape)} and {tuple(right.shape)}")
    model.eval()
    device = device or next(model.parameters()).device
    n, _, h, w = left.shape
    pl, pr, pt, pb = pad_amounts(h, w)
    out = torch.empty(n, h, w)
    for win in plan_windows(n, window):
        clip = [F.pad(x[win.start:win.stop].to(device, torch.float32), (pl, pr, pt, pb), mode="replicate")[None]
                for x in (left, right)]
        flow_x = model(*clip, iters=iters, test_mode=True)[:, 0, 0]  # (T, H, W)
        disparity = flow_x[:, pt:pt + h, pl:pl + w].abs().cpu()
        out[win.start + win.keep_from:win.start + win.keep_to] = disparity[win.keep_from:win.keep_to]
        if progress is not None:
            progress(win.keep_to - win.keep_from)
    return out
