"""The sRGB transfer function (IEC 61966-2-1) between scene-linear values and 8-bit images.

Written here rather than taken from colour-science (which the camera model uses): on a
1280x720 image colour.cctf_encoding took 0.29 s against 0.09 s here (it computes in float64),
and its float64 rounding changes about 1 in 160,000 8-bit values, which would change every
sequence's PNGs. tests/test_pure_stages.py checks these against colour-science.
"""

from __future__ import annotations

import numpy as np


def linear_to_srgb8(rgb_linear: np.ndarray, ev: float = 0.0) -> np.ndarray:
    """Scene-linear Rec.709, exposed by ``ev`` stops, to 8-bit sRGB (clipped, rounded)."""
    x = np.clip(rgb_linear * np.float32(2.0**ev), 0.0, 1.0)
    encoded = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return np.rint(encoded * 255.0).astype(np.uint8)


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear."""
    return np.where(encoded <= 0.04045, encoded / 12.92, ((encoded + 0.055) / 1.055) ** 2.4)


def srgb8_to_linear(srgb8: np.ndarray) -> np.ndarray:
    """Inverse of ``linear_to_srgb8`` at exposure 0 (up to rounding and clipping)."""
    return srgb_to_linear(srgb8.astype(np.float32) / 255.0).astype(np.float32)
