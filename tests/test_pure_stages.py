"""Stages before the backend: no Blender needed, and none is imported."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import TINY, furnished_scenes

from dr_render.annotations import disparity_from_depth
from dr_render.srgb import linear_to_srgb8
from dr_render.assembly import assemble, scene_digest
from dr_render.backends.blender.passes import decode_depth, decode_flow, decode_instance_ids
from dr_render.cameras import Intrinsics, invert_rigid, look_at, opencv_to_blender, project, unproject
from dr_render.settings import SettingsError, parse_resolution, settings_for
from dr_render.spec import SpecError, UnknownSceneError, known_scenes, load_spec, parse_spec
from dr_render.trajectory import load_preset, sample_camera_path



def test_pure_stages_import_without_bpy():
    code = ("import sys, dr_render.pipeline, dr_render.cli, dr_render.geometry, dr_render.io.sequence, "
            "dr_render.backends.blender.passes; assert 'bpy' not in sys.modules, 'bpy was imported'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_every_named_scene_assembles_deterministically():
    """Assembled again, each scene is the same to the last digit; another seed gives another."""
    assert len(known_scenes()) == 18
    for name, a, other in zip(known_scenes(), furnished_scenes(0), furnished_scenes(1)):
        again = assemble(load_spec(name), 0, 2, 30.0)
        assert scene_digest(again) == scene_digest(a), name
        assert all(np.array_equal(x.mesh.vertices, y.mesh.vertices) for x, y in zip(again.objects, a.objects)), name
        assert scene_digest(other) != scene_digest(a), name


def test_the_scene_digest_ignores_last_bits_but_not_a_micrometre():
    """A sequence resumed on another CPU, whose maths leaves other last bits in the same
    geometry, is still the same sequence; a scene moved by a micrometre is not."""
    from dataclasses import replace

    scene = furnished_scenes(0)[0]
    first = scene.objects[0]

    def moved(vertices):
        return replace(scene, objects=(replace(first, mesh=replace(first.mesh, vertices=vertices)), *scene.objects[1:]))

    ulp = np.nextafter(first.mesh.vertices, np.inf)  # every coordinate one bit up
    assert not np.array_equal(ulp, first.mesh.vertices)
    assert scene_digest(moved(ulp)) == scene_digest(scene)
    assert scene_digest(moved(first.mesh.vertices + [0.0, 0.0, 2e-6])) != scene_digest(scene)


def test_seed_changes_layout_cast_path_and_baseline():
    preset = load_preset("handheld")
    plans = []
    for seed in (1, 2):
        scene = assemble(load_spec("apartment_0"), seed, 10, 30.0)
        path, params = sample_camera_path(scene, seed, 64, 48, preset)
        plans.append((scene, path, params))
    (s1, p1, q1), (s2, p2, q2) = plans
    assert s1.params["room"] != s2.params["room"]
    assert q1["baseline_m"] != q2["baseline_m"]
    assert not np.allclose(p1.left_cam2world, p2.left_cam2world)


def test_camera_paths_are_rectified_in_range_and_in_free_space():
    preset = load_preset("handheld")
    baselines = []
    for seed in range(12):
        scene = assemble(load_spec("room_0"), seed, 20, 30.0)
        path, params = sample_camera_path(scene, seed, 64, 48, preset)
        baselines.append(path.baseline_m)
        for frame in range(-1, 21):
            left, right = path.cam2world("left", frame), path.cam2world("right", frame)
            assert np.allclose(left[:3, :3], right[:3, :3])
            assert np.allclose(invert_rigid(right) @ left[:, 3], [-path.baseline_m, 0, 0, 1])
            assert np.allclose(left[:3, :3].T @ left[:3, :3], np.eye(3))
            assert 1.0 < left[2, 3] < 1.5
        centres = path.left_cam2world[:, :2, 3]
        assert scene.occupancy.clearance_at(centres).min() >= preset.clearance_m
        speed = np.linalg.norm(np.diff(path.left_cam2world[:, :3, 3], axis=0), axis=1) * 30.0
        assert speed.max() < 1.5, "a handheld camera moves at most at walking speed"
    assert min(baselines) >= 0.04 and max(baselines) <= 0.30 and max(baselines) - min(baselines) > 0.1


def test_flow_decoder_signs_follow_cycles_vector_layout():
    # A point moving right by 2 px and down by 1 px per frame (raster y up in Cycles):
    # p(t-1) - p(t) = (-2, +1) in raster coordinates, p(t) - p(t+1) likewise.
    vector = np.zeros((2, 3, 4), np.float32)
    vector[...] = [-2.0, 1.0, -2.0, 1.0]
    fwd, bwd = decode_flow(vector)
    assert np.allclose(fwd, [2.0, 1.0]) and np.allclose(bwd, [-2.0, -1.0])


def test_depth_and_id_decoders():
    assert np.array_equal(decode_depth(np.array([[1.5, 1e10, 65504.0, np.inf]])), np.array([[1.5, 0, 0, 0]], np.float32))
    assert decode_instance_ids(np.array([[0.0, 3.0, 17.0]])).tolist() == [[0, 3, 17]]
    with pytest.raises(ValueError, match="first sample"):
        decode_instance_ids(np.array([[2.5]]))


def test_disparity_and_srgb():
    assert np.allclose(disparity_from_depth(np.array([[2.0, 0.0]], np.float32), 500.0, 0.1), [[25.0, 0.0]])
    srgb = linear_to_srgb8(np.array([-0.1, 0.0031308, 0.18, 1.0, 2.0]))
    assert srgb.tolist() == [0, 10, 118, 255, 255]  # 18% grey encodes to 46% (117.65)


def test_our_srgb_agrees_with_colour_science():
    """The hand-written transfer function (kept for speed: dr_render/srgb.py) against
    colour-science's, both ways, to float32 rounding."""
    import warnings

    from dr_render.srgb import srgb8_to_linear, srgb_to_linear
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # matplotlib is not installed: colour says so on import
        import colour
    x = np.random.default_rng(0).uniform(0.0, 1.0, 100_000).astype(np.float32) ** 2.2
    ours = linear_to_srgb8(x).astype(int)
    theirs = np.rint(colour.cctf_encoding(x.astype(np.float64), function="sRGB") * 255.0).astype(int)
    assert np.abs(ours - theirs).max() <= 1 and (ours != theirs).mean() < 1e-3  # ties round either way
    codes = np.arange(256)
    assert np.allclose(srgb8_to_linear(codes.astype(np.uint8)), colour.cctf_decoding(codes / 255.0, function="sRGB"),
                       atol=3e-7)
    assert np.allclose(srgb_to_linear(codes / 255.0), colour.cctf_decoding(codes / 255.0, function="sRGB"), atol=1e-12)


