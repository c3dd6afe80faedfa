"""The CLI end to end, resuming, and refusing to mix sequences: real renders, tiny settings."""

import json
import subprocess
import sys

import numpy as np
import pytest
from helpers import CLI_TINY, TINY, array_files

from dr_render.backends.blender.renderer import GPU_BACKENDS
from dr_render.io.layout import FILE_KINDS, SequenceLayout
from dr_render.io.storage import relative_error
from dr_render.pipeline import OutputConflict, plan_sequence, render_sequence
from dr_render.io.sequence import Sequence
from dr_render.settings import PRESETS
from dr_render.spec import ANIMAL_CATEGORIES

pytestmark = pytest.mark.render

H, W = 72, 96
SHAPES = {
    "rgb_png": ((H, W, 3), np.uint8), "rgb_exr": ((H, W, 3), np.float32), "depth": ((H, W), np.float32),
    "disparity": ((H, W), np.float32), "flow_fwd": ((H, W, 2), np.float32), "flow_bwd": ((H, W, 2), np.float32),
    "instance": ((H, W), np.uint16), "mask": ((H, W), np.bool_), "semantic": ((H, W), np.uint16),
    "normal": ((H, W, 3), np.float32), "scene_flow_fwd": ((H, W, 3), np.float32),
    "scene_flow_bwd": ((H, W, 3), np.float32), "disparity_change_fwd": ((H, W), np.float32),
    "disparity_change_bwd": ((H, W), np.float32), "occlusion_stereo": ((H, W), np.bool_),
    "occlusion_fwd": ((H, W), np.bool_), "occlusion_bwd": ((H, W), np.bool_), "rgb_camera": ((H, W, 3), np.uint8),
}


def test_cli_writes_every_documented_file(cli_sequence):
    seq = cli_sequence
    meta = seq.metadata
    assert meta["scene"] == "apartment_0" and meta["seed"] == 5 and meta["n_frames"] == 3
    assert meta["status"]["complete"] is True
    assert 0.04 <= meta["baseline_m"] <= 0.30
    assert meta["sampled"]["n_actors"] >= 1
    assert meta["assets"] and all(a["licence"] for a in meta["assets"])
    assert meta["software"]["bpy"] == "5.0.1"
    assert meta["software"]["opencv-contrib-python-headless"].startswith("4.")  # the OpenCV installed, by its name
    assert meta["status"]["device_last_run"] in ("CPU", *GPU_BACKENDS)  # --device auto
    table = {row["id"]: row for row in meta["instances"]}
    actor_ids = {i for i, row in table.items() if row["foreground"]}
    assert actor_ids and all(table[i]["category"] in ("person", *ANIMAL_CATEGORIES) for i in actor_ids)
    for frame in range(3):
        for view in ("left", "right"):
            kinds = seq.layout.kinds_for_frame(frame, 3)  # camera effects: on by default, so rgb_camera too
            for kind in FILE_KINDS:
                path = seq.layout.path(view, kind, frame)
                assert path.is_file() == (kind in kinds), path
            for kind in kinds:
                if kind == "tracks":  # a dict of arrays: see test_point_tracks_follow_the_flow
                    continue
                array = seq.load(view, kind, frame)
                shape, dtype = SHAPES[kind]
                assert array.shape == shape and array.dtype == dtype, (kind, array.shape, array.dtype)
                if array.dtype.kind == "f":
                    assert np.isfinite(array).all(), kind
            depth = seq.load(view, "depth", frame)
            ids = seq.load(view, "instance", frame)
            # Only the sky through a window has no surface: depth 0 exactly where the id is 0.
            assert np.array_equal(depth > 0, ids > 0), "depth and ids disagree on where a surface is"
            disparity = seq.load(view, "disparity", frame)
            rounding = 2 * relative_error(seq.precision)  # both files rounded to the stored precision
            assert np.allclose(disparity[depth > 0], seq.K[0, 0] * seq.baseline_m / depth[depth > 0],
                               rtol=1e-6 + rounding, atol=0)
            assert (disparity[depth == 0] == 0).all()
            assert set(np.unique(ids)) <= set(table) | {0}  # 0: the sky through a window
            assert np.array_equal(seq.load(view, "mask", frame), np.isin(ids, sorted(actor_ids)))
    assert any(seq.load(v, "mask", f).any() for v in ("left", "right") for f in range(3)), "the actor is never seen"
    cams = seq.cameras
    assert len(cams["frames"]) == 3
    for entry in cams["frames"]:
        left, right = np.array(entry["left"]["cam2world"]), np.array(entry["right"]["cam2world"])
        assert np.allclose(left[:3, :3], right[:3, :3])
        assert np.allclose(np.linalg.inv(left)[:3, 3] - np.linalg.inv(right)[:3, 3], [seq.baseline_m, 0, 0])
        assert np.allclose(np.array(entry["left"]["world2cam"]) @ left, np.eye(4))


