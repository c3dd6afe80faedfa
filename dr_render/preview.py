"""A preview video of one rendered sequence: per frame a 3x3 grid of the left view's ground
truth beside both images, so a user sees the sequence move and the ground truth line up with
it without writing code.

Rows: left RGB, right RGB, disparity (one colour scale for the whole sequence, with its legend);
forward optical flow (the Middlebury wheel, drawn in the corner, one scale per sequence),
instance ids, the foreground mask over the image; occlusions (left pixels hidden in the right
view, at t+1, at t-1) over the image. A header gives scene, seed, frame and time."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .io.sequence import Sequence, SequenceError
from .io.video import write_video
from .visualize import colour_bar, disparity_colours, flow_colours, flow_wheel_legend, id_colours, label, overlay

DEFAULT_NAME = "preview.webm"
TILE_WIDTH = (320, 640)  # tiles are the render scaled into this range of widths
SCALE_FRAMES = 8  # frames sampled for the sequence's disparity and flow scales
TILES = ("left RGB", "right RGB", "disparity (left)", "forward flow (left)", "instance ids", "foreground mask",
         "occluded in the right view", "occluded at t+1", "occluded at t-1")


def _percentile(seq: Sequence, kind: str, magnitude, floor: float) -> float:
    """The 99th percentile of ``magnitude`` of ``kind`` over frames spread through the sequence."""
    n = seq.n_frames
    values = []
    for frame in np.unique(np.linspace(0, n - 1, min(n, SCALE_FRAMES)).round().astype(int)):
        if seq.has("left", kind, int(frame)):
            values.append(magnitude(seq.load("left", kind, int(frame))).ravel())
    finite = np.concatenate(values) if values else np.zeros(1)
    finite = finite[np.isfinite(finite)]
    return max(float(np.percentile(finite, 99)) if finite.size else 0.0, floor)


class PreviewGrid:
    """Draws the grid of one frame at a time, with the sequence's fixed scales."""

    def __init__(self, seq: Sequence):
        self.seq = seq
        width, height = int(seq.metadata["width"]), int(seq.metadata["height"])
        tile_w = int(np.clip(width, *TILE_WIDTH))
        self.tile = (tile_w, int(round(height * tile_w / width)))
        self.max_disparity = _percentile(seq, "disparity", lambda d: d, 1.0)
        self.max_flow = _percentile(seq, "flow_fwd", lambda f: np.hypot(f[..., 0], f[..., 1]), 1.0)
        self.text = self.tile[0] / 640

    def _load(self, view: str, kind: str, frame: int) -> np.ndarray | None:
        if not self.seq.has(view, kind, frame):
            return None
        return self.seq.load(view, kind, frame)

    def _fit(self, image: np.ndarray | None, title: str, missing: str = "not stored") -> np.ndarray:
        tw, th = self.tile
        if image is None:
            tile = np.full((th, tw, 3), 40, np.uint8)
            label(tile, missing, (10, th // 2), 0.8 * self.text + 0.2)
        else:
            interp = cv2.INTER_NEAREST if image.shape[1] < tw else cv2.INTER_AREA
            tile = cv2.resize(image, (tw, th), interpolation=interp)
        label(tile, title, (8, int(26 * self.text) + 10), 0.7 * self.text + 0.15)
        return tile

    def _disparity_legend(self, tile: np.ndarray) -> None:
        tw, th = self.tile
        pad, bar_w, bar_h = max(4, tw // 80), tw // 2, max(6, th // 20)
        tile[th - pad - bar_h:th - pad, pad:pad + bar_w] = colour_bar(bar_w, bar_h, self.max_disparity)
        label(tile, f"0 .. {self.max_disparity:.1f} px", (2 * pad + bar_w, th - pad), 0.55 * self.text + 0.15)

    def _flow_legend(self, tile: np.ndarray) -> None:
        tw, th = self.tile
        pad, size = max(4, tw // 80), max(24, th // 4)
        wheel = flow_wheel_legend(size, self.max_flow)
        corner = tile[th - pad - size:th - pad, tw - pad - size:tw - pad]
        corner[:] = np.where(wheel.any(axis=2, keepdims=True), wheel, corner)
        scale = 0.55 * self.text + 0.15
        label(tile, f"{self.max_flow:.1f} px", (tw - 2 * pad - size - int(90 * scale), th - pad), scale)

    def frame(self, k: int) -> np.ndarray:
        """The grid of frame ``k`` as (H, W, 3) uint8 RGB."""
        left, right = self._load("left", "rgb_png", k), self._load("right", "rgb_png", k)
        if left is None or right is None:
            raise SequenceError(f"{self.seq.root.name}: frame {k} has no RGB images; render it first")
        disparity, flow = self._load("left", "disparity", k), self._load("left", "flow_fwd", k)
        ids, mask = self._load("left", "instance", k), self._load("left", "mask", k)
        tiles = [self._fit(left, TILES[0]), self._fit(right, TILES[1]),
                 self._fit(None if disparity is None else disparity_colours(disparity, self.max_disparity), TILES[2]),
                 self._fit(None if flow is None else flow_colours(flow, self.max_flow), TILES[3],
                           "none at the last frame" if k == self.seq.n_frames - 1 else "not stored"),
                 self._fit(None if ids is None else id_colours(ids), TILES[4]),
                 self._fit(None if mask is None else overlay(left, mask, (255, 60, 200)), TILES[5])]
        for title, kind, colour in zip(TILES[6:], ("occlusion_stereo", "occlusion_fwd", "occlusion_bwd"),
                                       ((255, 80, 40), (40, 220, 90), (60, 140, 255))):
            occluded = self._load("left", kind, k)
            edge = (kind == "occlusion_fwd" and k == self.seq.n_frames - 1) or (kind == "occlusion_bwd" and k == 0)
            tiles.append(self._fit(None if occluded is None else overlay(left, occluded, colour), title,
                                   "none at this end" if edge else "not stored"))
        if disparity is not None:
            self._disparity_legend(tiles[2])
        if flow is not None:
            self._flow_legend(tiles[3])
        rows = [np.concatenate(tiles[r * 3:r * 3 + 3], axis=1) for r in range(3)]
        return np.concatenate([self._header(k, rows[0].shape[1])] + rows, axis=0)

    def _header(self, k: int, width: int) -> np.ndarray:
        meta = self.seq.metadata
        bar = np.full((int(40 * self.text) + 12, width, 3), 20, np.uint8)
        text = (f"{meta.get('scene', '?')}  seed {meta.get('seed', '?')}  frame {k} / {self.seq.n_frames - 1}  "
                f"t = {k / float(meta.get('fps', 30.0)):.3f} s  baseline {float(meta.get('baseline_m', 0)) * 100:.1f} cm")
        label(bar, text, (8, bar.shape[0] - int(12 * self.text) - 4), 0.75 * self.text + 0.2)
        return bar


def write_preview(seq_dir: str | Path, out: str | Path | None = None) -> tuple[Path, int]:
    """Write the sequence's preview video (default ``SEQ/preview.webm``); (its path, frames)."""
    seq = Sequence(seq_dir)
    grid = PreviewGrid(seq)
    path = Path(out) if out is not None else seq.root / DEFAULT_NAME
    frames = (grid.frame(k) for k in range(seq.n_frames) if seq.layout.path("left", "rgb_png", k).is_file())
    return path, write_video(path, frames, float(seq.metadata.get("fps", 30.0)))