def test_camera_projection_round_trip_and_blender_axes():
    intr = Intrinsics.from_hfov(64, 48, 70.0)
    assert (intr.cx, intr.cy) == (31.5, 23.5) and intr.hfov_deg == pytest.approx(70.0)
    cam = look_at(np.array([1.0, 2.0, 1.2]), np.array([3.0, 4.0, 1.0]))
    depth = np.full((48, 64), 2.5)
    points = unproject(depth, intr.K, cam)
    uv, z = project(points, intr.K, invert_rigid(cam))
    xs, ys = np.meshgrid(np.arange(64), np.arange(48))
    assert np.allclose(uv[..., 0], xs) and np.allclose(uv[..., 1], ys) and np.allclose(z, 2.5)
    blender = opencv_to_blender(cam)
    assert np.allclose(blender[:3, 2], -cam[:3, 2])  # Blender looks down its -Z
    assert np.allclose(blender[:3, 1], -cam[:3, 1])  # and its +Y is image up
    assert cam[2, 1] < 0  # OpenCV's image y points down in the world


def test_spec_and_settings_errors_name_the_problem():
    with pytest.raises(UnknownSceneError, match="known scenes: apartment_0, apartment_1"):
        load_spec("apartment_9")
    with pytest.raises(SpecError, match=r"unknown keys \['colour'\]"):
        parse_spec({"name": "x", "room": {"width_m": [4, 5], "depth_m": [4, 5], "height_m": [2.5, 2.6]},
                    "colour": 1}, "x.toml")
    with pytest.raises(SpecError, match="'width_m' must be a"):
        parse_spec({"name": "x", "room": {"width_m": 4, "depth_m": [4, 5], "height_m": [2.5, 2.6]}}, "x.toml")
    with pytest.raises(SettingsError, match="WIDTHxHEIGHT"):
        parse_resolution("640*360")
    with pytest.raises(SettingsError, match="unknown preset"):
        settings_for("fast")
    assert settings_for("paper").width == 1280 and settings_for("paper").n_frames == 300
    assert TINY.identity() == settings_for("preview", **{k: v for k, v in TINY.to_dict().items()}).identity()


def test_missing_system_library_gets_an_actionable_error(tmp_path):
    fake = tmp_path / "bpy.py"
    fake.write_text("raise ImportError('libXrender.so.1: cannot open shared object file: No such file or directory')\n")
    env = {"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"}
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", "--scene", "room_0", "--seed", "1", "--frames", "1",
                             "--resolution", "32x24", "--out", str(tmp_path / "o")], capture_output=True, text=True,
                            timeout=120, env=env, cwd=Path(__file__).resolve().parent.parent)
    assert result.returncode == 2
    assert "libXrender.so.1" in result.stderr and "install.sh" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_opencv_pytorch3d_round_trip_and_conventions():
    from dr_render.cameras import opencv_to_pytorch3d, pytorch3d_to_opencv

    intr = Intrinsics.from_hfov(128, 72, 65.0)
    cam2world = look_at(np.array([1.0, 2.0, 1.3]), np.array([3.0, 2.5, 1.0]))
    world2cam = invert_rigid(cam2world)
    vp = opencv_to_pytorch3d(world2cam, intr.K, 128, 72)
    assert vp["principal_point"] == [0.0, 0.0]  # a centred camera
    back, K = pytorch3d_to_opencv(vp, 128, 72)
    assert np.allclose(back, world2cam) and np.allclose(K, intr.K)
    # Row-vector convention: X_cam = X_world @ R + T, with x left and y up.
    point = np.array([3.0, 2.5, 1.0])
    p3d = point @ np.array(vp["R"]) + np.array(vp["T"])
    cv = world2cam[:3, :3] @ point + world2cam[:3, 3]
    assert np.allclose(p3d, [-cv[0], -cv[1], cv[2]])
    # A rectified right camera's T is the left's plus [b, 0, 0].
    offset = np.eye(4)
    offset[0, 3] = 0.12
    right = opencv_to_pytorch3d(invert_rigid(cam2world @ offset), intr.K, 128, 72)
    assert np.allclose(np.array(right["T"]) - np.array(vp["T"]), [0.12, 0, 0])
    assert np.allclose(right["R"], vp["R"])


