"""Real Cycles renders at tiny resolution, checked against independent computations."""

import numpy as np
import pytest
from helpers import TINY, fixed_camera, wall_scene

from dr_render.cameras import Intrinsics, project
from dr_render.geometry import depth_edges, disparity_as_flow, reprojection_flow, visible_in_target, warp
from dr_render.pipeline import SequencePlan, render_sequence
from dr_render.io.sequence import Sequence

pytestmark = pytest.mark.render


def _render(tmp_path, scene, path, settings=TINY):
    render_sequence(SequencePlan(scene, path, {}), settings, tmp_path, progress=False)
    return Sequence(tmp_path)


def test_depth_is_planar_z_at_the_corners(tmp_path):
    distance = 3.0
    intr = Intrinsics.from_hfov(64, 48, 90.0)
    seq = _render(tmp_path, wall_scene(distance), fixed_camera(intr), TINY.__class__(**{**TINY.to_dict(), "n_frames": 1}))
    depth = seq.load("left", "depth", 0)
    assert depth.dtype == np.float32 and depth.shape == (48, 64)
    # Radial distance at a corner pixel would be ~1.6x larger under a 90 degree field of view.
    for corner in (depth[0, 0], depth[0, -1], depth[-1, 0], depth[-1, -1]):
        assert corner == pytest.approx(distance, abs=1e-4)
    assert np.abs(depth - distance).max() < 1e-4
    disparity = seq.load("left", "disparity", 0)
    assert np.allclose(disparity, intr.fx * 0.1 / distance, rtol=1e-5)


def test_pixel_centres_sit_at_integer_coordinates(tmp_path):
    """A sphere's silhouette centroid (first-sample ids, exact at pixel centres) lands where
    K and the camera project its centre: a half-pixel convention error would show as 0.5 px."""
    settings = TINY.__class__(**{**TINY.to_dict(), "width": 128, "height": 96, "n_frames": 1})
    intr = Intrinsics.from_hfov(128, 96, 60.0)
    centre = np.array([0.23, 2.0, -0.11])
    seq = _render(tmp_path, wall_scene(4.0, marker_at=centre, marker_radius_m=0.2), fixed_camera(intr), settings)
    for view in ("left", "right"):
        ids = seq.load(view, "instance", 0)
        ys, xs = np.nonzero(ids == 2)
        assert len(xs) > 300
        # A sphere projects to an ellipse whose centre is offset from the projected centre
        # off-axis; compare with the centroid of the analytically projected silhouette instead.
        uv, _ = project(_sphere_silhouette_points(centre, 0.2, seq.cam2world(view, 0)), seq.K, seq.world2cam(view, 0))
        expected = _filled_centroid(uv, 128, 96)
        assert np.hypot(xs.mean() - expected[0], ys.mean() - expected[1]) < 0.1


def _sphere_silhouette_points(centre, radius, cam2world, n=720):
    """Points on the sphere's occluding contour as seen from the camera centre."""
    eye = cam2world[:3, 3]
    axis = centre - eye
    dist = np.linalg.norm(axis)
    axis /= dist
    u = np.cross(axis, [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    back = radius**2 / dist  # contour circle sits this far from the centre towards the eye
    ring_r = np.sqrt(radius**2 - back**2)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return centre - back * axis + ring_r * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)


def _filled_centroid(polygon_uv, width, height):
    """Centroid of the pixel centres inside a polygon, pixel centres at integer coordinates."""
    import cv2

    xs, ys = np.meshgrid(np.arange(width), np.arange(height))
    contour = polygon_uv.astype(np.float32).reshape(-1, 1, 2)
    inside = np.array([cv2.pointPolygonTest(contour, (float(x), float(y)), False) >= 0
                       for x, y in zip(xs.ravel(), ys.ravel())]).reshape(height, width)
    return xs[inside].mean(), ys[inside].mean()


def test_static_scene_flow_equals_reprojection(static_sequence):
    seq = static_sequence
    for view in ("left", "right"):
        for frame, kind, other in ((0, "flow_fwd", 1), (1, "flow_fwd", 2), (1, "flow_bwd", 0), (2, "flow_bwd", 1)):
            depth = seq.load(view, "depth", frame)
            flow = seq.load(view, kind, frame)
            expected, _ = reprojection_flow(depth, seq.K, seq.cam2world(view, frame), seq.world2cam(view, other))
            keep = ~depth_edges(depth)
            err = np.linalg.norm(flow - expected, axis=-1)[keep]
            magnitude = np.linalg.norm(expected, axis=-1)[keep].mean()
            assert magnitude > 1.0, "the test camera must move enough for the check to mean something"
            assert err.mean() < 0.05, f"{view} {kind} frame {frame}: mean error {err.mean():.4f} px"
            assert np.percentile(err, 99) < 0.2


def test_disparity_warps_right_view_onto_left(static_sequence):
    seq = static_sequence
    for view, other in (("left", "right"), ("right", "left")):
        depth = seq.load(view, "depth", 1)
        disparity = seq.load(view, "disparity", 1)
        flow = disparity_as_flow(disparity, view)
        # Geometry: the matched pixel of the other view sees the same depth (rectified pair).
        visible = visible_in_target(depth, flow, seq.load(other, "depth", 1)) & ~depth_edges(depth)
        assert visible.mean() > 0.3  # tiny, cluttered frames: many pixels sit at edges or creases
        rgb, rgb_other = seq.load(view, "rgb_exr", 1), seq.load(other, "rgb_exr", 1)
        err = np.nanmean(np.abs(warp(rgb_other, flow) - rgb)[visible])
        wrong_sign = np.nanmean(np.abs(warp(rgb_other, -flow) - rgb)[visible])
        assert err < 0.25 * wrong_sign, (err, wrong_sign)


def test_same_seed_gives_identical_ground_truth(static_plan, static_sequence, tmp_path):
    render_sequence(static_plan, TINY, tmp_path, progress=False)
    again = Sequence(tmp_path)
    for view in ("left", "right"):
        for kind, frame in (("depth", 1), ("disparity", 1), ("flow_fwd", 1), ("flow_bwd", 1), ("instance", 2), ("mask", 0)):
            assert np.array_equal(static_sequence.load(view, kind, frame), again.load(view, kind, frame)), (view, kind)


def test_multiview_and_separate_renders_give_the_same_ground_truth(static_plan, static_sequence, tmp_path):
    from dataclasses import replace

    render_sequence(static_plan, replace(TINY, multiview=True), tmp_path, progress=False)
    multiview = Sequence(tmp_path)
    assert multiview.metadata["identity"] == static_sequence.metadata["identity"]
    for view in ("left", "right"):
        for kind in ("depth", "flow_fwd", "flow_bwd", "instance", "scene_flow_fwd", "normal", "occlusion_stereo"):
            assert np.array_equal(multiview.load(view, kind, 1), static_sequence.load(view, kind, 1)), (view, kind)
        # Images differ only by sampling noise (multiview seeds the views' samples differently).
        diff = np.abs(multiview.load(view, "rgb_png", 1).astype(float) - static_sequence.load(view, "rgb_png", 1))
        assert diff.mean() < 0.03 * 255
