"""PyTorch datasets of stereo video from dr-render output, the released Dynamic Replica
layout and SceneFlow (docs/DATASET.md). Needs the ``data`` extra (torch)."""

from .dataset import MixedStereoDataset, StereoVideoDataset, collate_as_list
from .readers import DataError, open_sequences
from .transforms import ColorJitter, Compose, Erase, RandomCrop, RightVerticalJitter, ScaleStretch, paper_augmentation

__all__ = [
    "StereoVideoDataset", "MixedStereoDataset", "collate_as_list", "open_sequences", "DataError", "Compose", "ColorJitter", "Erase",
    "ScaleStretch", "RandomCrop", "RightVerticalJitter", "paper_augmentation",
]
