"""Annotation types shared by the backend, the writer and the readers, with units; the ground
truth computed from the rendered views (disparity, scene flow, occlusion, point tracks), and
the flow occlusion masks made after rendering from the written files (they need the
neighbouring frame's depth).

Conventions (docs/FORMAT.md): depth is planar camera z in metres, 0 where invalid;
disparity is ``fx * baseline / depth`` in pixels, positive, 0 where invalid: a left pixel
at x matches the right pixel at ``x - disparity``, a right pixel at x matches the left
pixel at ``x + disparity``. Flow is in pixels, u right, v down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assembly.types import AssembledScene
from .cameras import VIEWS, invert_rigid, project, to_camera, unproject
from .geometry import bilinear_neighbours, occlusion_mask
from .io.files import write_mask
from .srgb import linear_to_srgb8
from .io.layout import SequenceLayout, looks_whole
from .io.sequence import Sequence

# Semantic classes: stable ids across sequences (metadata "semantic_classes"); categories
# not listed map to "other".
SEMANTIC_CLASSES = (
    "background", "wall", "floor", "ceiling", "window", "door", "person",
    "dog", "cat", "horse", "sheep", "cow", "pig", "goat", "deer", "chimp", "bear", "fox", "rabbit", "bird",
    "sofa", "table", "chair", "shelf", "cabinet", "bed", "desk", "lamp", "plant", "prop", "other",
    # Added with the lived-in interiors (appended: earlier ids keep their meaning).
    "armchair", "wardrobe", "nightstand", "kitchen_unit", "fridge", "filing_cabinet", "whiteboard", "curtain",
    "picture", "wall_decor", "wall_shelf", "books", "light_fixture", "clutter", "mirror", "cushion", "rug", "throw",
    "radiator", "wall_fitting", "notice_board",
)


def semantic_lut(instance_table: list[dict]) -> np.ndarray:
    """Instance id -> semantic class id (index into SEMANTIC_CLASSES)."""
    ids = {name: i for i, name in enumerate(SEMANTIC_CLASSES)}
    lut = np.zeros(max([r["id"] for r in instance_table], default=0) + 1, np.uint16)
    for row in instance_table:
        lut[row["id"]] = ids.get(row["category"], ids["other"])
    return lut


@dataclass(frozen=True, eq=False)
class RenderedView:
    """What the renderer produces for one view of one frame."""

    rgb_linear: np.ndarray  # (H, W, 3) float32, scene-linear Rec.709
    depth_m: np.ndarray  # (H, W) float32, planar z, 0 = no surface
    flow_fwd_px: np.ndarray  # (H, W, 2) float32, t -> t+1
    flow_bwd_px: np.ndarray  # (H, W, 2) float32, t -> t-1
    instance_id: np.ndarray  # (H, W) uint16, 0 = background
    next_position_world: np.ndarray  # (H, W, 3) world position of each pixel's surface point at t+1
    prev_position_world: np.ndarray  # (H, W, 3) ... and at t-1
    normal_world: np.ndarray  # (H, W, 3) geometric (unbumped) surface normal, world space
    render_seconds: float = 0.0  # Cycles' time for the view: sync and tracing of both layers
    image_trace_seconds: float = 0.0  # of it, path tracing and denoising of the image layer (grows with pixels)
    sync_seconds: float = 0.0  # of it, Cycles' scene synchronisation, both layers (what persistent data saves)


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
    semantic: np.ndarray  # (H, W) uint16 class ids (SEMANTIC_CLASSES)
    normal_cam: np.ndarray  # (H, W, 3) float32 unit normal in camera coordinates, 0 = no surface
    scene_flow_fwd_m: np.ndarray  # (H, W, 3) float32: P_{t+1} - P_t (see ``scene_flow``)
    scene_flow_bwd_m: np.ndarray  # (H, W, 3) float32: P_{t-1} - P_t
    disparity_change_fwd_px: np.ndarray  # (H, W) float32: disparity of the point at t+1 minus at t
    disparity_change_bwd_px: np.ndarray  # (H, W) float32: ... at t-1 minus at t
    occlusion_stereo: np.ndarray  # (H, W) bool: hidden in, or outside, the other view


@dataclass(frozen=True, eq=False)
class ViewGeometry:
    """The cameras a view's derived annotations need (OpenCV, 4x4)."""

    K: np.ndarray
    baseline_m: float
    cam2world: np.ndarray
    world2cam_prev: np.ndarray  # this view at t-1
    world2cam_next: np.ndarray  # this view at t+1
    world2cam_other: np.ndarray  # the other view at t


def disparity_from_depth(depth_m: np.ndarray, fx_px: float, baseline_m: float) -> np.ndarray:
    """The one depth -> disparity converter (rectified pair), 0 where depth is invalid."""
    disparity = np.zeros_like(depth_m, dtype=np.float32)
    valid = depth_m > 0
    disparity[valid] = fx_px * baseline_m / depth_m[valid]
    return disparity