def test_exposure_brings_the_log_average_to_the_key_within_its_range():
    from dr_render.annotations import EXPOSURE_KEY, EXPOSURE_RANGE_EV, exposure_ev

    grey = np.full((4, 4, 3), 0.05)
    ok = np.ones((4, 4), bool)
    assert exposure_ev([grey], [ok]) == pytest.approx(np.log2(EXPOSURE_KEY / 0.05))
    sky = grey.copy()
    sky[:2] = 50.0  # bright pixels without a surface (a window) do not count
    assert exposure_ev([sky], [np.arange(16).reshape(4, 4) >= 8]) == pytest.approx(np.log2(EXPOSURE_KEY / 0.05))
    assert exposure_ev([np.full((2, 2, 3), 1e-6)], [np.ones((2, 2), bool)]) == EXPOSURE_RANGE_EV[1]
    assert linear_to_srgb8(np.array([0.09]), ev=1.0)[0] == linear_to_srgb8(np.array([0.18]))[0]


def test_a_track_behind_its_own_body_is_hidden_and_seam_copies_count_once():
    """A point 2.5 cm behind the surface of its own body at 3.6 m (a rabbit's far flank) is
    hidden, though within 1% of the depth; on the surface, or at a silhouette, it is visible.
    A vertex split at a texture seam is tracked once."""
    from types import SimpleNamespace

    from dr_render.annotations import track_annotations, track_point_indices
    from dr_render.cameras import Intrinsics

    K = Intrinsics(32, 24, 30.0, 30.0, 15.5, 11.5).K
    depth = np.full((24, 32), 3.6, np.float32)
    ids = np.full((24, 32), 7, np.uint16)
    ids[:, 20:] = 3  # another instance from column 20 on
    pixels = np.array([[10.3, 8.6], [10.3, 8.6], [19.6, 8.6]])
    z = np.array([3.6, 3.625, 3.61])
    points = np.column_stack([(pixels - K[:2, 2]) / np.diag(K)[:2] * z[:, None], z])
    visible = track_annotations(points, np.array([7, 7, 7]), K, np.eye(4), depth, ids)["visible"]
    assert visible.tolist() == [True, False, True]
    rest = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0]], float)
    scene = SimpleNamespace(actors=[SimpleNamespace(rest=SimpleNamespace(vertices=rest))])
    assert sorted(track_point_indices(scene)[0].tolist()) == [0, 1, 3]


def test_the_z_buffer_check_sees_an_occluder_only_the_target_view_sees():
    """A wall 3 m away seen by both cameras of a 27 cm rig; beside the left camera a curtain
    0.5 m away covers the left view's left quarter, which the right view never sees. The right
    view's pixels behind it are hidden in the left view: the stored masks' method
    (``occlusion_mask``) says so, and the validator's z-buffer must agree once it holds what
    the target view sees itself."""
    from dr_render.geometry import occlusion_mask, splat_visibility

    width, height, baseline = 160, 90, 0.27
    K = Intrinsics.from_hfov(width, height, 70.0).K
    wall = np.full((height, width), 3.0)
    left_depth = wall.copy()
    left_depth[:, : width // 4] = 0.5  # the curtain, in the left view only
    right_points = unproject(wall, K, np.eye(4))
    in_left = right_points + [baseline, 0.0, 0.0]  # the right camera sits +x of the left one
    valid = wall > 0
    stored_hidden = occlusion_mask(in_left, K, left_depth, valid)
    seen = splat_visibility(in_left, K, wall.shape, valid, left_depth)
    u_left = K[0, 0] * in_left[..., 0] / in_left[..., 2] + K[0, 2]
    behind_curtain = u_left < width // 4 - 1
    assert behind_curtain.mean() > 0.1
    assert stored_hidden[behind_curtain].all() and not seen[behind_curtain].any()
    clear = (u_left > width // 4 + 1) & (u_left < width - 1)  # away from the curtain's edge and the image's
    assert clear.mean() > 0.5 and not stored_hidden[clear].any() and seen[clear].all()
    assert splat_visibility(in_left, K, wall.shape, valid)[behind_curtain].all()  # blind to it without the map
