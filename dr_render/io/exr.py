"""OpenEXR reading and writing (through the OpenEXR library), float32 unless asked otherwise."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import OpenEXR

from .storage import PRECISIONS


def read_exr_channels(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Every channel of every part, keyed by channel name (RGB(A) may come interleaved)."""
    out: dict[str, np.ndarray] = {}
    with OpenEXR.File(str(path), separate_channels=False) as exr:
        for part in exr.parts:
            for name, channel in part.channels.items():
                out[name] = np.array(channel.pixels)
    return out


def read_exr_header(path: str | os.PathLike) -> dict:
    with OpenEXR.File(str(path), header_only=True) as exr:
        return dict(exr.parts[0].header)


def write_exr(path: str | os.PathLike, channels: dict[str, np.ndarray], precision: str = "float32") -> None:
    """Write named (H, W) channels, or an (H, W, 3/4) array under 'RGB'/'RGBA', at one of
    ``storage.PRECISIONS`` (float32: lossless; float24: PXR24; half: float16)."""
    compression, pixel_type, *_ = PRECISIONS[precision]
    dtype = np.dtype(pixel_type)
    limit = np.finfo(dtype).max  # half floats overflow at 65504 (a sun disc seen through a window)
    data = {name: np.ascontiguousarray(np.clip(arr, -limit, limit), dtype=dtype) for name, arr in channels.items()}
    header = {"compression": getattr(OpenEXR, f"{compression}_COMPRESSION"), "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, data) as exr:
        exr.write(str(Path(path)))


def read_exr(path: str | os.PathLike) -> np.ndarray:
    """The image of a file written by ``write_exr``: (H, W) for one channel, else (H, W, C)
    with channels in their conventional order (R, G, B; u, v; x, y, z)."""
    channels = read_exr_channels(path)
    if len(channels) == 1:
        return next(iter(channels.values())).astype(np.float32)
    return np.stack([channels[k] for k in sorted(channels, key=_channel_order)], axis=-1).astype(np.float32)


def _channel_order(name: str) -> tuple[int, str]:
    order = {"R": 0, "G": 1, "B": 2, "A": 3, "u": 0, "v": 1, "x": 0, "y": 1, "z": 2}
    return order.get(name, 99), name
