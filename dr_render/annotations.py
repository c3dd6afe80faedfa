"""Annotation types shared by the backend, the writer and the readers, with units.

Conventions (docs/FORMAT.md): depth is planar camera z in metres, 0 where invalid;
disparity is ``fx * baseline / depth`` in pixels, positive, 0 where invalid: a left pixel
at x matches the right pixel at ``x - disparity``, a right pixel at x matches the left
pixel at ``x + disparity``. Flow is in pixels, u right, v down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class RenderedView:
    """What the renderer produces for one view of one frame."""

    rgb_linear: np.ndarray  # (H, W, 3) float32, scene-linear Rec.709
    depth_m: np.ndarray  # (H, W) float32, planar z, 0 = no surface
    flow_fwd_px: np.ndarray  # (H, W, 2) float32, t -> t+1
    flow_bwd_px: np.ndarray  # (H, W, 2) float32, t -> t-1
    instance_id: np.ndarray  # (H, W) uint16, 0 = background
    render_seconds: float = 0.0


@dataclass(frozen=True, eq=False)
class ViewFrame:
    """Everything written for one view of one frame."""

    rgb_linear: np.ndarray
    rgb_srgb8: np.ndarray  # (H, W, 3) uint8, sRGB-encoded
    depth_m: np.ndarray
    disparity_px: np.ndarray  # (H, W) float32
    flow_fwd_px: np.ndarray
    flow_bwd_px: np.ndarray
    instance_id: np.ndarray
    foreground_mask: np.ndarray  # (H, W) bool: pixel shows an actor
    tracks: dict[str, np.ndarray]  # point tracks of this view and frame, see ``track_annotations``


def disparity_from_depth(depth_m: np.ndarray, fx_px: float, baseline_m: float) -> np.ndarray:
    """The one depth -> disparity converter (rectified pair), 0 where depth is invalid."""
    disparity = np.zeros_like(depth_m, dtype=np.float32)
    valid = depth_m > 0
    disparity[valid] = fx_px * baseline_m / depth_m[valid]
    return disparity


def linear_to_srgb8(rgb_linear: np.ndarray) -> np.ndarray:
    """Scene-linear Rec.709 to 8-bit sRGB (IEC 61966-2-1 transfer function, clipped, rounded)."""
    x = np.clip(rgb_linear, 0.0, 1.0)
    encoded = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return np.rint(encoded * 255.0).astype(np.uint8)


def track_annotations(points_world: np.ndarray, point_instance: np.ndarray, K: np.ndarray, world2cam: np.ndarray,
                      depth_m: np.ndarray, instance_id: np.ndarray) -> dict[str, np.ndarray]:
    """Point tracks for one view and frame: the same N surface points in every frame.

    ``xy_px`` (N, 2) pixel position (pixel centres at integer coordinates), ``depth_m`` (N,)
    camera z, ``xyz_world`` (N, 3), ``instance`` (N,) and ``visible`` (N,): the point is in
    the image, in front of the camera, and a pixel next to it shows its instance at its depth
    (within 2 cm or 1%), i.e. it is not hidden by another surface or by its own body."""
    points_world = np.asarray(points_world, np.float64).reshape(-1, 3)
    cam = points_world @ world2cam[:3, :3].T + world2cam[:3, 3]
    z = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = (cam @ K.T)[:, :2] / z[:, None]
    height, width = depth_m.shape
    visible = np.zeros(len(points_world), bool)
    if len(points_world):
        x0, y0 = np.floor(xy[:, 0]), np.floor(xy[:, 1])
        inside = (z > 0) & (xy[:, 0] >= -0.5) & (xy[:, 0] <= width - 0.5) & (xy[:, 1] >= -0.5) & (xy[:, 1] <= height - 0.5)
        tol = np.maximum(0.02, 0.01 * z)
        for dx in (0, 1):
            for dy in (0, 1):
                c = np.clip(x0 + dx, 0, width - 1).astype(int)
                r = np.clip(y0 + dy, 0, height - 1).astype(int)
                visible |= inside & (instance_id[r, c] == point_instance) & (np.abs(depth_m[r, c] - z) <= tol)
    return {"xy_px": xy.astype(np.float32), "depth_m": z.astype(np.float32), "xyz_world": points_world.astype(np.float32),
            "instance": np.asarray(point_instance, np.int32), "visible": visible}


def complete_view(rendered: RenderedView, fx_px: float, baseline_m: float, foreground_ids: set[int],
                  tracks: dict[str, np.ndarray]) -> ViewFrame:
    """Derive the remaining annotations of a view from what the renderer produced."""
    valid = rendered.depth_m > 0
    mask = np.isin(rendered.instance_id, sorted(foreground_ids)) if foreground_ids else np.zeros(valid.shape, bool)
    return ViewFrame(
        rgb_linear=rendered.rgb_linear,
        rgb_srgb8=linear_to_srgb8(rendered.rgb_linear),
        depth_m=rendered.depth_m,
        disparity_px=disparity_from_depth(rendered.depth_m, fx_px, baseline_m),
        flow_fwd_px=np.where(valid[..., None], rendered.flow_fwd_px, 0.0).astype(np.float32),
        flow_bwd_px=np.where(valid[..., None], rendered.flow_bwd_px, 0.0).astype(np.float32),
        instance_id=rendered.instance_id,
        foreground_mask=mask,
        tracks=tracks,
    )
