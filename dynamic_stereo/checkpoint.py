"""Loading the released checkpoints (and ours) strictly; saving ours atomically.

A released checkpoint is the bare state_dict or a dict holding it under ``"model"``
(training checkpoints also hold optimizer, scheduler and step). DDP's ``module.``
prefixes are removed. Loading is always ``strict=True``: a checkpoint of another
architecture fails with the keys that differ instead of half-loading."""

from __future__ import annotations

import os
from pathlib import Path

import torch

from dr_render.io.reading import reading

from .model import DynamicStereo, ModelConfig


class CheckpointError(RuntimeError):
    """A checkpoint that does not fit the released architecture."""


def model_state(checkpoint: dict) -> dict[str, torch.Tensor]:
    """The model's state_dict out of either checkpoint form."""
    state = checkpoint.get("model", checkpoint) if isinstance(checkpoint, dict) else None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise CheckpointError("not a DynamicStereo checkpoint: expected a state_dict, or a dict with one under 'model'")
    return {k.removeprefix("module."): v for k, v in state.items()}


def read_checkpoint(path: str | os.PathLike, device: str | torch.device = "cpu", weights_only: bool = True):
    """What ``torch.save`` wrote to ``path``; a missing, truncated or foreign file is one error
    naming it (through dr_render's reading layer), not a traceback from the unpickler.
    ``weights_only=False`` only for our own training checkpoints (they hold optimizer state)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    with reading(path, "PyTorch checkpoint", "pass a .pth written by torch.save (the released DynamicStereo "
                 "checkpoints or dynamic_stereo's training)", also=(RuntimeError,)):
        return torch.load(path, map_location=device, weights_only=weights_only)


def load_model(path: str | os.PathLike, device: str | torch.device = "cpu") -> DynamicStereo:
    """A DynamicStereo in eval mode with the weights of ``path`` loaded strictly."""
    checkpoint = read_checkpoint(path, device)
    config = ModelConfig(**checkpoint["config"]) if isinstance(checkpoint, dict) and "config" in checkpoint else ModelConfig()
    model = DynamicStereo(config)
    load_state(model, model_state(checkpoint))
    return model.to(device).eval()


def load_state(model: DynamicStereo, state: dict[str, torch.Tensor]) -> None:
    """``load_state_dict(strict=True)`` with an error that lists what differs, and a refusal of
    non-finite weights (a diverged training run's checkpoint would only output NaN)."""
    own = model.state_dict()
    missing, unexpected = sorted(set(own) - set(state)), sorted(set(state) - set(own))
    wrong = sorted(k for k in set(own) & set(state) if own[k].shape != state[k].shape)
    if missing or unexpected or wrong:
        def some(keys):
            return ", ".join(keys[:5]) + (f" and {len(keys) - 5} more" if len(keys) > 5 else "")
        parts = [f"{len(missing)} missing ({some(missing)})" if missing else "",
                 f"{len(unexpected)} unexpected ({some(unexpected)})" if unexpected else "",
                 f"{len(wrong)} of another shape ({some(wrong)})" if wrong else ""]
        raise CheckpointError("checkpoint does not fit DynamicStereo: " + "; ".join(p for p in parts if p))
    broken = sorted(k for k, v in state.items() if v.is_floating_point() and not torch.isfinite(v).all())
    if broken:
        raise CheckpointError(f"checkpoint holds NaN or infinite weights in {', '.join(broken[:5])}"
                              + (f" and {len(broken) - 5} more" if len(broken) > 5 else ""))
    model.load_state_dict(state, strict=True)


def save_checkpoint(path: str | os.PathLike, model: DynamicStereo, **extra) -> None:
    """``{"model": state_dict, "config": ..., **extra}``, written to a temporary file and renamed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"model": model.state_dict(), "config": model.config.to_dict(), **extra}, tmp)
    os.replace(tmp, path)
