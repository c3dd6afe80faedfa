"""PyTorch datasets of stereo video samples (docs/DATASET.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from ..seeding import rng_for
from .readers import SequenceReader, open_sequences

SPLIT_MODES = ("train", "eval")


def sample_windows(n_frames: int, sample_len: int | None, mode: str, seed: int, name: str,
                   start_every: int = 3, steps=(1, 2, 3, 4, 5)) -> list[list[int]]:
    """Frame indices of each sample of one sequence.

    ``train``: a sample starts every ``start_every`` frames with a frame step drawn from
    ``steps`` (the paper: every 3 frames, step 1-5), kept when it fits in the sequence.
    ``eval``: consecutive chunks of ``sample_len`` frames covering every frame exactly once
    (the last chunk may be shorter); ``sample_len=None`` gives the whole sequence."""
    if mode not in SPLIT_MODES:
        raise ValueError(f"mode must be one of {SPLIT_MODES}, got {mode!r}")
    if mode == "eval":
        size = sample_len or n_frames
        return [list(range(s, min(s + size, n_frames))) for s in range(0, n_frames, size)]
    if not sample_len:
        raise ValueError("training samples need a sample_len")
    rng = rng_for(seed, f"dataset/{name}")
    out = []
    for start in range(0, n_frames, start_every):
        step = 1 if sample_len == 1 else int(rng.choice(steps))
        if start + step * (sample_len - 1) < n_frames:
            out.append(list(range(start, start + step * sample_len, step)))
    return out


def to_tensors(sample: dict) -> dict:
    """Numpy sample with (T, 2, H, W[, C]) arrays -> torch with channels first: img (T, 2, 3, H, W),
    disp (T, 2, 1, H, W), flows (T, 2, 2, H, W)."""
    out = {}
    for key, value in sample.items():
        if not isinstance(value, np.ndarray):
            out[key] = value
        elif key in ("img", "flow_fwd", "flow_bwd"):
            out[key] = torch.from_numpy(np.ascontiguousarray(np.moveaxis(value, -1, 2), dtype=np.float32))
        elif key in ("disp", "disp_valid", "mask", "flow_fwd_valid", "flow_bwd_valid"):
            out[key] = torch.from_numpy(np.ascontiguousarray(value[:, :, None]))
        else:
            out[key] = torch.from_numpy(np.ascontiguousarray(value))
    return out


class StereoVideoDataset(Dataset):
    """Samples of ``sample_len`` frames of both views from every sequence under ``roots``
    (dr-render output, released Dynamic Replica splits, SceneFlow trees: found by what is on
    disk). Each item: ``img`` (T, 2, 3, H, W) float32 in 0..255, ``disp`` (T, 2, 1, H, W)
    positive disparity in pixels with ``disp_valid``, ``mask`` (T, 2, 1, H, W), ``K`` (T, 2, 3, 3),
    ``cam2world`` (T, 2, 4, 4) OpenCV, optionally ``flow_fwd``/``flow_bwd`` (T, 2, 2, H, W)
    with validity and the left view's point tracks ``traj_2d`` (T, N, 2), ``traj_3d_world``
    (T, N, 3), ``traj_visible`` and ``traj_instance`` (T, N), and ``sequence``, ``frames``.
    Transforms see images and dense ground truth only; combine tracks with geometric
    augmentations yourself. ``images="camera"`` reads dr-render sequences' phone-camera images
    (``rgb_camera``: noise, auto exposure, white balance; docs/FORMAT.md) instead of the clean ones."""

    def __init__(self, roots: str | Path | list, sample_len: int | None = 5, mode: str = "train",
                 with_flow: bool = False, with_tracks: bool = False, transform=None, seed: int = 0,
                 start_every: int = 3, images: str = "clean"):
        roots = roots if isinstance(roots, (list, tuple)) else [roots]
        self.sequences: list[SequenceReader] = [r for root in roots for r in open_sequences(root, images)]
        self.with_flow, self.with_tracks, self.transform, self.seed = with_flow, with_tracks, transform, seed
        self.index = [(i, frames) for i, seq in enumerate(self.sequences)
                      for frames in sample_windows(seq.n_frames, sample_len, mode, seed, seq.name, start_every)]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, item: int) -> dict:
        seq_idx, frames = self.index[item]
        seq = self.sequences[seq_idx]
        per_frame = [seq.frame(f, with_flow=self.with_flow, with_tracks=self.with_tracks) for f in frames]
        sample = {key: np.stack([fr[key] for fr in per_frame]) for key in per_frame[0]}
        sample["img"] = sample["img"].astype(np.float32)
        if self.transform is not None:
            sample = self.transform(sample, np.random.default_rng([self.seed, item, torch.initial_seed() % 2**32]))
        out = to_tensors(sample)
        out["sequence"], out["frames"] = seq.name, torch.tensor(frames)
        return out


class MixedStereoDataset(Dataset):
    """Datasets mixed by ratio (the paper trains on SceneFlow and Dynamic Replica): item i
    comes from dataset k with probability ratio_k, drawn deterministically from i."""

    def __init__(self, datasets: list[Dataset], ratios: list[float], length: int, seed: int = 0):
        if len(datasets) != len(ratios) or not datasets or any(r < 0 for r in ratios) or sum(ratios) <= 0:
            raise ValueError("give one non-negative ratio per dataset, not all zero")
        if any(len(d) == 0 for d, r in zip(datasets, ratios) if r > 0):
            raise ValueError("a dataset with a non-zero ratio is empty")
        self.datasets, self.length, self.seed = datasets, length, seed
        self.p = np.asarray(ratios, float) / sum(ratios)

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, item: int) -> dict:
        rng = np.random.default_rng([self.seed, item])
        k = int(rng.choice(len(self.datasets), p=self.p))
        return self.datasets[k][int(rng.integers(len(self.datasets[k])))]


def collate_as_list(items: list[dict]) -> list[dict]:
    """A DataLoader ``collate_fn`` for samples of different sizes (e.g. mixed sources without
    a common crop): the batch stays a list. Same-sized samples can use the default collate."""
    return list(items)
