"""Dataset API: readers of our output, the released Dynamic Replica layout and SceneFlow;
the exporter; augmentations; DataLoader."""

import gzip
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from dr_render.cameras import Intrinsics, invert_rigid, look_at, opencv_to_pytorch3d
from dr_render.data import (DataError, MixedStereoDataset, StereoVideoDataset, collate_as_list, open_sequences,
                            paper_augmentation)
from dr_render.data.dataset import sample_windows
from dr_render.data.readers import DrRenderReader
from dr_render.data.transforms import RandomCrop, RightVerticalJitter, scale_sample
from dr_render.export import export_dynamic_replica, float16_png
from dr_render.geometry import warp


@pytest.fixture(scope="module")
def exported(cli_sequence, tmp_path_factory):
    dst = tmp_path_factory.mktemp("dr_export")
    ann = export_dynamic_replica(cli_sequence.root, dst, "valid")
    return dst, ann


@pytest.mark.render
def test_export_reads_back_within_float16_precision(cli_sequence, exported):
    dst, ann = exported
    assert ann == dst / "valid" / "frame_annotations_valid.jgz"
    with gzip.open(ann, "rt") as fh:
        records = json.load(fh)
    name = cli_sequence.root.name
    n = cli_sequence.n_frames
    assert [(r["camera_name"], r["frame_number"]) for r in records] == \
        [("left", f) for f in range(n)] + [("right", f) for f in range(n)]
    first = records[0]
    assert first["image"]["path"] == f"{name}_source_left/images/{name}_source_left-0000.png"
    assert first["depth"]["path"] == f"{name}_source_left/depths/{name}_source_left_0000.geometric.png"
    assert first["viewpoint"]["intrinsics_format"] == "ndc_isotropic"
    assert records[n - 1]["flow_forward"]["path"] is None and records[0]["flow_backward"]["path"] is None
    tracks = torch.load(dst / "valid" / first["trajectories"]["path"])
    assert set(tracks) == {"traj_2d", "verts_inds_vis", "traj_3d_world", "instances", "img"}
    assert records[n]["trajectories"]["path"] is None  # tracks of the left view only, as released

    (reader,) = open_sequences(dst)
    ours = DrRenderReader(cli_sequence.root)
    for frame in range(n):
        a, b = ours.frame(frame, with_flow=True), reader.frame(frame, with_flow=True)
        assert np.array_equal(a["img"], b["img"]) and np.array_equal(a["mask"], b["mask"])
        assert np.allclose(a["K"], b["K"]) and np.allclose(a["cam2world"], b["cam2world"], atol=1e-9)
        assert np.allclose(a["disp"], b["disp"], rtol=2e-3)  # float16 depth: 11-bit mantissa
        depth16 = float16_png(cli_sequence.load("left", "depth", frame)).view(np.float16).astype(np.float32)
        assert np.allclose(depth16, cli_sequence.load("left", "depth", frame), rtol=1e-3)
        for kind in ("flow_fwd", "flow_bwd"):
            assert np.array_equal(a[f"{kind}_valid"], b[f"{kind}_valid"])
            assert np.allclose(a[kind], b[kind], atol=1e-3 + 1e-3 * np.abs(a[kind]).max())


def _write_released_fixture(root: Path) -> dict:
    """Two frames of a released-layout sequence written by hand: a wall at 2 m, baseline 10 cm."""
    split = root / "test"
    width, height, name = 32, 24, "e0ff8f-3_obj"
    intr = Intrinsics.from_hfov(width, height, 60.0)
    records = {"left": [], "right": []}
    for view, offset in (("left", 0.0), ("right", 0.1)):
        folder = f"{name}_source_{view}"
        for frame in range(2):
            cam = look_at(np.array([0.05 * frame, 0.0, 1.25]), np.array([0.05 * frame, 5.0, 1.25]))
            shift = np.eye(4)
            shift[0, 3] = offset
            world2cam = invert_rigid(cam @ shift)
            paths = {k: f"{folder}/{sub}/{folder}{sep}{frame:04d}{ext}" for k, sub, sep, ext in (
                ("image", "images", "-", ".png"), ("depth", "depths", "_", ".geometric.png"), ("mask", "masks", "_", ".png"))}
            for key, image in (("image", np.full((height, width, 3), 40 * (frame + 1), np.uint8)),
                               ("depth", np.full((height, width), 2.0, np.float16).view(np.uint16)),
                               ("mask", np.zeros((height, width), np.uint8))):
                (split / paths[key]).parent.mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(split / paths[key]), image)
            records[view].append({
                "sequence_name": name, "frame_number": frame, "frame_timestamp": frame / 30, "camera_name": view,
                "image": {"path": paths["image"], "size": [height, width]},
                "depth": {"path": paths["depth"], "scale_adjustment": 1.0, "mask_path": None},
                "mask": {"path": paths["mask"], "mass": 0.0},
                "viewpoint": opencv_to_pytorch3d(world2cam, intr.K, width, height), "meta": None,
                "flow_forward": {"path": None}, "flow_forward_mask": {"path": None},
                "flow_backward": {"path": None}, "flow_backward_mask": {"path": None}, "trajectories": {"path": None},
            })
    with gzip.open(split / "frame_annotations_test.jgz", "wt") as fh:
        json.dump(records["left"] + records["right"], fh)
    return {"fx": intr.fx, "name": name}


