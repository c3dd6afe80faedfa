"""`dr-render validate`: each check passes on a real render and fails, naming itself, on a
deliberately broken copy."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from dr_render.io.exr import write_exr
from dr_render.io.sequence import Sequence
from dr_render.validate import TOO_FEW, validate_sequence

pytestmark = pytest.mark.render


def _failed(results) -> dict[str, list]:
    out = {}
    for r in results:
        if not r.passed:
            out.setdefault(r.check, []).append(r)
    return out


@pytest.fixture
def broken(cli_sequence, tmp_path):
    """A fresh copy of the CLI's sequence to break."""
    dst = tmp_path / "seq"
    shutil.copytree(cli_sequence.root, dst)
    return Sequence(dst)


def _rewrite_flow(seq, kind, fn):
    for view in ("left", "right"):
        for frame in range(seq.n_frames):
            path = seq.layout.path(view, kind, frame)
            if path.exists():
                flow = fn(seq.load(view, kind, frame), view, frame)
                write_exr(path, {"u": flow[..., 0], "v": flow[..., 1]})


def test_a_real_render_passes_every_check(cli_sequence, static_sequence):
    for seq in (cli_sequence, static_sequence):
        results = validate_sequence(seq.root)
        assert not _failed(results), [r for r in results if not r.passed]
        checks = {r.check for r in results}
        assert {"completeness", "static_flow_fwd", "static_flow_bwd", "stereo_left", "stereo_right", "cameras",
                "ids", "sgbm"} <= checks
    assert {"actor_flow_fwd", "actor_flow_bwd", "actor_tracks_fwd", "actor_tracks_bwd"} <= \
        {r.check for r in validate_sequence(cli_sequence.root) if TOO_FEW not in r.detail}


def test_a_tiny_render_through_the_phone_camera_passes(tmp_path):
    """Issue 46's case: the preview preset's phone camera (motion blur over 1/100 s or so, noise)
    at 64x48 and 4 samples: a correct render, which validate used to fail (stereo_right's
    photometric ratio 0.858 over 666 pixels). Every check passes or says it skipped."""
    out = tmp_path / "seq"
    render = subprocess.run([sys.executable, "-m", "dr_render.cli", "--scene", "apartment_0", "--seed", "3", "--preset",
                             "preview", "--frames", "4", "--resolution", "64x48", "--samples", "4", "--out", str(out),
                             "--quiet"], capture_output=True, text=True, timeout=600)
    assert render.returncode == 0, render.stderr[-2000:]
    results = validate_sequence(out)
    assert not _failed(results), [r for r in results if not r.passed]
    assert {"stereo_left", "stereo_right", "static_flow_fwd"} <= {r.check for r in results if TOO_FEW not in r.detail}


def test_sgbm_agrees_on_a_real_render_and_catches_scaled_disparity(sgbm_sequence, tmp_path):
    results = {(r.check, r.metric): r for r in validate_sequence(sgbm_sequence.root)}
    sgbm = results[("sgbm", "share within 1 px")]
    assert sgbm.passed and np.isfinite(sgbm.value), sgbm
    dst = tmp_path / "seq"
    shutil.copytree(sgbm_sequence.root, dst)
    seq = Sequence(dst)
    for frame in range(seq.n_frames):
        write_exr(seq.layout.path("left", "disparity", frame), {"D": seq.load("left", "disparity", frame) * 1.5})
    assert "sgbm" in _failed(validate_sequence(dst))


def test_flipped_flow_sign_fails_flow_checks(broken):
    """Flipped forward flow fails the static scene's check and the actors' (the tracks, whatever
    the image shows; the photometric one too where the actor moves enough to show it: one that
    stands nearly still, as this sequence's person now does at 0.17 px a frame, does not)."""
    _rewrite_flow(broken, "flow_fwd", lambda f, v, t: -f)
    failed = _failed(validate_sequence(broken.root))
    assert "static_flow_fwd" in failed and "actor_tracks_fwd" in failed
    assert "static_flow_bwd" not in failed and "actor_tracks_bwd" not in failed