def test_actor_pixels_move(cli_sequence):
    """Actor flow differs from what the camera motion alone would give the static scene."""
    from dr_render.geometry import reprojection_flow

    seq = cli_sequence
    moving = []
    for view in ("left", "right"):
        mask = seq.load(view, "mask", 1)
        if mask.sum() < 10:
            continue
        depth = seq.load(view, "depth", 1)
        static, _ = reprojection_flow(depth, seq.K, seq.cam2world(view, 1), seq.world2cam(view, 2))
        moving.append(np.linalg.norm(seq.load(view, "flow_fwd", 1) - static, axis=-1)[mask].mean())
    assert moving and max(moving) > 0.05


def test_persistent_data_on_and_off_give_the_same_sequence(cli_sequence, tmp_path):
    """Cycles keeping its scene between calls (the default) changes nothing that is written:
    the deforming cast, the moving cameras and every ground-truth file agree exactly; the
    images agree to float rounding (a scrambled film would differ by whole units)."""
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", *CLI_TINY, "--no-persistent-data",
                             "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    rebuilt = Sequence(tmp_path)
    assert rebuilt.metadata["identity"] == cli_sequence.metadata["identity"]
    assert cli_sequence.metadata["settings"]["persistent_data"] and not rebuilt.metadata["settings"]["persistent_data"]
    for frame, view, kind in array_files(3):
        ours, theirs = cli_sequence.load(view, kind, frame), rebuilt.load(view, kind, frame)
        if kind in ("rgb_exr", "rgb_png"):
            tolerance = 1e-3 if kind == "rgb_exr" else 1
            assert np.abs(ours.astype(float) - theirs).max() <= tolerance, (view, kind, frame)
        else:
            assert np.array_equal(ours, theirs), (view, kind, frame)


def _sampling(preset: str) -> dict:
    """What a preset sets beyond the size and length the fixture overrides."""
    return {k: v for k, v in PRESETS[preset].to_dict().items() if k not in ("width", "height", "n_frames")}


@pytest.mark.parametrize("preset", [p for p in sorted(PRESETS) if _sampling(p) != _sampling("preview")])
def test_ground_truth_is_the_same_at_every_preset(preset, cli_sequence, tmp_path):
    """The presets differ in how the image is sampled (samples, bounces, caustics, clamping,
    denoiser, guiding), never in what the ground truth is: it comes from the single-sample
    layer's first hit. Same size and frames as the fixture, the preset's own samples and levers,
    so every truth file must agree."""
    at = CLI_TINY.index("--samples")
    own_samples = CLI_TINY[:at] + CLI_TINY[at + 2:]
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", *own_samples, "--preset", preset,
                             "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    other = Sequence(tmp_path)
    assert other.metadata["settings"] != cli_sequence.metadata["settings"]
    for frame, view, kind in array_files(3):
        if kind not in ("rgb_exr", "rgb_png"):
            assert np.array_equal(cli_sequence.load(view, kind, frame), other.load(view, kind, frame)), (view, kind, frame)


