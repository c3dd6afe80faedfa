"""Decoders for Cycles' render passes (plain numpy; facts in shared/reference/cycles_passes.md).

Each pass is decoded in exactly one function here, and tests compare each with an
independent computation (reprojection with the cameras).
"""

from __future__ import annotations

import numpy as np

from ...io.exr import read_exr_channels

# Cycles writes 1e10 (65504 once stored as half float) where a camera ray hits nothing.
NO_HIT_DEPTH = 6.0e4


def decode_flow(vector: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward (t -> t+1) and backward (t -> t-1) flow in pixels, u right and v down.

    Cycles' Vector pass (H, W, 4) holds, in raster pixels with y pointing UP,
    R,G = p(t-1) - p(t) and B,A = p(t) - p(t+1). Rows of the array are top to bottom.
    """
    if vector.ndim != 3 or vector.shape[2] != 4:
        raise ValueError(f"vector pass must be (H, W, 4), got {vector.shape}")
    flow_fwd = np.stack([-vector[..., 2], vector[..., 3]], axis=-1)
    flow_bwd = np.stack([vector[..., 0], -vector[..., 1]], axis=-1)
    return flow_fwd.astype(np.float32), flow_bwd.astype(np.float32)


def decode_depth(z: np.ndarray) -> np.ndarray:
    """Planar depth in metres with pixels that hit nothing set to 0 (invalid)."""
    depth = np.asarray(z, np.float32).copy()
    depth[~np.isfinite(depth) | (depth >= NO_HIT_DEPTH) | (depth <= 0)] = 0.0
    return depth


def decode_instance_ids(index: np.ndarray) -> np.ndarray:
    """The instance-id AOV (first sample, integers stored as floats) to uint16 ids; 0 = background."""
    ids = np.rint(index)
    if np.any(np.abs(index - ids) > 1e-3):
        raise ValueError("instance id AOV holds non-integer values: it must come from the first sample only")
    return ids.astype(np.uint16)


def decode_aov_vector(aov: np.ndarray) -> np.ndarray:
    """A colour AOV (H, W, 4) carrying a 3-vector (positions, normals) to (H, W, 3) float32."""
    if aov.ndim != 3 or aov.shape[2] < 3:
        raise ValueError(f"colour AOV must be (H, W, 3+), got {aov.shape}")
    return np.ascontiguousarray(aov[..., :3], dtype=np.float32)


def read_cycles_exr(path) -> dict[str, dict[str, np.ndarray]]:
    """Passes of a Cycles multilayer EXR per view layer and pass name, e.g.
    ``out["ViewLayer"]["Combined"]`` (H, W, 4), ``out[layer]["Depth"]`` (H, W),
    ``out[layer]["Vector"]`` (H, W, 4), value AOVs (H, W), colour AOVs (H, W, 4)."""
    channels = read_exr_channels(path)
    passes: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    for name, pixels in channels.items():
        layer, pass_name, *component = name.split(".")
        passes.setdefault((layer, pass_name), {})[component[0] if component else ""] = pixels
    out: dict[str, dict[str, np.ndarray]] = {}
    for (layer, pass_name), comps in passes.items():
        if "" in comps:  # interleaved (H, W, C) as the OpenEXR bindings return RGBA
            value = comps[""]
        elif set(comps) <= {"X", "Y", "Z", "W"} and len(comps) > 1:
            value = np.stack([comps[c] for c in "XYZW" if c in comps], axis=-1)
        else:
            value = next(iter(comps.values()))
        out.setdefault(layer, {})[pass_name] = value
    return out
