"""The DynamicStereo network, module for module as released."""

from .dynamic_stereo import DynamicStereo, ModelConfig

__all__ = ["DynamicStereo", "ModelConfig"]