def test_rerun_renders_only_missing_frames(tmp_path):
    plan = plan_sequence("room_0", 5, TINY, n_actors=1)
    first = render_sequence(plan, TINY, tmp_path, progress=False)
    assert first.frames_rendered == 3
    layout = SequenceLayout(tmp_path)
    original = Sequence(tmp_path).load("right", "flow_fwd", 1)
    layout.path("right", "flow_fwd", 1).unlink()  # as if killed mid-frame
    tmp_left_behind = layout.path("left", "depth", 1).with_name(".000001.tmp.exr")
    tmp_left_behind.write_bytes(b"truncated")
    again = render_sequence(plan, TINY, tmp_path, progress=False)
    assert (again.frames_rendered, again.frames_skipped) == (1, 2)
    assert np.array_equal(Sequence(tmp_path).load("right", "flow_fwd", 1), original)
    assert not tmp_left_behind.exists()
    assert render_sequence(plan, TINY, tmp_path, progress=False).frames_rendered == 0


def test_output_folder_of_another_sequence_is_refused(tmp_path):
    render_sequence(plan_sequence("room_0", 5, TINY, n_actors=0), TINY, tmp_path, progress=False)
    with pytest.raises(OutputConflict, match="another sequence"):
        render_sequence(plan_sequence("room_0", 6, TINY, n_actors=0), TINY, tmp_path, progress=False)
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["seed"] == 5


@pytest.mark.parametrize("args, message", [
    (["--scene", "nowhere", "--seed", "1"], "unknown scene 'nowhere'; known scenes: apartment_0"),
    (["--scene", "room_0", "--seed", "1", "--resolution", "64by48"], "bad resolution '64by48'"),
    (["--scene", "room_0", "--seed", "1", "--resolution", "8x8"], "outside 16..8192"),
    (["--scene", "room_0", "--seed", "1", "--frames", "0"], "--frames must be at least 1"),
])
def test_bad_input_gets_a_one_line_error(args, message, tmp_path):
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", *args, "--out", str(tmp_path / "x")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_device_gpu_renders_on_a_gpu_or_refuses_clearly(tmp_path):
    """Where Cycles finds a GPU, --device gpu renders on it and says which; elsewhere (CI) it
    stops with one line that names the fix."""
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", "--scene", "room_0", "--seed", "1", "--frames", "1",
                             "--resolution", "64x48", "--samples", "1", "--actors", "0", "--quiet", "--device", "gpu",
                             "--out", str(tmp_path / "seq")], capture_output=True, text=True, timeout=300)
    if result.returncode == 0:
        assert Sequence(tmp_path / "seq").metadata["status"]["device_last_run"] in GPU_BACKENDS
    else:
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 2 and len(lines) == 1, result.stderr
        assert "found no CUDA, OptiX" in lines[0] and "--device cpu" in lines[0]


def test_scenes_command_lists_all_named_scenes():
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", "scenes"], capture_output=True, text=True, timeout=60)
    names = [line.split()[0] for line in result.stdout.splitlines()]
    assert result.returncode == 0 and len(names) == 18 and "apartment_0" in names and "office_4" in names


def test_topdown_plot_beside_the_sequence_and_from_inspect(cli_sequence, tmp_path):
    import cv2

    beside = cv2.imread(str(cli_sequence.root / "topdown.png"))
    assert beside is not None and beside.shape[0] > 100 and beside.shape[1] > 100
    again = tmp_path / "again.png"
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", "inspect", str(cli_sequence.root), "--out", str(again)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert np.array_equal(cv2.imread(str(again)), beside), "re-planning from the metadata must give the same plan"
    planned = tmp_path / "plan.png"
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", "inspect", "--scene", "office_1", "--seed", "2",
                             "--trajectory", "orbit", "--frames", "60", "--out", str(planned)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    image = cv2.imread(str(planned))
    assert image is not None
    # The camera path is drawn in black, actor paths in colour.
    assert (image.sum(axis=2) == 0).sum() > 50
    assert ((image[..., 0] > 150) & (image[..., 1] < 150) & (image[..., 2] < 100)).sum() > 0 or \
        ((image[..., 1] > 150) & (image[..., 0] < 100)).sum() > 0