def test_reader_of_a_hand_written_released_fixture(tmp_path):
    facts = _write_released_fixture(tmp_path / "dynamic_replica_data")
    (seq,) = open_sequences(tmp_path / "dynamic_replica_data")
    assert seq.name == facts["name"] and seq.n_frames == 2
    frame = seq.frame(1, with_flow=True)
    assert frame["img"].shape == (2, 24, 32, 3) and frame["img"][0, 0, 0, 0] == 80
    assert np.allclose(frame["disp"], facts["fx"] * 0.1 / 2.0, rtol=1e-6)
    assert frame["disp_valid"].all() and not frame["flow_fwd_valid"].any()
    assert np.allclose(frame["cam2world"][1, :3, 3] - frame["cam2world"][0, :3, 3], [0.1, 0, 0])


def _write_pfm(path: Path, array: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    color = array.ndim == 3
    with open(path, "wb") as fh:
        fh.write(b"PF\n" if color else b"Pf\n")
        fh.write(f"{array.shape[1]} {array.shape[0]}\n".encode())
        fh.write(b"-1\n")  # little endian
        fh.write(np.flipud(array).astype("<f4").tobytes())  # rows bottom to top


def test_scene_flow_layout_reader(tmp_path):
    root = tmp_path / "FlyingThings3D"
    disp = np.tile(np.linspace(10, 20, 24, dtype=np.float32)[:, None], (1, 32))  # grows downwards
    for frame in range(3):
        for view in ("left", "right"):
            img_path = root / "frames_cleanpass" / "TRAIN" / "A" / "0000" / view / f"{6 + frame:04d}.png"
            img_path.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(img_path), np.full((24, 32, 3), frame * 10, np.uint8))
            _write_pfm(root / "disparity" / "TRAIN" / "A" / "0000" / view / f"{6 + frame:04d}.pfm", disp)
            for direction, u in (("into_future", 1.5), ("into_past", -1.5)):
                flow = np.zeros((24, 32, 3), np.float32)
                flow[..., 0] = u
                _write_pfm(root / "optical_flow" / "TRAIN" / "A" / "0000" / direction / view / f"{6 + frame:04d}.pfm", flow)
    (seq,) = open_sequences(tmp_path)
    assert seq.n_frames == 3 and seq.has_flow and seq.name == "FlyingThings3D/TRAIN/A/0000"
    frame = seq.frame(2, with_flow=True)
    assert np.allclose(frame["disp"][0], disp) and frame["disp"][0, 0, 0] < frame["disp"][0, -1, 0]
    assert np.allclose(frame["flow_fwd"][..., 0], 1.5) and np.allclose(frame["flow_bwd"][..., 0], -1.5)
    ds = StereoVideoDataset(tmp_path, sample_len=2, mode="eval")
    assert [s["frames"].tolist() for s in ds] == [[0, 1], [2]]


def test_missing_and_corrupt_files_name_the_file_and_sequence(tmp_path):
    facts = _write_released_fixture(tmp_path)
    (seq,) = open_sequences(tmp_path)
    image = next((tmp_path / "test").rglob("*_source_right-0001.png"))
    image.write_bytes(b"\x89PNG truncated")
    with pytest.raises(DataError, match=f"sequence {facts['name']}: corrupt or unreadable file .*right-0001.png"):
        seq.frame(1)
    image.unlink()
    with pytest.raises(DataError, match="missing file .*right-0001.png"):
        StereoVideoDataset(tmp_path, sample_len=2, mode="eval")[0]
    with pytest.raises(DataError, match="holds no dr-render, Dynamic Replica or SceneFlow"):
        open_sequences(tmp_path / "test" / f"{facts['name']}_source_left" / "masks")


def _textured_pair(disparity: float, h: int = 48, w: int = 96):
    rng = np.random.default_rng(0)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (h, w + 40, 3)).astype(np.float32), (0, 0), 2.0)
    shift = np.float32([[1, 0, disparity], [0, 1, 0]])
    left = base[:, 20:20 + w]
    right = cv2.warpAffine(base, shift, (w + 40, h), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)[:, 20:20 + w]  # right(x) = base(x + d)
    # left(x) = base(x) = right(x - d): the documented convention.
    sample = {"img": np.stack([left, right])[None], "disp": np.full((1, 2, h, w), disparity, np.float32),
              "disp_valid": np.ones((1, 2, h, w), bool), "mask": np.zeros((1, 2, h, w), bool)}
    return sample


