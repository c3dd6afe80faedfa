"""Stereo video in and disparity out for dr-infer: a folder of left/right frames or videos,
or anything the dataset API reads (a rendered sequence, a Dynamic Replica split)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from dr_render.data.readers import DataError, open_sequences
from dr_render.io.exr import write_exr
from dr_render.io.video import write_video
from dr_render.visualize import disparity_colours
from dr_render.io.files import atomic_write, save_png

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}
VIDEO_SUFFIXES = {".mp4", ".avi", ".mov", ".mkv", ".webm"}


def _frames_of_folder(folder: Path, limit: int | None) -> list[np.ndarray]:
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)[:limit]
    frames = [cv2.imread(str(p), cv2.IMREAD_COLOR) for p in files]
    if any(f is None for f in frames):
        raise DataError(f"could not read every image in {folder}")
    return [cv2.cvtColor(f, cv2.COLOR_BGR2RGB) for f in frames]


def _frames_of_video(path: Path, limit: int | None) -> list[np.ndarray]:
    capture, frames = cv2.VideoCapture(str(path)), []
    while limit is None or len(frames) < limit:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
    capture.release()
    if not frames:
        raise DataError(f"could not read any frame of {path}")
    return frames


def _view_source(root: Path, view: str) -> Path | None:
    if (root / view).is_dir():
        return root / view
    videos = [p for p in root.glob(f"{view}.*") if p.suffix.lower() in VIDEO_SUFFIXES]
    return videos[0] if videos else None


def read_stereo_video(path: str | Path, limit: int | None = None) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """[(name, left, right)] with (T, H, W, 3) uint8 RGB views. ``path`` is a dataset root
    (a rendered sequence, a Dynamic Replica split, ...) or a folder holding ``left/`` and
    ``right/`` image folders or ``left.mp4``/``right.mp4``-style videos."""
    root = Path(path)
    if not root.exists():
        raise DataError(f"{root} does not exist")
    try:
        sequences = open_sequences(root)
    except DataError as exc:
        sources = {v: _view_source(root, v) for v in ("left", "right")}
        if not all(sources.values()):
            raise DataError(f"{root} holds neither left/ and right/ frames (or left.mp4 and right.mp4) nor a "
                            f"dataset sequence ({exc})") from exc
        read = {v: (_frames_of_folder if s.is_dir() else _frames_of_video)(s, limit) for v, s in sources.items()}
        n = min(len(read["left"]), len(read["right"]))
        if n == 0 or read["left"][0].shape != read["right"][0].shape:
            raise DataError(f"{root}: left and right must hold frames of the same size") from exc
        return [(root.name, np.stack(read["left"][:n]), np.stack(read["right"][:n]))]
    out = []
    for seq in sequences:
        frames = [seq.frame(i)["img"] for i in range(min(seq.n_frames, limit or seq.n_frames))]
        out.append((seq.name, np.stack([f[0] for f in frames]), np.stack([f[1] for f in frames])))
    return out


def write_disparity(folder: Path, frame: int, disparity: np.ndarray, png: bool = True) -> None:
    """``disparity/NNNNNN.exr`` (float32 pixels) and ``NNNNNN.png`` (uint16, disparity x 256, the KITTI convention)."""
    atomic_write(folder / f"{frame:06d}.exr", lambda p: write_exr(p, {"disparity": disparity}))
    if png:
        encoded = np.clip(np.round(disparity * 256), 0, 65535).astype(np.uint16)
        save_png(folder / f"{frame:06d}.png", encoded)


def write_preview(path: Path, left: np.ndarray, disparity: np.ndarray, fps: float = 30.0) -> None:
    """Side-by-side video: the left view and its colour-coded disparity (codec by suffix, see
    ``dr_render.io.video``)."""
    vmax = float(np.percentile(disparity, 99)) if disparity.size else 1.0
    write_video(path, (np.concatenate([image, disparity_colours(disp, vmax)], axis=1)
                       for image, disp in zip(left, disparity)), fps)