def test_point_tracks_follow_the_flow(cli_sequence):
    """Tracked surface points move between frames as the rendered flow says (an independent
    path: skinned vertices projected with the cameras, against Cycles' vector pass)."""
    import cv2

    seq = cli_sequence
    checked = 0
    for view in ("left", "right"):
        t0, t1 = seq.load(view, "tracks", 0), seq.load(view, "tracks", 1)
        assert len(t0["visible"]) == len(t1["visible"]) > 0
        assert np.array_equal(t0["instance"], t1["instance"])
        ids = seq.load(view, "instance", 0)
        both = t0["visible"] & t1["visible"]
        if both.sum() < 5:
            continue
        xy = t0["xy_px"][both]
        shown = ids[np.clip(np.rint(xy[:, 1]).astype(int), 0, ids.shape[0] - 1),
                    np.clip(np.rint(xy[:, 0]).astype(int), 0, ids.shape[1] - 1)]
        assert np.mean(shown == t0["instance"][both]) > 0.6  # limbs are 2-3 px wide at 96x72
        flow = seq.load(view, "flow_fwd", 0)
        sampled = np.stack([cv2.remap(flow[..., c], xy[:, 0:1].astype(np.float32), xy[:, 1:2].astype(np.float32),
                                      cv2.INTER_LINEAR)[:, 0] for c in range(2)], axis=1)
        moved = t1["xy_px"][both] - xy
        assert np.median(np.linalg.norm(moved - sampled, axis=1)) < 0.15
        checked += 1
    assert checked


def test_killed_render_resumes_to_the_same_files_from_a_checkout_elsewhere(tmp_path):
    """SIGKILL the CLI after its first frame, rerun it from a copy of the checkout at another path
    (as a cluster node with its own install resumes a half-done sequence): only the missing frames
    are rendered and every file equals an uninterrupted run's."""
    import os
    import shutil
    import signal
    import time

    from dr_render.paths import REPO_ROOT

    args = ["--scene", "room_2", "--seed", "4", "--frames", "4", "--resolution", "64x48", "--samples", "4",
            "--threads", "2", "--quiet"]
    run = [sys.executable, "-m", "dr_render.cli", *args]
    reference, resumed = tmp_path / "reference", tmp_path / "resumed"
    subprocess.run(run + ["--out", str(reference)], check=True, capture_output=True, timeout=300)
    proc = subprocess.Popen(run + ["--out", str(resumed)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    layout = SequenceLayout(resumed)
    deadline = time.time() + 120
    while not (resumed / "metadata.json").exists() or not layout.frame_complete(0, 4, derived=False):
        assert time.time() < deadline and proc.poll() is None, "the render ended before it could be killed"
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = sum(layout.frame_complete(f, 4, derived=False) for f in range(4))
    assert done_before < 4, "killed too late to test resuming"
    elsewhere = tmp_path / "another" / "checkout"
    shutil.copytree(REPO_ROOT, elsewhere, ignore=shutil.ignore_patterns(".git", ".venv", "__pycache__", "tests", "docs",
                                                                       "bench", "out"))
    env = {**os.environ, "PYTHONPATH": str(elsewhere)}
    where = subprocess.run([sys.executable, "-c", "import dr_render; print(dr_render.__file__)"], cwd=elsewhere,
                           env=env, capture_output=True, text=True, check=True).stdout
    assert where.startswith(str(elsewhere)), where  # the copy's code renders, not this checkout's
    out = subprocess.run(run + ["--out", str(resumed)], cwd=elsewhere, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert f"{4 - done_before} rendered, {done_before} already done" in out.stdout
    ref, res = Sequence(reference), Sequence(resumed)
    for frame, view, kind in array_files(4):
        assert np.array_equal(ref.load(view, kind, frame), res.load(view, kind, frame)), (frame, view, kind)
    assert not list(resumed.glob("*/*/.*.tmp.*")), "no temporary files left behind"