def _warp_error(sample, scale=1.0):
    left, right = sample["img"][0, 0], sample["img"][0, 1]
    flow = np.stack([-sample["disp"][0, 0] * scale, np.zeros_like(sample["disp"][0, 0])], axis=-1)
    diff = np.abs(warp(right, flow) - left)[:, 15:-15]
    return np.nanmean(diff)


def test_augmentations_keep_disparity_consistent_with_the_images():
    sample = _textured_pair(disparity=6.0)
    assert _warp_error(sample) < 2.0
    scaled = scale_sample(sample, 1.5, 0.8)
    assert scaled["img"].shape[2:4] == (38, 144)
    assert np.allclose(scaled["disp"], 9.0)  # disparity scales with x
    assert _warp_error(scaled) < 2.0 and _warp_error(scaled, scale=1 / 1.5) > 3 * _warp_error(scaled)
    rng = np.random.default_rng(1)
    cropped = RandomCrop((32, 64))(scaled, rng)
    assert cropped["img"].shape[2:4] == (32, 64) and cropped["disp"].shape[2:] == (32, 64)
    assert _warp_error(cropped) < 2.5
    jittered = RightVerticalJitter(max_px=2.0, p=1.0)(sample, rng)
    assert np.array_equal(jittered["disp"], sample["disp"]) and not np.array_equal(jittered["img"], sample["img"])
    augmented = paper_augmentation((32, 64))(sample, np.random.default_rng(5))
    assert augmented["img"].shape[2:4] == (32, 64) and augmented["img"].min() >= 0 and augmented["img"].max() <= 255


def test_sample_windows():
    for n in range(1, 46):
        for size in (1, 5, 20, None):
            chunks = sample_windows(n, size, "eval", 0, "s")
            assert [f for c in chunks for f in c] == list(range(n))  # every frame exactly once
    train = sample_windows(300, 5, "train", 3, "seq")
    assert all(w[0] % 3 == 0 and w[-1] < 300 and len(w) == 5 for w in train)
    steps = {w[1] - w[0] for w in train}
    assert steps == {1, 2, 3, 4, 5}
    assert train == sample_windows(300, 5, "train", 3, "seq")


@pytest.mark.render
def test_point_tracks_through_the_dataset_from_both_layouts(cli_sequence, exported):
    ours = StereoVideoDataset(cli_sequence.root, sample_len=3, mode="eval", with_tracks=True)[0]
    released = StereoVideoDataset(exported[0], sample_len=3, mode="eval", with_tracks=True)[0]
    n = ours["traj_2d"].shape[1]
    assert n > 0 and ours["traj_2d"].shape == (3, n, 2) and ours["traj_3d_world"].shape == (3, n, 3)
    for key in ("traj_2d", "traj_3d_world", "traj_visible", "traj_instance"):
        assert torch.equal(ours[key], released[key]), key
    raw = cli_sequence.load("left", "tracks", 2)
    assert np.array_equal(ours["traj_visible"][2].numpy(), raw["visible"])


@pytest.mark.render
def test_tracks_requested_from_an_export_without_them_fail_clearly(cli_sequence, tmp_path):
    export_dynamic_replica(cli_sequence.root, tmp_path, "train", with_tracks=False)
    with pytest.raises(DataError, match="point tracks requested but this sequence has none"):
        StereoVideoDataset(tmp_path, sample_len=2, mode="eval", with_tracks=True)[0]


@pytest.mark.render
def test_dataloader_with_workers_and_mixing(cli_sequence, exported):
    ours = StereoVideoDataset(cli_sequence.root, sample_len=2, mode="eval", with_flow=True,
                              transform=paper_augmentation((48, 64)))
    released = StereoVideoDataset(exported[0], sample_len=2, mode="eval")
    mixed = MixedStereoDataset([ours, released], [3.0, 1.0], length=8)
    # Workers are spawned: forking a process that imported bpy (this test session) deadlocks.
    loader = torch.utils.data.DataLoader(mixed, batch_size=2, num_workers=2, multiprocessing_context="spawn",
                                         collate_fn=collate_as_list)
    items = [item for batch in loader for item in batch]
    assert len(items) == 8
    shapes = {tuple(i["img"].shape) for i in items}
    assert (2, 2, 3, 48, 64) in shapes
    assert all(i["disp"].shape[:3] == (i["img"].shape[0], 2, 1) for i in items)
    picks = [np.random.default_rng([0, k]).choice(2, p=[0.75, 0.25]) for k in range(400)]
    assert 0.68 < np.mean(np.array(picks) == 0) < 0.82