EXPOSURE_KEY = 0.35  # log-average luminance of a well-exposed, light-walled interior
EXPOSURE_RANGE_EV = (-2.0, 3.0)


def exposure_ev(rgb_linear: list[np.ndarray], valid: list[np.ndarray]) -> float:
    """Exposure (stops) that brings the log-average luminance of the pixels with a surface to
    ``EXPOSURE_KEY`` (Reinhard's key: 0.18 for average scenes, more for light ones), clipped to
    a few stops so a deliberately dark or bright room stays so; windows (no surface) do not count."""
    luminance = np.concatenate([(rgb @ np.array([0.2126, 0.7152, 0.0722]))[ok] for rgb, ok in zip(rgb_linear, valid)])
    if luminance.size == 0:
        return 0.0
    key = float(np.exp(np.mean(np.log(np.maximum(luminance, 1e-4)))))
    return float(np.clip(np.log2(EXPOSURE_KEY / key), *EXPOSURE_RANGE_EV))


def track_annotations(points_world: np.ndarray, point_instance: np.ndarray, K: np.ndarray, world2cam: np.ndarray,
                      depth_m: np.ndarray, instance_id: np.ndarray) -> dict[str, np.ndarray]:
    """Point tracks for one view and frame: the same N surface points in every frame.

    ``xy_px`` (N, 2) pixel position (pixel centres at integer coordinates), ``depth_m`` (N,)
    camera z, ``xyz_world`` (N, 3), ``instance`` (N,) and ``visible`` (N,): the point is in
    the image, in front of the camera, and not hidden by another surface or by its own body.
    A pixel next to it must show its instance at its depth (within 2 cm or 1%: at a silhouette
    the pixels may see the surface a little off the point); where all four pixels around it
    show its instance, the depth interpolated there must agree within 5 mm or 0.3% (exact on
    planes), since 1% of a few metres is more than a small animal's leg lies in front of its body."""
    points_world = np.asarray(points_world, np.float64).reshape(-1, 3)
    xy, z = project(points_world, K, world2cam)
    height, width = depth_m.shape
    visible = np.zeros(len(points_world), bool)
    if len(points_world):
        inside = (z > 0) & (xy[:, 0] >= -0.5) & (xy[:, 0] <= width - 0.5) & (xy[:, 1] >= -0.5) & (xy[:, 1] <= height - 0.5)
        tol = np.maximum(0.02, 0.01 * z)
        enclosed, inverse = np.ones(len(z), bool), np.zeros(len(z))
        for (r, c), weight in bilinear_neighbours(xy[:, 0], xy[:, 1], depth_m.shape):
            own = (instance_id[r, c] == point_instance) & (depth_m[r, c] > 0)
            visible |= inside & own & (np.abs(depth_m[r, c] - z) <= tol)
            enclosed &= own
            inverse += weight / np.where(own, depth_m[r, c], 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            visible &= ~enclosed | (np.abs(1.0 / inverse - z) <= np.maximum(0.005, 0.003 * z))
    return {"xy_px": xy.astype(np.float32), "depth_m": z.astype(np.float32), "xyz_world": points_world.astype(np.float32),
            "instance": np.asarray(point_instance, np.int32), "visible": visible}


def scene_flow(points_now_cam: np.ndarray, points_then_world: np.ndarray, world2cam_then: np.ndarray,
               valid: np.ndarray) -> np.ndarray:
    """Scene flow P_then - P_now: each pixel's surface point in the camera coordinates of frame t
    (P_now) and the same point at the neighbouring time in that frame's camera coordinates
    (P_then). So flow = project(P_then) - project(P_now), and disparity change follows from z."""
    out = to_camera(points_then_world, world2cam_then) - points_now_cam
    return np.where(valid[..., None], out, 0.0).astype(np.float32)


def disparity_change(points_now_cam: np.ndarray, flow3d: np.ndarray, fx_px: float, baseline_m: float,
                     valid: np.ndarray) -> np.ndarray:
    """Disparity of the point at the neighbouring time minus its disparity now (SceneFlow's
    disparity change), 0 where invalid."""
    z_now, z_then = points_now_cam[..., 2], points_now_cam[..., 2] + flow3d[..., 2]
    ok = valid & (z_then > 0)
    out = np.zeros(z_now.shape, np.float32)
    out[ok] = fx_px * baseline_m / z_then[ok] - fx_px * baseline_m / z_now[ok]
    return out


def complete_view(rendered: RenderedView, geometry: ViewGeometry, foreground_ids: set[int], lut: np.ndarray,
                  tracks: dict[str, np.ndarray], other_depth_m: np.ndarray, ev: float = 0.0) -> ViewFrame:
    """Derive the remaining annotations of a view from what the renderer produced (and the
    other view's depth, for stereo occlusion); the sRGB image is exposed by ``ev`` stops."""
    valid = rendered.depth_m > 0
    mask = np.isin(rendered.instance_id, sorted(foreground_ids)) if foreground_ids else np.zeros(valid.shape, bool)
    fx = float(geometry.K[0, 0])
    world2cam = invert_rigid(geometry.cam2world)
    points_world = unproject(rendered.depth_m, geometry.K, geometry.cam2world)
    points_cam = to_camera(points_world, world2cam)
    normal = rendered.normal_world @ world2cam[:3, :3].T
    norm = np.linalg.norm(normal, axis=-1, keepdims=True)
    normal = np.where(valid[..., None] & (norm > 0), normal / np.maximum(norm, 1e-12), 0.0).astype(np.float32)
    sf_fwd = scene_flow(points_cam, rendered.next_position_world, geometry.world2cam_next, valid)
    sf_bwd = scene_flow(points_cam, rendered.prev_position_world, geometry.world2cam_prev, valid)
    stereo = occlusion_mask(to_camera(points_world, geometry.world2cam_other), geometry.K, other_depth_m, valid)
    return ViewFrame(
        rgb_linear=rendered.rgb_linear,
        rgb_srgb8=linear_to_srgb8(rendered.rgb_linear, ev),
        depth_m=rendered.depth_m,
        disparity_px=disparity_from_depth(rendered.depth_m, fx, geometry.baseline_m),
        flow_fwd_px=np.where(valid[..., None], rendered.flow_fwd_px, 0.0).astype(np.float32),
        flow_bwd_px=np.where(valid[..., None], rendered.flow_bwd_px, 0.0).astype(np.float32),
        instance_id=rendered.instance_id,
        foreground_mask=mask,
        tracks=tracks,
        semantic=lut[np.minimum(rendered.instance_id, len(lut) - 1)],
        normal_cam=normal,
        scene_flow_fwd_m=sf_fwd,
        scene_flow_bwd_m=sf_bwd,
        disparity_change_fwd_px=disparity_change(points_cam, sf_fwd, fx, geometry.baseline_m, valid),
        disparity_change_bwd_px=disparity_change(points_cam, sf_bwd, fx, geometry.baseline_m, valid),
        occlusion_stereo=stereo,
    )


def write_flow_occlusions(layout: SequenceLayout, n_frames: int, K: np.ndarray) -> None:
    """Flow occlusion masks of every frame that lacks them: the surface point of each pixel,
    moved by its scene flow into the neighbouring frame's camera, tested against that frame's
    depth. Runs after rendering because it needs the neighbour's depth."""
    seq = Sequence(layout.root)
    for frame in range(n_frames):
        for view in VIEWS:
            for kind, step in (("occlusion_fwd", 1), ("occlusion_bwd", -1)):
                if kind not in layout.stored:
                    continue
                target, other = layout.path(view, kind, frame), frame + step
                flow = f"scene_flow_{kind[-3:]}"
                if target.is_file() or not 0 <= other < n_frames or not all(
                        looks_whole(layout.path(view, k, f)) for k, f in (("depth", frame), (flow, frame), ("depth", other))):
                    continue  # done, or this frame or its neighbour is not rendered yet
                depth = seq.load(view, "depth", frame)
                points = unproject(depth, K, np.eye(4)) + seq.load(view, flow, frame)
                write_mask(target, occlusion_mask(points, K, seq.load(view, "depth", other), depth > 0))


TRACK_POINTS_PER_ACTOR = 256


def track_point_indices(scene: AssembledScene) -> list[np.ndarray]:
    """Per actor, the vertices whose motion the point tracks follow: an even spread over the
    mesh's distinct points (every k-th; a vertex split at a texture seam counts once, or a
    small mesh would track the same point several times), the same for every frame."""
    out = []
    for actor in scene.actors:
        distinct = np.sort(np.unique(actor.rest.vertices, axis=0, return_index=True)[1])
        n = len(distinct)
        out.append(distinct[np.linspace(0, n - 1, min(n, TRACK_POINTS_PER_ACTOR)).round().astype(int)])
    return out


def track_points(scene: AssembledScene, indices: list[np.ndarray], frame: int) -> tuple[np.ndarray, np.ndarray]:
    """World positions (N, 3) of the tracked points at ``frame`` and their instance ids (N,)."""
    if not scene.actors:
        return np.zeros((0, 3)), np.zeros(0, np.int32)
    points = np.concatenate([a.vertex_frames[frame + 1][idx] for a, idx in zip(scene.actors, indices)])
    ids = np.concatenate([np.full(len(idx), a.instance_id, np.int32) for a, idx in zip(scene.actors, indices)])
    return points, ids
