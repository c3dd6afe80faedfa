"""Writes one sequence: per-frame files (each atomically: temporary name, then rename),
the cameras and the metadata. Takes only arrays and plain data; never asks the renderer."""

from __future__ import annotations

import functools

import cv2
import numpy as np

from .annotations import ViewFrame
from .cameras import VIEWS, StereoCameraPath, invert_rigid
from .io.exr import write_exr
from .io.files import atomic_write, write_png
from .io.layout import SequenceLayout


def remove_partial_files(layout: SequenceLayout) -> None:
    """Temporary files left by an interrupted run."""
    for root in (layout.root, layout.work_root):
        for tmp in root.glob("*/*/.*.tmp.*"):
            tmp.unlink()


def write_view_frame(layout: SequenceLayout, view: str, frame: int, n_frames: int, data: ViewFrame) -> None:
    """The frame's rendered files of one view: the stored kinds and the work kinds
    (``layout.kinds_for_frame(derived=False)``), float ground truth at ``layout.precision``."""
    exr = functools.partial(write_exr, precision=layout.precision)
    writers = {
        "rgb_exr": lambda p: write_exr(p, {"RGB": data.rgb_linear}, precision="half"),
        "rgb_png": lambda p: write_png(p, cv2.cvtColor(data.rgb_srgb8, cv2.COLOR_RGB2BGR)),
        "depth": lambda p: exr(p, {"Z": data.depth_m}),
        "disparity": lambda p: exr(p, {"D": data.disparity_px}),
        "flow_fwd": lambda p: exr(p, {"u": data.flow_fwd_px[..., 0], "v": data.flow_fwd_px[..., 1]}),
        "flow_bwd": lambda p: exr(p, {"u": data.flow_bwd_px[..., 0], "v": data.flow_bwd_px[..., 1]}),
        "instance": lambda p: write_png(p, data.instance_id.astype(np.uint16)),
        "mask": lambda p: write_png(p, data.foreground_mask.astype(np.uint8) * 255),
        "tracks": lambda p: np.savez(p, **data.tracks),
        "semantic": lambda p: write_png(p, data.semantic.astype(np.uint16)),
        "normal": lambda p: exr(p, _xyz(data.normal_cam)),
        "scene_flow_fwd": lambda p: exr(p, _xyz(data.scene_flow_fwd_m)),
        "scene_flow_bwd": lambda p: exr(p, _xyz(data.scene_flow_bwd_m)),
        "disparity_change_fwd": lambda p: exr(p, {"D": data.disparity_change_fwd_px}),
        "disparity_change_bwd": lambda p: exr(p, {"D": data.disparity_change_bwd_px}),
        "occlusion_stereo": lambda p: write_png(p, data.occlusion_stereo.astype(np.uint8) * 255),
    }
    for kind in layout.kinds_for_frame(frame, n_frames, derived=False):
        atomic_write(layout.path(view, kind, frame), writers[kind])


def _xyz(vectors: np.ndarray) -> dict[str, np.ndarray]:
    return {"x": vectors[..., 0], "y": vectors[..., 1], "z": vectors[..., 2]}


def cameras_record(path: StereoCameraPath) -> dict:
    """Both cameras of every frame, OpenCV convention (docs/FORMAT.md)."""
    frames = []
    for frame in range(path.n_frames):
        entry = {"frame": frame, "timestamp_s": frame / path.fps}
        for view in VIEWS:
            cam2world = path.cam2world(view, frame)
            entry[view] = {"cam2world": cam2world.tolist(), "world2cam": invert_rigid(cam2world).tolist()}
        frames.append(entry)
    intr = path.intrinsics
    return {
        "convention": "OpenCV: x right, y down, z forward; pixel centres at integer coordinates",
        "width": intr.width,
        "height": intr.height,
        "K": intr.K.tolist(),
        "hfov_deg": intr.hfov_deg,
        "baseline_m": path.baseline_m,
        "fps": path.fps,
        "frames": frames,
    }