def test_flipped_actor_flow_fails_actor_check_only(broken):
    def flip_on_actors(flow, view, frame):
        mask = broken.load(view, "mask", frame)
        flow[mask] *= -1
        return flow

    _rewrite_flow(broken, "flow_bwd", flip_on_actors)
    failed = _failed(validate_sequence(broken.root))
    assert "actor_flow_bwd" in failed and "static_flow_bwd" not in failed
    # ... and the geometric check of the point tracks, which does not look at the image.
    assert "actor_tracks_bwd" in failed and "actor_tracks_fwd" not in failed


def test_scaled_disparity_fails_stereo(broken):
    for frame in range(broken.n_frames):
        path = broken.layout.path("right", "disparity", frame)
        write_exr(path, {"D": broken.load("right", "disparity", frame) * 1.1})
    failed = _failed(validate_sequence(broken.root))
    assert "stereo_right" in failed and "stereo_left" not in failed


def test_right_image_shifted_by_two_pixels_fails_stereo_photometry(broken):
    import cv2

    for frame in range(broken.n_frames):
        rgb = broken.load("right", "rgb_png", frame)
        shifted = np.roll(rgb, 2, axis=1)  # sub-pixel misalignment is the cameras check's job
        cv2.imwrite(str(broken.layout.path("right", "rgb_png", frame)), cv2.cvtColor(shifted, cv2.COLOR_RGB2BGR))
    failed = _failed(validate_sequence(broken.root))
    assert any(r.metric.startswith("photometric error") for r in failed.get("stereo_left", []))


def test_right_camera_turned_by_half_a_pixel_fails_cameras(broken):
    cams = json.loads(broken.layout.cameras_path.read_text())
    fx = cams["K"][0][0]
    a = np.arctan(0.5 / fx)  # turning about the camera's y axis shifts the image by 0.5 px
    turn = np.array([[np.cos(a), 0, np.sin(a), 0], [0, 1, 0, 0], [-np.sin(a), 0, np.cos(a), 0], [0, 0, 0, 1]])
    for entry in cams["frames"]:
        c2w = np.array(entry["right"]["cam2world"]) @ turn
        entry["right"] = {"cam2world": c2w.tolist(), "world2cam": np.linalg.inv(c2w).tolist()}
    broken.layout.cameras_path.write_text(json.dumps(cams))
    results = validate_sequence(broken.root)
    failed = _failed(results)
    assert "cameras" in failed
    by_metric = {r.metric: r for r in results if r.check == "cameras"}
    assert not by_metric["max rotation difference left/right"].passed
    # The turn also changes every point's depth a little, which the sub-pixel shift estimates
    # (fits of a pure image shift, against the known planes and against the left depth) read
    # as part of the shift: how much of the 0.5 px they see depends on what the frame shows.
    shifts = [by_metric[m] for m in ("right view shift vs known planes px", "right view shift vs cameras px")
              if m in by_metric]
    assert any(not r.passed and r.value > 0.1 for r in shifts), shifts
    assert by_metric["left view shift vs known planes px"].passed  # the untouched view stays clean


def test_deleted_frame_fails_completeness(broken):
    broken.layout.path("left", "depth", 1).unlink()
    results = validate_sequence(broken.root)
    assert [r.check for r in results] == ["completeness"]
    assert not results[0].passed and "left/depth/000001.exr" in results[0].detail


def test_wrong_mask_and_unknown_id_fail_ids(broken):
    import cv2

    mask = broken.load("left", "mask", 0).astype(np.uint8) * 255
    mask[0, :5] = 255 - mask[0, :5]
    cv2.imwrite(str(broken.layout.path("left", "mask", 0)), mask)
    ids = broken.load("right", "instance", 2)
    ids[-1, -1] = 999
    cv2.imwrite(str(broken.layout.path("right", "instance", 2)), ids)
    failed = _failed(validate_sequence(broken.root))
    assert {r.metric for r in failed["ids"]} == {"mask pixels differing from union of actor ids",
                                                  "ids missing from the id table"}


