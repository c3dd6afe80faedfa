"""Independent geometric oracles: flow and stereo correspondence from depth and cameras,
and image warping. Used by tests and ``dr-render validate``; they share no code with the
renderer's pass decoding, only the camera conventions."""

from __future__ import annotations

import cv2
import numpy as np

from .cameras import pixel_grid, project, unproject


def reprojection_flow(depth_m: np.ndarray, K: np.ndarray, cam2world_src: np.ndarray,
                      world2cam_dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flow (H, W, 2) that a static surface seen at ``depth_m`` from the source camera has
    into the destination camera, and the surface's depth in the destination camera (H, W)."""
    height, width = depth_m.shape
    points = unproject(depth_m, K, cam2world_src)
    uv, z = project(points, K, world2cam_dst)
    return (uv - pixel_grid(width, height)).astype(np.float32), z.astype(np.float32)


def warp(image: np.ndarray, flow: np.ndarray, interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """``out[p] = image[p + flow[p]]`` (bilinear; NaN where p + flow leaves the image)."""
    height, width = flow.shape[:2]
    grid = pixel_grid(width, height) + flow
    map_x, map_y = grid[..., 0].astype(np.float32), grid[..., 1].astype(np.float32)
    src = image.astype(np.float32)
    out = cv2.remap(src, map_x, map_y, interpolation, borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    inside = (map_x >= 0) & (map_x <= width - 1) & (map_y >= 0) & (map_y <= height - 1)
    out[~inside] = np.nan
    return out


def disparity_as_flow(disparity_px: np.ndarray, view: str) -> np.ndarray:
    """The flow that takes a pixel of ``view`` to its match in the other view of a rectified pair."""
    sign = -1.0 if view == "left" else 1.0
    return np.stack([sign * disparity_px, np.zeros_like(disparity_px)], axis=-1)


def depth_edges(depth_m: np.ndarray, rel_step: float = 0.02, radius_px: int = 1) -> np.ndarray:
    """Pixels within ``radius_px`` of a depth discontinuity or of invalid depth: places where
    one pixel can mix surfaces. Inverse depth is affine in pixel coordinates on any plane, so
    its second difference is ~0 on smooth surfaces however slanted, and large at a jump."""
    invalid = depth_m <= 0
    inv = np.where(invalid, 0.0, 1.0 / np.where(invalid, 1.0, depth_m)).astype(np.float64)
    pad = np.pad(inv, 1, mode="edge")
    h, w = inv.shape
    edge = np.zeros(inv.shape, bool)
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        ahead = pad[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
        behind = pad[1 - dy:1 - dy + h, 1 - dx:1 - dx + w]
        edge |= np.abs(ahead - 2.0 * inv + behind) > rel_step * inv
    edge |= invalid
    kernel = np.ones((2 * radius_px + 1, 2 * radius_px + 1), np.uint8)
    return cv2.dilate(edge.astype(np.uint8), kernel) > 0


def silhouette_edges(instance_id: np.ndarray, depth_m: np.ndarray, rel_jump: float = 0.03) -> np.ndarray:
    """Pixels next to another instance or to a depth jump (relative step above ``rel_jump``,
    e.g. an arm in front of the torso): where flow blends two motions. Unlike ``depth_edges``
    it leaves smoothly curved surfaces (bodies) alone."""
    ids = instance_id.astype(np.int32)
    kernel = np.ones((3, 3), np.uint8)
    boundary = cv2.dilate(ids.astype(np.float32), kernel) != cv2.erode(ids.astype(np.float32), kernel)
    d = depth_m.astype(np.float32)
    near, far = cv2.erode(d, kernel), cv2.dilate(d, kernel)
    jump = (far - near) > rel_jump * np.maximum(near, 1e-6)
    return boundary | jump | (d <= 0)


def visible_in_target(depth_src_in_dst: np.ndarray, flow: np.ndarray, depth_dst: np.ndarray,
                      rel_tol: float = 0.01) -> np.ndarray:
    """Pixels whose surface point lands inside the target image and is not hidden there:
    the target's depth at the landing spot equals the point's depth in the target camera.
    Inverse depth is sampled bilinearly (exact on planes, however slanted); where the landing
    spot straddles a depth edge the mix matches neither surface, so it counts as hidden."""
    valid = depth_dst > 0
    inverse = np.where(valid, 1.0 / np.where(valid, depth_dst, 1.0), 0.0).astype(np.float32)
    sampled = warp(inverse, flow, cv2.INTER_LINEAR)
    all_valid = warp(valid.astype(np.float32), flow, cv2.INTER_LINEAR) > 0.999
    with np.errstate(invalid="ignore", divide="ignore"):
        return all_valid & (np.abs(1.0 / sampled - depth_src_in_dst) <= rel_tol * depth_src_in_dst)


def pixel_neighbours(u: np.ndarray, v: np.ndarray, shape: tuple[int, int]):
    """(rows, cols) of the 2x2 pixel centres around sub-pixel positions (u, v), clipped to the image."""
    height, width = shape
    u0, v0 = np.floor(np.nan_to_num(u)), np.floor(np.nan_to_num(v))
    for dx in (0, 1):
        for dy in (0, 1):
            yield np.clip(v0 + dy, 0, height - 1).astype(int), np.clip(u0 + dx, 0, width - 1).astype(int)


def bilinear_neighbours(u: np.ndarray, v: np.ndarray, shape: tuple[int, int]):
    """((rows, cols), weight) of the 2x2 pixel centres around (u, v): ``pixel_neighbours`` with
    the bilinear interpolation's weights."""
    with np.errstate(invalid="ignore"):
        fu, fv = np.nan_to_num(u - np.floor(u)), np.nan_to_num(v - np.floor(v))
    return zip(pixel_neighbours(u, v, shape), ((1 - fu) * (1 - fv), (1 - fu) * fv, fu * (1 - fv), fu * fv))


def occlusion_mask(points_target_cam: np.ndarray, K: np.ndarray, depth_target: np.ndarray,
                   valid_source: np.ndarray) -> np.ndarray:
    """Source pixels whose surface point is not seen by the target view: it projects outside
    the target image (or behind the camera), or the target's depth there shows a surface
    clearly in front of it. z-buffer test at the landing spot: visible if the bilinear
    interpolation of the target's inverse depth over the 2x2 pixel centres around it (exact
    on planes, however slanted), or any one of them, shows the point's depth within 1 cm or
    1%; hidden if none does and one is more than 3% + 1 cm closer. Pixels without a surface
    are not flagged."""
    height, width = depth_target.shape
    z = points_target_cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = K[0, 0] * points_target_cam[..., 0] / z + K[0, 2]
        v = K[1, 1] * points_target_cam[..., 1] / z + K[1, 2]
    inside = (z > 0) & (u >= -0.5) & (u <= width - 0.5) & (v >= -0.5) & (v <= height - 0.5)
    tol = np.maximum(0.01, 0.01 * z)
    match = np.zeros(z.shape, bool)
    in_front = np.zeros(z.shape, bool)
    inverse = np.zeros(z.shape)
    all_valid = np.ones(z.shape, bool)
    for (r, c), weight in bilinear_neighbours(u, v, depth_target.shape):
        d = depth_target[r, c]
        match |= (d > 0) & (np.abs(d - z) <= tol)
        in_front |= (d > 0) & (d < z * 0.97 - 0.01)
        all_valid &= d > 0
        inverse += weight / np.where(d > 0, d, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        match |= all_valid & (np.abs(1.0 / inverse - z) <= tol)
    return valid_source & (~inside | (~match & in_front))


def splat_visibility(points_target_cam: np.ndarray, K: np.ndarray, shape: tuple[int, int],
                     valid_source: np.ndarray, target_depth: np.ndarray | None = None) -> np.ndarray:
    """Forward z-buffer: every source pixel's point lands on its nearest target pixel; it is
    visible when it lands inside and is the nearest point landing there, within 1 cm, 1%, or
    the depth step to its own neighbours in the source image (a surface seen at a grazing
    angle lands several of its pixels on one target pixel; they are one surface, not an
    occlusion). An independent counterpart of ``occlusion_mask``, which interpolates the target's
    depth. ``target_depth`` (the target's own depth map), where given, goes into the z-buffer
    too, so a surface only the target sees (a curtain beside one camera of a wide rig) hides what
    is behind it; it hides a point only when it is clearly nearer (5% and 2 cm), at its pixel."""
    height, width = shape
    z = points_target_cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.rint(K[0, 0] * points_target_cam[..., 0] / z + K[0, 2])
        v = np.rint(K[1, 1] * points_target_cam[..., 1] / z + K[1, 2])
    with np.errstate(invalid="ignore"):
        inside = valid_source & (z > 0) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
        flat = np.where(inside, v * width + u, 0).astype(np.int64)
    zbuf = np.full(height * width, np.inf)
    np.minimum.at(zbuf, flat[inside], z[inside])
    step = np.zeros(z.shape)
    padded = np.pad(np.where(valid_source, z, np.nan), 1, constant_values=np.nan)
    for dr, dc in ((0, 1), (1, 0), (1, 2), (2, 1)):
        neighbour = padded[dr:dr + z.shape[0], dc:dc + z.shape[1]]
        step = np.fmax(step, np.abs(neighbour - z))
    tol = np.maximum(np.maximum(0.01, 0.01 * z), 1.5 * np.nan_to_num(step))
    visible = inside & (z <= zbuf[flat] + tol)
    if target_depth is not None:
        there = target_depth.ravel()[flat]
        visible &= ~((there > 0) & (there < 0.95 * z - 0.02))
    return visible
