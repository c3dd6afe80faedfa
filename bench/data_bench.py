"""Samples per second of the dataset API at 1280x720, T=5 (one process, this machine).

Usage: .venv/bin/python bench/data_bench.py [--frames 10] [--samples 8]

Writes a synthetic 1280x720 sequence in dr-render's layout (random images and ground truth
through the real writer: no rendering needed), exports it to the Dynamic Replica layout,
then times ``StereoVideoDataset`` on both, without and with flow, and with the paper's
augmentation (384x512 crops).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from dr_render.annotations import ViewFrame
from dr_render.srgb import linear_to_srgb8
from dr_render.cameras import VIEWS, Intrinsics, StereoCameraPath, look_at
from dr_render.data import StereoVideoDataset, paper_augmentation
from dr_render.export import export_dynamic_replica
from dr_render.io.layout import SequenceLayout
from dr_render.io.files import write_json
from dr_render.writer import cameras_record, write_view_frame

W, H = 1280, 720


def synthetic_sequence(root: Path, n_frames: int) -> None:
    layout = SequenceLayout(root)
    rng = np.random.default_rng(0)
    cams = np.stack([look_at(np.array([0.01 * k, 0, 1.25]), np.array([0.01 * k, 5, 1.2])) for k in range(n_frames + 2)])
    path = StereoCameraPath(Intrinsics.from_hfov(W, H, 70.0), 0.12, 30.0, cams)
    write_json(layout.cameras_path, cameras_record(path))
    write_json(layout.metadata_path, {"n_frames": n_frames, "width": W, "height": H, "fps": 30.0, "scene": "synthetic",
                                      "seed": 0, "instances": [{"id": 1, "name": "a", "category": "person",
                                                                "foreground": True}]})
    for frame in range(n_frames):
        for view in VIEWS:
            rgb = rng.uniform(0, 1, (H, W, 3)).astype(np.float32)
            depth = rng.uniform(1, 5, (H, W)).astype(np.float32)
            tracks = {"xy_px": np.zeros((256, 2), np.float32), "depth_m": np.ones(256, np.float32),
                      "xyz_world": np.zeros((256, 3), np.float32), "instance": np.ones(256, np.int32),
                      "visible": np.ones(256, bool)}
            data = ViewFrame(rgb, linear_to_srgb8(rgb), depth, 600 * 0.12 / depth,
                             rng.normal(0, 1, (H, W, 2)).astype(np.float32), rng.normal(0, 1, (H, W, 2)).astype(np.float32),
                             rng.integers(0, 3, (H, W)).astype(np.uint16), rng.random((H, W)) < 0.2, tracks)
            write_view_frame(layout, view, frame, n_frames, data)


def rate(dataset, n: int) -> float:
    dataset[0]  # warm caches
    start = time.perf_counter()
    for i in range(n):
        dataset[i % len(dataset)]
    return n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--samples", type=int, default=8)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ours = Path(tmp) / "ours"
        synthetic_sequence(ours, args.frames)
        export_dynamic_replica(ours, Path(tmp) / "released", "train")
        print(f"{'source':18s} {'flow':>5s} {'augment':>8s} {'samples/s':>10s}  (1280x720, T=5, one process)")
        for name, root in (("dr-render", ours), ("dynamic-replica", Path(tmp) / "released")):
            for flow, aug in ((False, None), (True, None), (False, paper_augmentation())):
                ds = StereoVideoDataset(root, sample_len=5, mode="eval", with_flow=flow, transform=aug)
                print(f"{name:18s} {str(flow):>5s} {str(aug is not None):>8s} {rate(ds, args.samples):10.2f}")


if __name__ == "__main__":
    main()