def test_cli_prints_table_writes_json_and_sets_exit_code(cli_sequence, broken, tmp_path):
    ok = subprocess.run([sys.executable, "-m", "dr_render.cli", "validate", str(cli_sequence.root), "--json",
                         str(tmp_path / "ok.json")], capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "static_flow_fwd" in ok.stdout and "threshold" in ok.stdout
    assert json.loads((tmp_path / "ok.json").read_text())["passed"] is True
    broken.layout.path("right", "flow_fwd", 0).unlink()
    bad = subprocess.run([sys.executable, "-m", "dr_render.cli", "validate", str(broken.root.parent)],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 1 and "FAIL" in bad.stdout and "completeness" in bad.stdout
    report = json.loads((broken.root.parent / "validation.json").read_text())
    assert report["passed"] is False


def test_repair_re_renders_the_damaged_frames_and_the_sequence_passes_again(broken):
    """A truncated PNG (a rerun would see it) and a depth EXR that opens but has the wrong shape
    (only a full read sees it): validate --repair re-renders those two frames from the
    metadata, with the same ground truth, and the sequence passes."""
    depth_before = broken.load("left", "depth", 2)
    png = broken.layout.path("left", "rgb_png", 1)
    png.write_bytes(png.read_bytes()[:200])
    write_exr(broken.layout.path("left", "depth", 2), {"Z": np.zeros((4, 4), np.float32)})
    untouched = broken.layout.path("right", "depth", 0).stat().st_mtime_ns
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", "validate", str(broken.root), "--repair"],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"{broken.root}: re-rendered frames 1, 2" in result.stdout
    assert np.abs(Sequence(broken.root).load("left", "depth", 2) - depth_before).max() < 1e-4
    assert broken.layout.path("right", "depth", 0).stat().st_mtime_ns == untouched  # frame 0 was kept
    # A sequence whose metadata is damaged cannot be re-planned: said per sequence, and the next one is checked.
    other = broken.root.parent / "zz_damaged"
    shutil.copytree(broken.root, other)
    (other / "metadata.json").write_text('{"scene": "apartm')
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", "validate", str(broken.root.parent), "--repair"],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 1 and f"{other}: cannot repair" in result.stdout, result.stdout + result.stderr
    assert result.stdout.count("static_flow_fwd") >= 1  # the intact sequence was still checked in full


def test_half_pixel_principal_point_error_is_caught_by_known_planes(broken):
    """Both views shifted alike (a pixel-centre convention slip) is invisible to the stereo
    checks; the room's known planes expose it."""
    cams = json.loads(broken.layout.cameras_path.read_text())
    cams["K"][0][2] += 0.5
    broken.layout.cameras_path.write_text(json.dumps(cams))
    results = validate_sequence(broken.root)
    for view in ("left", "right"):
        shift = next(r for r in results if r.metric == f"{view} view shift vs known planes px")
        assert not shift.passed and 0.4 < shift.value < 0.6, shift


def test_broken_complete_ground_truth_fails_its_checks(broken):
    import cv2

    from dr_render.io.exr import write_exr

    for frame in range(broken.n_frames):
        occ = broken.load("left", "occlusion_stereo", frame)
        cv2.imwrite(str(broken.layout.path("left", "occlusion_stereo", frame)), (~occ).astype(np.uint8) * 255)
        normal = -broken.load("right", "normal", frame)
        write_exr(broken.layout.path("right", "normal", frame), {"x": normal[..., 0], "y": normal[..., 1], "z": normal[..., 2]})
        sem = broken.load("left", "semantic", frame)
        cv2.imwrite(str(broken.layout.path("left", "semantic", frame)), (sem + 1).astype(np.uint16))
        if frame < broken.n_frames - 1:
            sf = broken.load("left", "scene_flow_fwd", frame) * 1.5
            write_exr(broken.layout.path("left", "scene_flow_fwd", frame), {"x": sf[..., 0], "y": sf[..., 1], "z": sf[..., 2]})
    failed = _failed(validate_sequence(broken.root))
    assert {"occlusion_stereo", "normals", "semantic", "scene_flow_fwd"} <= set(failed)
    assert "scene_flow_bwd" not in failed and "occlusion_fwd" not in failed
