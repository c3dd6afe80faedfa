"""DynamicStereo (Karaev et al., CVPR 2023): the released model, video inference,
training on dr-render and Dynamic Replica data, and the paper's metrics (docs/MODEL.md).
Needs the ``train`` extra (torch)."""

from .checkpoint import CheckpointError, load_model, save_checkpoint
from .inference import infer_video, plan_windows
from .model import DynamicStereo, ModelConfig

__all__ = ["DynamicStereo", "ModelConfig", "load_model", "save_checkpoint", "CheckpointError", "infer_video", "plan_windows"]
