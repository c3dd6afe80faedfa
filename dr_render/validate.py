"""``dr-render validate``: prove the ground truth of written sequences with independent oracles.

Every check recomputes what a file should hold from other files (depth + cameras, images)
without the renderer's code path; thresholds and their reasons are in docs/VALIDATION.md.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

from .cameras import VIEWS, other_view, pixel_grid, project, to_camera, unproject
from .annotations import semantic_lut
from .srgb import linear_to_srgb8, srgb8_to_linear
from .geometry import (depth_edges, disparity_as_flow, pixel_neighbours, reprojection_flow, silhouette_edges,
                       splat_visibility, visible_in_target, warp)
from .io.sequence import Sequence, SequenceError
from .io.storage import relative_error

# Thresholds (docs/VALIDATION.md explains each).
STATIC_FLOW_MEAN_PX = 0.05
STATIC_FLOW_P99_PX = 0.5
ACTOR_PHOTOMETRIC_MAX = 0.04  # mean abs sRGB difference in [0, 1]
ACTOR_NO_WORSE_THAN_STILL = 0.002
# Point tracks (mesh vertices, projected with the cameras) moved by the flow sampled where they
# are must land on their own positions in the neighbouring frame: median error in px, on tracks
# whose nearest pixel shows their own instance and whose four flow pixels see one motion (flow
# interpolated across two motions is neither). Measured: 0.007-0.01 px at 96x72, 0.006-0.033 at
# 320x180 over the 13 animal categories.
ACTOR_TRACK_MEDIAN_PX = 0.2
TRACK_SUPPORT_SPREAD_PX = 0.25  # tracks whose four flow pixels differ more from their mean are not checked
DISPARITY_REL_ERR = 1e-4
STEREO_DEPTH_AGREEMENT_MIN = 0.85
# On textured pixels, the image error with the disparity against that with the disparity off by
# 2 px either way: how much better the ground truth aligns the views than a misalignment does
# (an absolute error measures the scene's fine texture more than the alignment at tiny sizes).
STEREO_PHOTOMETRIC_RATIO_MAX = 0.85
STEREO_PHOTOMETRIC_PROBE_PX = 2.0
CAMERA_TOL = 1e-6
SUBPIXEL_OFFSET_MAX_PX = 0.05
PLANE_DEPTH_REL_ERR = 1e-3
SGBM_WITHIN_1PX_MIN = 0.5
SGBM_MIN_PIXELS = 500  # fewer textured pixels (tiny renders) say nothing about a matcher
MIN_PIXELS = 20
# Depth steps the cross-view shift estimate keeps away from: 0.2% of the inverse depth (6 mm at
# 3 m), so that a door's raised panels or a frame standing 1-2 cm off its wall, nearly in one
# plane, are not read as one surface (interpolating across them biased the estimate by 0.4 px).
SHIFT_STEP_REL = 0.002
SCENE_FLOW_VS_FLOW_PX = 0.01
DISPARITY_CHANGE_ABS_PX = 1e-3
OCCLUSION_AGREEMENT_MIN = 0.97
NORMAL_UNIT_TOL = 1e-3
NORMAL_FACING_MIN = 0.98
NORMAL_PLANE_DEG = 0.5

SHAPES = {"rgb_png": (3, np.uint8), "rgb_exr": (3, np.float32), "depth": (0, np.float32),
          "disparity": (0, np.float32), "flow_fwd": (2, np.float32), "flow_bwd": (2, np.float32),
          "instance": (0, np.uint16), "mask": (0, np.bool_), "semantic": (0, np.uint16), "normal": (3, np.float32),
          "scene_flow_fwd": (3, np.float32), "scene_flow_bwd": (3, np.float32), "disparity_change_fwd": (0, np.float32),
          "disparity_change_bwd": (0, np.float32), "occlusion_stereo": (0, np.bool_), "occlusion_fwd": (0, np.bool_),
          "occlusion_bwd": (0, np.bool_), "rgb_camera": (3, np.uint8),
          "rgb_camera_exr": (3, np.float32)}
TRACK_KEYS = {"xy_px": 2, "depth_m": 0, "xyz_world": 3, "instance": 0, "visible": 0}


@dataclass(frozen=True)
class CheckResult:
    sequence: str
    check: str
    metric: str
    value: float
    threshold: str  # e.g. "<= 0.05"
    passed: bool
    detail: str = ""


def _result(seq: Sequence, check: str, metric: str, value: float, op: str, limit: float, detail: str = "") -> CheckResult:
    passed = bool(np.isfinite(value) and (value <= limit if op == "<=" else value >= limit))
    return CheckResult(seq.root.name, check, metric, float(value), f"{op} {limit:g}", passed, detail)


SKIPPED = "skipped: not stored"


def _skipped(seq: Sequence, check: str, missing: list[str]) -> CheckResult:
    """A check whose inputs the sequence does not store (its store set): passed, and says so."""
    return CheckResult(seq.root.name, check, "-", 0.0, "-", True, f"{SKIPPED} ({', '.join(missing)})")


# Photometric checks read the render (rgb_png), never the phone camera's image (rgb_camera): its
# noise, exposure drift and JPEG would hide what the checks look for. Their details say so, and
# whether the render is motion-blurred (camera effects on); actor_tracks checks the actors' flow
# without the image.
def _image_used(seq: Sequence) -> str:
    shutter = seq.metadata.get("status", {}).get("shutter_s")
    return f"render (rgb_png, blurred over 1/{1 / shutter:.0f} s)" if shutter else "render (rgb_png)"


def _rgb01(seq: Sequence, view: str, frame: int) -> np.ndarray:
    """The view's rendered PNG in sRGB [0, 1], brought back to the renderer's own exposure, where the
    photometric thresholds were measured (a brighter image has larger differences)."""
    png = seq.load(view, "rgb_png", frame)
    ev = seq.metadata.get("status", {}).get("exposure_ev") or 0.0
    if ev == 0.0:
        return png.astype(np.float32) / 255.0
    return linear_to_srgb8(srgb8_to_linear(png), -ev).astype(np.float32) / 255.0


PHOTOMETRIC_GRADIENT = 0.0125  # per pixel: the photometric checks judge only where a shift changes the colour


def textured(srgb: np.ndarray, threshold: float = 0.01) -> np.ndarray:
    """Pixels of an sRGB image (8-bit, or float in [0, 1]) whose grey-level gradient per pixel
    (3x3 Sobel / 8) exceeds ``threshold``: where a shift changes the colour. The default is issue
    20's bar for a textured pixel (bench/scene_stats.py)."""
    grey = cv2.cvtColor(srgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    if srgb.dtype == np.uint8:
        grey /= 255.0
    return np.hypot(cv2.Sobel(grey, cv2.CV_32F, 1, 0), cv2.Sobel(grey, cv2.CV_32F, 0, 1)) > 8 * threshold


# Surfaces whose colour is a reflection of elsewhere or what lies behind them (view_dependent, glass): their
# ground truth is their own (the first surface a ray meets), but the image there does not move with
# them, so photometric checks leave them out. Instances say so ("view_dependent"); sequences written
# before that flag name their view_dependent by category.
VIEW_DEPENDENT_CATEGORIES = ("mirror",)


def _view_dependent_ids(seq: Sequence) -> list[int]:
    """Instance ids of view_dependent and of objects with glass."""
    return [row["id"] for row in seq.metadata["instances"]
            if row.get("view_dependent") or row["category"] in VIEW_DEPENDENT_CATEGORIES]


def _foreground_ids(seq: Sequence) -> list[int]:
    return sorted(row["id"] for row in seq.metadata["instances"] if row["foreground"])


def file_problems(seq: Sequence) -> list[tuple[int | None, str]]:
    """Every file of the sequence read in full: (frame, problem) for each missing, unreadable or
    malformed one (frame None: cameras.json)."""
    problems: list[tuple[int | None, str]] = []
    n_points: dict[str, int] = {}
    n, width, height = seq.n_frames, seq.metadata["width"], seq.metadata["height"]
    if len(seq.cameras.get("frames", [])) != n:
        problems.append((None, f"cameras.json has {len(seq.cameras.get('frames', []))} frames, metadata says {n}"))
    for frame in range(n):
        for view in VIEWS:
            for kind in seq.layout.kinds_for_frame(frame, n):
                rel = seq.layout.path(view, kind, frame).relative_to(seq.root)
                try:
                    array = seq.load(view, kind, frame)
                except SequenceError:
                    problems.append((frame, f"missing or unreadable {rel}"))
                    continue
                if kind == "tracks":
                    problems += [(frame, p) for p in
                                 _track_problems(array, str(rel), n_points.setdefault(view, len(array.get("visible", []))))]
                    continue
                channels, dtype = SHAPES[kind]
                shape = (height, width, channels) if channels else (height, width)
                if array.shape != shape or array.dtype != dtype:
                    problems.append((frame, f"{rel}: {array.shape} {array.dtype}, expected {shape} {np.dtype(dtype)}"))
                elif array.dtype.kind == "f" and not np.isfinite(array).all():
                    problems.append((frame, f"{rel}: NaN or inf"))
                elif kind == "depth" and (array < 0).any():
                    problems.append((frame, f"{rel}: negative depth"))
    return problems


def check_completeness(seq: Sequence) -> list[CheckResult]:
    problems = [p for _, p in file_problems(seq)]
    detail = "; ".join(problems[:5]) + (f"; and {len(problems) - 5} more" if len(problems) > 5 else "")
    if problems:
        detail += " (dr-render validate --repair re-renders damaged frames)"
    return [_result(seq, "completeness", "problems", len(problems), "<=", 0, detail)]


def _track_problems(tracks: dict, rel: str, n_points: int) -> list[str]:
    """Point tracks hold the same N points in every frame, with the documented fields."""
    if set(tracks) != set(TRACK_KEYS):
        return [f"{rel}: fields {sorted(tracks)}, expected {sorted(TRACK_KEYS)}"]
    for key, channels in TRACK_KEYS.items():
        shape = (n_points, channels) if channels else (n_points,)
        if tracks[key].shape != shape:
            return [f"{rel}: {key} has shape {tracks[key].shape}, expected {shape} (N must not change over frames)"]
    if not (np.isfinite(tracks["xyz_world"]).all() and np.isfinite(tracks["depth_m"]).all()):
        return [f"{rel}: NaN or inf"]
    return []


def check_static_flow(seq: Sequence) -> list[CheckResult]:
    """Flow of static-scene pixels equals depth reprojected into the neighbouring frame's camera."""
    fg = _foreground_ids(seq)
    out = []
    for kind, step in (("flow_fwd", 1), ("flow_bwd", -1)):
        errors = []
        for view in VIEWS:
            for frame in range(seq.n_frames):
                other = frame + step
                if not 0 <= other < seq.n_frames:
                    continue
                depth = seq.load(view, "depth", frame)
                expected, _ = reprojection_flow(depth, seq.K, seq.cam2world(view, frame), seq.world2cam(view, other))
                keep = ~depth_edges(depth) & ~np.isin(seq.load(view, "instance", frame), fg)
                errors.append(np.linalg.norm(seq.load(view, kind, frame) - expected, axis=-1)[keep])
        err = np.concatenate(errors) if errors else np.zeros(0)
        if len(err) < MIN_PIXELS:
            continue
        out.append(_result(seq, f"static_flow_{kind[5:]}", "mean error px", err.mean(), "<=", STATIC_FLOW_MEAN_PX))
        out.append(_result(seq, f"static_flow_{kind[5:]}", "p99 error px", np.percentile(err, 99), "<=", STATIC_FLOW_P99_PX))
    return out


def check_actor_flow(seq: Sequence) -> list[CheckResult]:
    """Warping frame t+-1 with the flow reproduces frame t on actor pixels seen in both frames
    (same instance at both ends, depth continuous along the flow: no occlusion), and it does
    so at least as well as assuming no motion at all. Both ends keep off silhouettes: a landing
    spot beside one samples the image bilinearly across it, mixing in the occluder's colour
    (a small animal sinking behind a table's edge failed on that alone)."""
    fg = _foreground_ids(seq)
    out = []
    for kind, step in (("flow_fwd", 1), ("flow_bwd", -1)):
        with_flow, without = [], []
        for view in VIEWS:
            for frame in range(seq.n_frames):
                other = frame + step
                if not fg or not 0 <= other < seq.n_frames:
                    continue
                ids, depth = seq.load(view, "instance", frame), seq.load(view, "depth", frame)
                actor = np.isin(ids, fg) & ~silhouette_edges(ids, depth)
                if not actor.any():
                    continue
                flow = seq.load(view, kind, frame)
                ids_other, depth_other = seq.load(view, "instance", other), seq.load(view, "depth", other)
                same = warp(ids_other.astype(np.float32), flow, cv2.INTER_NEAREST) == ids
                depth_there = warp(depth_other, flow, cv2.INTER_NEAREST)
                edge_there = warp(silhouette_edges(ids_other, depth_other).astype(np.float32), flow, cv2.INTER_LINEAR)
                with np.errstate(invalid="ignore"):
                    continuous = np.abs(depth_there - depth) <= 0.05 * depth + 0.05  # actors move < 5 cm/frame
                    clear = edge_there == 0  # none of the four pixels the bilinear warp reads is on an edge
                seen = actor & same & continuous & clear
                rgb, rgb_other = _rgb01(seq, view, frame), _rgb01(seq, view, other)
                with_flow.append(np.abs(warp(rgb_other, flow) - rgb).mean(axis=-1)[seen])
                without.append(np.abs(rgb_other - rgb).mean(axis=-1)[seen])
        err = np.concatenate(with_flow) if with_flow else np.zeros(0)
        if len(err) >= MIN_PIXELS:
            e_flow, e_still = float(np.nanmean(err)), float(np.nanmean(np.concatenate(without)))
            name = f"actor_flow_{kind[5:]}"
            out.append(_result(seq, name, "photometric error", e_flow, "<=", ACTOR_PHOTOMETRIC_MAX,
                               f"{len(err)} actor pixels of the {_image_used(seq)}"))
            out.append(_result(seq, name, "photometric error minus that of no motion", e_flow - e_still, "<=",
                               ACTOR_NO_WORSE_THAN_STILL, f"no motion: {e_still:.4f}"))
        elif fg:
            out.append(_too_few(seq, f"actor_flow_{kind[5:]}", "photometric error", f"{len(err)} actor pixels"))
    return out


TOO_FEW = "too few to judge (skipped)"


def _too_few(seq: Sequence, check: str, metric: str, seen: str, needed: int = MIN_PIXELS) -> CheckResult:
    """A check with too little to judge from (actors small, hidden or out of view; a tiny render's
    texture): passed, and says so."""
    return CheckResult(seq.root.name, check, metric, float("nan"), "-", True, f"{TOO_FEW}: {seen} to check, {needed} needed")


def check_actor_tracks(seq: Sequence) -> list[CheckResult]:
    """The actors' flow checked geometrically, whatever the image shows (blurred, noisy): every
    track visible in both frames, on its own surface, moved by the flow lands where it is. On its
    own surface: the pixel nearest the track shows its instance, and the flows of the four pixels
    it is interpolated from differ from their mean by at most ``TRACK_SUPPORT_SPREAD_PX``. Where
    they differ more, the pixels see two motions (a silhouette, or a small animal's ear before
    its head: a few cm apart at a few metres, no depth jump by any relative bar), and the
    interpolation is the flow of neither: on a rabbit at 640x360 every track with spread
    under 0.11 px moved within 0.05 px of its flow, and every one over 0.7 px by 0.4 px or more."""
    out, n = [], seq.n_frames
    for kind, step in (("flow_fwd", 1), ("flow_bwd", -1)):
        errors, motion = [], []
        for view in VIEWS:
            for frame in range(max(0, -step), min(n, n - step)):
                here, there = seq.load(view, "tracks", frame), seq.load(view, "tracks", frame + step)
                ids = seq.load(view, "instance", frame)
                both = here["visible"] & there["visible"]
                xy, instance = here["xy_px"][both], here["instance"][both]
                rows = np.clip(np.rint(xy[:, 1]).astype(int), 0, ids.shape[0] - 1)
                cols = np.clip(np.rint(xy[:, 0]).astype(int), 0, ids.shape[1] - 1)
                flow = seq.load(view, kind, frame)
                support = np.stack([flow[r, c] for r, c in pixel_neighbours(xy[:, 0], xy[:, 1], ids.shape)])
                spread = np.linalg.norm(support - support.mean(axis=0), axis=-1).max(axis=0, initial=0.0)
                own = (ids[rows, cols] == instance) & (spread <= TRACK_SUPPORT_SPREAD_PX)
                if not own.any():
                    continue
                at = xy[own].astype(np.float32)
                sampled = np.stack([cv2.remap(flow[..., c], at[:, 0:1], at[:, 1:2], cv2.INTER_LINEAR)[:, 0]
                                    for c in range(2)], axis=1)
                moved = there["xy_px"][both][own] - xy[own]
                errors.append(np.linalg.norm(moved - sampled, axis=1))
                motion.append(np.linalg.norm(moved, axis=1))
        if sum(len(e) for e in errors) >= MIN_PIXELS:
            err, moved = np.concatenate(errors), np.concatenate(motion)
            out.append(_result(seq, f"actor_tracks_{kind[5:]}", "median px error of tracks moved by the flow",
                               float(np.median(err)), "<=", ACTOR_TRACK_MEDIAN_PX,
                               f"{len(err)} track points, median motion {np.median(moved):.2f} px"))
        elif _foreground_ids(seq):
            out.append(_too_few(seq, f"actor_tracks_{kind[5:]}", "median px error of tracks moved by the flow",
                                f"{sum(len(e) for e in errors)} track points"))
    return out


def check_stereo(seq: Sequence) -> list[CheckResult]:
    out, view_dependent = [], _view_dependent_ids(seq)
    for view, other in (("left", "right"), ("right", "left")):
        rel_errs, agree, photo = [], [], []
        for frame in range(seq.n_frames):
            depth, disparity = seq.load(view, "depth", frame), seq.load(view, "disparity", frame)
            valid = depth > 0
            expected = np.where(valid, seq.K[0, 0] * seq.baseline_m / np.where(valid, depth, 1.0), 0.0)
            rel_errs.append(np.abs(disparity - expected)[valid] / expected[valid])
            flow = disparity_as_flow(disparity, view)
            # Pixels the other camera can see by an independent z-buffer (a near occluder may
            # legitimately hide much of one view from the other): there the matches must agree.
            seen = splat_visibility(_points_in(seq, view, other, frame, depth), seq.K, depth.shape, valid,
                                    seq.load(other, "depth", frame))
            inside = np.isfinite(warp(depth, flow, cv2.INTER_NEAREST)) & valid & ~depth_edges(depth) & seen
            visible = visible_in_target(depth, flow, seq.load(other, "depth", frame)) & inside
            agree.append((visible.sum(), inside.sum()))
            rgb, rgb_other = _rgb01(seq, view, frame), _rgb01(seq, other, frame)
            diffs = [np.abs(warp(rgb_other, disparity_as_flow(disparity + shift, view)) - rgb).mean(axis=-1)
                     for shift in (0.0, STEREO_PHOTOMETRIC_PROBE_PX, -STEREO_PHOTOMETRIC_PROBE_PX)]
            ids_there = warp(seq.load(other, "instance", frame).astype(np.float32), flow, cv2.INTER_NEAREST)
            seen_elsewhere = np.isin(seq.load(view, "instance", frame), view_dependent) | np.isin(ids_there, view_dependent)
            keep = (visible & textured(rgb, PHOTOMETRIC_GRADIENT) & ~seen_elsewhere
                    & np.isfinite(diffs[1]) & np.isfinite(diffs[2]))
            photo.append(np.stack([d[keep] for d in diffs]))
        rel = np.concatenate(rel_errs)
        share = sum(a for a, _ in agree) / max(sum(b for _, b in agree), 1)
        if seq.stores("disparity"):  # else it is computed from the depth, and equal by construction
            # both files rounded to the sequence's precision: each by up to its relative error
            out.append(_result(seq, f"stereo_{view}", "max disparity vs fx*b/z rel error", rel.max() if len(rel) else 0.0,
                               "<=", DISPARITY_REL_ERR + 2 * relative_error(seq.precision)))
        out.append(_result(seq, f"stereo_{view}", "share of matches with equal depth", share, ">=",
                           STEREO_DEPTH_AGREEMENT_MIN))
        err = np.concatenate(photo, axis=1)
        if err.shape[1] >= MIN_PIXELS:
            aligned, *probes = np.nanmean(err, axis=1)
            out.append(_result(seq, f"stereo_{view}", "photometric error on textured pixels / with 2 px off",
                               aligned / max(min(probes), 1e-9), "<=", STEREO_PHOTOMETRIC_RATIO_MAX,
                               f"{err.shape[1]} pixels of the {_image_used(seq)}, {aligned:.4f} vs {min(probes):.4f}"))
    return out


def _depth_shift(depth_dst: np.ndarray, uv: np.ndarray, z_pred: np.ndarray, keep: np.ndarray) -> tuple[float, int]:
    """Least-squares horizontal shift s (px) such that the destination view shows the
    projected points at ``uv + (s, 0)``, from inverse depth (affine on planes, so bilinear
    sampling is exact there), refined by three Gauss-Newton steps so that curved surfaces
    do not bias it; also the number of pixels that constrain it."""
    inv = np.where(depth_dst > 0, 1.0 / np.where(depth_dst > 0, depth_dst, 1.0), 0.0).astype(np.float32)
    grad_x = cv2.Sobel(inv, cv2.CV_32F, 1, 0, ksize=1) / 2.0  # central difference
    map_x, map_y = uv[..., 0].astype(np.float32), uv[..., 1].astype(np.float32)
    sampled = cv2.remap(inv, map_x, map_y, cv2.INTER_LINEAR)
    g = cv2.remap(grad_x, map_x, map_y, cv2.INTER_LINEAR)
    smooth_dst = ~depth_edges(depth_dst, rel_step=SHIFT_STEP_REL, radius_px=2)
    keep = keep & (cv2.remap(smooth_dst.astype(np.uint8), map_x, map_y, cv2.INTER_NEAREST) > 0)
    keep &= np.abs(g) > 1e-4 * np.abs(sampled)  # slanted surfaces only: fronto-parallel ones carry no shift
    with np.errstate(divide="ignore", invalid="ignore"):
        target = 1.0 / z_pred
    keep &= np.abs(sampled - target) < 0.01 * sampled  # occluded in the destination view: another surface
    if keep.sum() < MIN_PIXELS:
        return 0.0, 0
    shift, sampled, g = 0.0, sampled[keep], g[keep]
    for step in range(3):
        if step:  # resample where the last estimate puts the points
            sampled = cv2.remap(inv, map_x + np.float32(shift), map_y, cv2.INTER_LINEAR)[keep]
            g = cv2.remap(grad_x, map_x + np.float32(shift), map_y, cv2.INTER_LINEAR)[keep]
        shift -= float(np.sum((sampled - target[keep]) * g) / np.sum(g**2))
    return shift, int(keep.sum())


def _plane_shift(seq: Sequence, view: str, frame: int) -> tuple[np.ndarray, float, int]:
    """Pixel shift (sx, sy) between the camera model and the rendered depth of the scene's
    known planes, their mean relative depth error, and the number of pixels used.

    On a plane n.X = o seen from centre C with rotation R, inverse depth is affine in pixel
    coordinates: 1/z = w . (x, y, 1) with w = K^-T R^T n / (o - n.C). If the renderer drew
    the plane where the camera model puts pixel p + s, then 1/z_rendered(p) - w.(p, 1) = w[:2] . s."""
    planes = seq.metadata.get("reference_planes", [])
    if not planes:
        return np.zeros(2), 0.0, 0
    depth, ids = seq.load(view, "depth", frame), seq.load(view, "instance", frame)
    cam2world = seq.cam2world(view, frame)
    rot, centre = cam2world[:3, :3], cam2world[:3, 3]
    grid = pixel_grid(depth.shape[1], depth.shape[0])
    homog = np.concatenate([grid, np.ones(depth.shape + (1,))], axis=-1)
    smooth = ~depth_edges(depth, radius_px=1)
    rows, residuals, rel = [], [], []
    for plane in planes:
        n = np.array(plane["normal"], float)
        denom = plane["offset_m"] - n @ centre
        keep = (ids == plane["id"]) & smooth & (depth > 0)
        if abs(denom) < 1e-9 or keep.sum() < MIN_PIXELS:
            continue
        w = np.linalg.inv(seq.K).T @ rot.T @ n / denom
        inv_pred = homog[keep] @ w
        residuals.append(1.0 / depth[keep] - inv_pred)
        rows.append(np.repeat(w[None, :2], keep.sum(), axis=0))
        rel.append(np.abs(depth[keep] * inv_pred - 1.0))
    if not rows:
        return np.zeros(2), 0.0, 0
    A, b = np.concatenate(rows), np.concatenate(residuals)
    shift, *_ = np.linalg.lstsq(A, b, rcond=None)
    return shift, float(np.concatenate(rel).mean()), len(b)


def check_cameras(seq: Sequence) -> list[CheckResult]:
    """Rig geometry from cameras.json, K against the stored field of view, and the cameras
    against what the renderer drew: left-view surface points projected through the right
    camera must land where the right view's depth shows them (no sub-pixel shift)."""
    rot_err, centre_err = 0.0, 0.0
    for frame in range(seq.n_frames):
        left, right = seq.cam2world("left", frame), seq.cam2world("right", frame)
        rot_err = max(rot_err, float(np.abs(left[:3, :3] - right[:3, :3]).max()))
        offset = left[:3, :3].T @ (right[:3, 3] - left[:3, 3])
        centre_err = max(centre_err, float(np.abs(offset - [seq.baseline_m, 0.0, 0.0]).max()))
    cams = seq.cameras
    width, height = cams["width"], cams["height"]
    hfov = seq.metadata["sampled"].get("camera", {}).get("hfov_deg", cams["hfov_deg"])
    fx_expected = (width / 2) / np.tan(np.radians(hfov) / 2)
    K = seq.K
    k_err = max(abs(K[0, 0] - fx_expected) / fx_expected, abs(K[1, 1] - fx_expected) / fx_expected,
                abs(K[0, 2] - (width - 1) / 2), abs(K[1, 2] - (height - 1) / 2))
    out = [
        _result(seq, "cameras", "max rotation difference left/right", rot_err, "<=", CAMERA_TOL),
        _result(seq, "cameras", "right centre offset error m", centre_err, "<=", CAMERA_TOL),
        _result(seq, "cameras", "K vs stored field of view", k_err, "<=", CAMERA_TOL),
    ]
    for view in VIEWS:
        found = [_plane_shift(seq, view, frame) for frame in range(seq.n_frames)]
        found = [f for f in found if f[2]]
        if found:
            weights = [f[2] for f in found]
            shift = np.average([f[0] for f in found], axis=0, weights=weights)
            rel = float(np.average([f[1] for f in found], weights=weights))
            out.append(_result(seq, "cameras", f"{view} view shift vs known planes px", float(np.hypot(*shift)), "<=",
                               SUBPIXEL_OFFSET_MAX_PX, f"(x, y) = ({shift[0]:+.4f}, {shift[1]:+.4f}) px"))
            out.append(_result(seq, "cameras", f"{view} depth vs known planes rel error", rel, "<=", PLANE_DEPTH_REL_ERR))
    shifts = []
    for frame in range(seq.n_frames):
        depth = seq.load("left", "depth", frame)
        uv, z = project(unproject(depth, K, seq.cam2world("left", frame)), K, seq.world2cam("right", frame))
        inside = (uv[..., 0] > 1) & (uv[..., 0] < width - 2) & (uv[..., 1] > 1) & (uv[..., 1] < height - 2)
        keep = (depth > 0) & ~depth_edges(depth, rel_step=SHIFT_STEP_REL, radius_px=2) & inside
        shift, used = _depth_shift(seq.load("right", "depth", frame), uv, z, keep)
        if used:
            shifts.append((shift, used))
    if shifts:
        shift = float(np.average([s for s, _ in shifts], weights=[w for _, w in shifts]))
        out.append(_result(seq, "cameras", "right view shift vs cameras px", abs(shift), "<=",
                           SUBPIXEL_OFFSET_MAX_PX, f"signed {shift:+.4f} px over {len(shifts)} frames"))
    return out


def check_ids(seq: Sequence) -> list[CheckResult]:
    fg = _foreground_ids(seq)
    known = {row["id"] for row in seq.metadata["instances"]} | {0}
    mismatched, unknown = 0, set()
    for frame in range(seq.n_frames):
        for view in VIEWS:
            ids = seq.load(view, "instance", frame)
            mismatched += int((seq.load(view, "mask", frame) != np.isin(ids, fg)).sum())
            unknown |= set(np.unique(ids).tolist()) - known
    return [
        _result(seq, "ids", "mask pixels differing from union of actor ids", mismatched, "<=", 0),
        _result(seq, "ids", "ids missing from the id table", len(unknown), "<=", 0,
                f"unknown ids {sorted(unknown)[:10]}" if unknown else ""),
    ]


def check_sgbm(seq: Sequence) -> list[CheckResult]:
    """OpenCV's semi-global matcher on the RGB pair agrees with the left disparity on textured
    pixels: an estimate that shares nothing with our geometry, to catch scale, sign or
    baseline mistakes that every other check could share."""
    within, total, view_dependent = 0, 0, _view_dependent_ids(seq)
    for frame in range(seq.n_frames):
        left = cv2.cvtColor(seq.load("left", "rgb_png", frame), cv2.COLOR_RGB2GRAY)
        right = cv2.cvtColor(seq.load("right", "rgb_png", frame), cv2.COLOR_RGB2GRAY)
        truth = seq.load("left", "disparity", frame)
        n_disp = int(np.ceil((truth.max() * 1.5 + 8) / 16) * 16)
        block = 5
        matcher = cv2.StereoSGBM_create(minDisparity=0, numDisparities=n_disp, blockSize=block, P1=8 * block**2,
                                        P2=32 * block**2, uniquenessRatio=10, disp12MaxDiff=1,
                                        mode=cv2.STEREO_SGBM_MODE_HH)
        estimate = matcher.compute(left, right).astype(np.float32) / 16.0
        laplacian = cv2.Laplacian(left.astype(np.float32), cv2.CV_32F, ksize=3)
        matchable = cv2.GaussianBlur(np.abs(laplacian), (5, 5), 0) > 4.0  # what block matching locks on
        keep = (estimate > 0) & matchable & (truth > 0) & ~depth_edges(seq.load("left", "depth", frame), radius_px=2)
        keep &= ~cv2.dilate(np.isin(seq.load("left", "instance", frame), view_dependent).astype(np.uint8),
                            np.ones((5, 5), np.uint8)).astype(bool)  # mirrors and glass match what they show
        keep[:, :n_disp] = False  # no match possible left of numDisparities
        within += int((np.abs(estimate - truth) <= 1.0)[keep].sum())
        total += int(keep.sum())
    if total < SGBM_MIN_PIXELS:
        return [_too_few(seq, "sgbm", "share within 1 px", f"{total} textured pixels", SGBM_MIN_PIXELS)]
    return [_result(seq, "sgbm", "share within 1 px", within / total, ">=", SGBM_WITHIN_1PX_MIN, f"{total} pixels")]


def _points_in(seq: Sequence, view: str, target_view: str, frame: int, depth: np.ndarray) -> np.ndarray:
    """The surface points of ``view``'s pixels in ``target_view``'s camera coordinates."""
    return to_camera(unproject(depth, seq.K, seq.cam2world(view, frame)), seq.world2cam(target_view, frame))


def _cam_points(seq: Sequence, view: str, frame: int) -> np.ndarray:
    depth = seq.load(view, "depth", frame)
    return unproject(depth, seq.K, np.eye(4))


def check_scene_flow(seq: Sequence) -> list[CheckResult]:
    """Scene flow agrees with optical flow (project P_t + scene flow) and with disparity change."""
    out = []
    fx_b, q = seq.K[0, 0] * seq.baseline_m, relative_error(seq.precision)
    for direction, step in (("fwd", 1), ("bwd", -1)):
        flow_err, dchange_err = [], []
        for view in VIEWS:
            for frame in range(seq.n_frames):
                if not 0 <= frame + step < seq.n_frames:
                    continue
                depth = seq.load(view, "depth", frame)
                valid = depth > 0
                points = _cam_points(seq, view, frame)
                moved = points + seq.load(view, f"scene_flow_{direction}", frame)
                uv, z = project(moved, seq.K, np.eye(4))
                grid = pixel_grid(depth.shape[1], depth.shape[0])
                keep = valid & (z > 0)
                flow = seq.load(view, f"flow_{direction}", frame)
                # Less what rounding to the stored precision can make: the flow's and the scene
                # flow's (which moves the projection by about as much), and in the disparity
                # change the rounding of both disparities it compares and of the change itself.
                flow_err.append(np.maximum(np.linalg.norm(uv - grid - flow, axis=-1)
                                           - 2 * q * np.linalg.norm(flow, axis=-1), 0.0)[keep])
                disp_now, disp_then = fx_b / np.where(keep, depth, 1.0), fx_b / np.where(keep, z, 1.0)
                change = seq.load(view, f"disparity_change_{direction}", frame)
                dchange_err.append(np.maximum(np.abs(change - (disp_then - disp_now))
                                              - 3 * q * (disp_now + disp_then + np.abs(change)), 0.0)[keep])
        if flow_err:
            err = np.concatenate(flow_err)
            out.append(_result(seq, f"scene_flow_{direction}", "projected scene flow vs flow mean px", err.mean(), "<=",
                               SCENE_FLOW_VS_FLOW_PX))
            out.append(_result(seq, f"scene_flow_{direction}", "disparity change vs scene flow max px",
                               np.concatenate(dchange_err).max(), "<=", DISPARITY_CHANGE_ABS_PX))
    return out


def check_occlusion(seq: Sequence) -> list[CheckResult]:
    """Occlusion masks against an independent z-buffer: every pixel's surface point is splatted
    into the target view, and a pixel is visible when it is the nearest to land on its pixel."""
    out = []
    cases = [("occlusion_stereo", 0, None)] + [(f"occlusion_{d}", s, d) for d, s in (("fwd", 1), ("bwd", -1))]
    for kind, step, direction in cases:
        missing = [k for k in (kind, f"scene_flow_{direction}" if direction else kind) if not seq.stores(k)]
        if missing:
            out.append(_skipped(seq, kind, list(dict.fromkeys(missing))))
            continue
        agree, total = 0, 0
        for view in VIEWS:
            target_view = other_view(view) if direction is None else view
            for frame in range(seq.n_frames):
                if not 0 <= frame + step < seq.n_frames:
                    continue
                depth = seq.load(view, "depth", frame)
                if direction is None:
                    target = _points_in(seq, view, target_view, frame, depth)
                else:
                    target = _cam_points(seq, view, frame) + seq.load(view, f"scene_flow_{direction}", frame)
                visible = splat_visibility(target, seq.K, depth.shape, depth > 0,
                                           seq.load(target_view, "depth", frame + step))
                keep = (depth > 0) & ~depth_edges(depth, radius_px=2)  # the two methods may differ at edges
                agree += int((seq.load(view, kind, frame) == ~visible)[keep].sum())
                total += int(keep.sum())
        if total:
            out.append(_result(seq, kind, "agreement with z-buffer splatting", agree / total, ">=",
                               OCCLUSION_AGREEMENT_MIN))
    return out


def check_normals(seq: Sequence) -> list[CheckResult]:
    unit_err, facing, plane_angles = 0.0, [], []
    planes = seq.metadata.get("reference_planes", [])
    for view in VIEWS:
        for frame in range(seq.n_frames):
            depth, normal = seq.load(view, "depth", frame), seq.load(view, "normal", frame)
            valid = depth > 0
            unit_err = max(unit_err, float(np.abs(np.linalg.norm(normal[valid], axis=-1) - 1.0).max(initial=0.0)))
            points = _cam_points(seq, view, frame)
            facing.append(((normal * points).sum(axis=-1) < 0)[valid])
            ids = seq.load(view, "instance", frame)
            rot = seq.world2cam(view, frame)[:3, :3]
            smooth = ~depth_edges(depth)
            for plane in planes:
                keep = (ids == plane["id"]) & smooth
                if keep.sum() < MIN_PIXELS:
                    continue
                n = rot @ np.array(plane["normal"], float)
                n = n if (points[keep] @ n).mean() < 0 else -n  # the side that faces the camera
                cos = np.clip(normal[keep] @ n, -1.0, 1.0)
                plane_angles.append(np.degrees(np.arccos(cos)))
    out = [_result(seq, "normals", "max | |n| - 1 |", unit_err, "<=", NORMAL_UNIT_TOL),
           _result(seq, "normals", "share facing the camera", float(np.concatenate(facing).mean()), ">=",
                   NORMAL_FACING_MIN)]
    if plane_angles:
        out.append(_result(seq, "normals", "angle to known planes mean deg", float(np.concatenate(plane_angles).mean()),
                           "<=", NORMAL_PLANE_DEG))
    return out


def check_semantic(seq: Sequence) -> list[CheckResult]:
    lut = semantic_lut(seq.metadata["instances"])
    wrong = 0
    for view in VIEWS:
        for frame in range(seq.n_frames):
            ids = seq.load(view, "instance", frame)
            wrong += int((seq.load(view, "semantic", frame) != lut[np.minimum(ids, len(lut) - 1)]).sum())
    return [_result(seq, "semantic", "pixels whose class differs from their instance's category", wrong, "<=", 0)]


CHECKS = {
    "completeness": check_completeness,
    "static_flow": check_static_flow,
    "actor_flow": check_actor_flow,
    "actor_tracks": check_actor_tracks,
    "stereo": check_stereo,
    "cameras": check_cameras,
    "ids": check_ids,
    "sgbm": check_sgbm,
    "scene_flow": check_scene_flow,
    "occlusion": check_occlusion,
    "normals": check_normals,
    "semantic": check_semantic,
}


# What each check reads (besides the cameras); a check whose inputs the sequence does not store
# is reported as skipped. The occlusion check runs on the masks stored and says which it skipped.
CHECK_INPUTS: dict[str, tuple[str, ...]] = {
    "static_flow": ("depth", "instance", "flow_fwd", "flow_bwd"),
    "actor_flow": ("depth", "instance", "flow_fwd", "flow_bwd", "rgb_png"),
    "actor_tracks": ("instance", "tracks", "flow_fwd", "flow_bwd"),
    "stereo": ("depth", "disparity", "instance", "rgb_png"),
    "cameras": ("depth", "instance"),
    "ids": ("instance", "mask"),
    "sgbm": ("depth", "disparity", "instance", "rgb_png"),
    "scene_flow": ("depth", "flow_fwd", "flow_bwd", "scene_flow_fwd", "scene_flow_bwd", "disparity_change_fwd",
                   "disparity_change_bwd"),
    "occlusion": ("depth",),
    "normals": ("depth", "normal", "instance"),
    "semantic": ("instance", "semantic"),
}


def validate_sequence(root: str | Path) -> list[CheckResult]:
    """All checks of one sequence; with files missing or damaged only completeness runs, and a
    sequence whose metadata or cameras cannot be read fails completeness with the reason."""
    seq = Sequence(root)
    try:
        results = check_completeness(seq)
    except (SequenceError, KeyError, TypeError, ValueError) as err:
        reason = str(err) if isinstance(err, SequenceError) else \
            f"metadata.json or cameras.json is malformed ({type(err).__name__}: {err})"
        return [CheckResult(Path(root).name, "completeness", "problems", 1.0, "<= 0", False, reason)]
    if not results[0].passed:
        return results
    for name, check in CHECKS.items():
        if name == "completeness":
            continue
        missing = [k for k in CHECK_INPUTS[name] if not seq.stores(k) and not seq.derives(k)]
        results += [_skipped(seq, name, missing)] if missing else check(seq)
    return results


def format_table(results: list[CheckResult]) -> str:
    rows = [("sequence", "check", "metric", "value", "threshold", "result")]
    for r in results:
        rows.append((r.sequence, r.check, r.metric, f"{r.value:.4g}", r.threshold,
                     ("skipped" if r.detail.startswith(SKIPPED) else "ok" if r.passed else "FAIL")
                     + (f"  {r.detail}" if r.detail else "")))
    widths = [max(len(row[i]) for row in rows) for i in range(5)]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row[:5], widths)) + "  " + row[5] for row in rows)


def write_report(results: list[CheckResult], path: str | Path) -> None:
    Path(path).write_text(json.dumps({"passed": all(r.passed for r in results),
                                      "results": [asdict(r) for r in results]}, indent=1) + "\n")
