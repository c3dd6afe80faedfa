"""Ground truth as pictures: disparity on a fixed colour scale, optical flow on the standard
colour wheel (Baker et al., "A Database and Evaluation Methodology for Optical Flow", the
Middlebury wheel that RAFT and most flow papers draw), instance ids in distinct colours,
masks over the image. All return (H, W, 3) uint8 RGB."""

from __future__ import annotations

import cv2
import numpy as np

FONT = cv2.FONT_HERSHEY_SIMPLEX


def disparity_colours(disparity: np.ndarray, max_disparity: float) -> np.ndarray:
    """Turbo colour map over [0, ``max_disparity``] px (near: red, far: blue)."""
    scaled = np.clip(np.nan_to_num(disparity) / max(max_disparity, 1e-6) * 255, 0, 255).astype(np.uint8)
    return cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO), cv2.COLOR_BGR2RGB)


def _wheel() -> np.ndarray:
    """The Middlebury wheel's 55 hues: red -> yellow -> green -> cyan -> blue -> magenta -> red,
    in segments of 15, 6, 4, 11, 13 and 6 steps (its perceptual spacing)."""
    segments = []
    for steps, start, end in ((15, (255, 0, 0), (255, 255, 0)), (6, (255, 255, 0), (0, 255, 0)),
                              (4, (0, 255, 0), (0, 255, 255)), (11, (0, 255, 255), (0, 0, 255)),
                              (13, (0, 0, 255), (255, 0, 255)), (6, (255, 0, 255), (255, 0, 0))):
        u = np.arange(steps)[:, None] / steps
        segments.append((1 - u) * np.array(start) + u * np.array(end))
    return np.concatenate(segments) / 255.0


WHEEL = _wheel()


def flow_colours(flow: np.ndarray, max_flow: float) -> np.ndarray:
    """(H, W, 2) flow in px (u right, v down) -> colour: hue by direction, saturation by length up
    to ``max_flow`` (longer flows saturate and darken slightly, as the Middlebury code does)."""
    u, v = np.nan_to_num(flow[..., 0]), np.nan_to_num(flow[..., 1])
    radius = np.hypot(u, v) / max(max_flow, 1e-6)
    angle = np.arctan2(-v, -u) / np.pi  # in [-1, 1]
    k = (angle + 1) / 2 * (len(WHEEL) - 1)
    k0 = np.floor(k).astype(int)
    k1 = (k0 + 1) % len(WHEEL)
    f = (k - k0)[..., None]
    colour = (1 - f) * WHEEL[k0] + f * WHEEL[k1]
    r = radius[..., None]
    colour = np.where(r <= 1, 1 - r * (1 - colour), colour * 0.75)
    return np.round(colour * 255).astype(np.uint8)


def flow_wheel_legend(size: int, max_flow: float) -> np.ndarray:
    """The colour wheel itself: a disc of radius ``max_flow``, with that length written under it."""
    y, x = np.mgrid[:size, :size] - (size - 1) / 2
    disc = flow_colours(np.dstack([x, y]) * (2 * max_flow / size), max_flow)
    disc[np.hypot(x, y) > size / 2] = 0
    return disc


def id_colours(ids: np.ndarray) -> np.ndarray:
    """Instance ids -> distinct colours (golden-ratio hues), id 0 (background) black."""
    hue = (ids.astype(np.float64) * 0.618034) % 1.0
    hsv = np.dstack([hue * 179, np.full_like(hue, 200), np.full_like(hue, 230)]).astype(np.uint8)
    rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
    rgb[ids == 0] = 0
    return rgb


def overlay(image: np.ndarray, mask: np.ndarray, colour: tuple[int, int, int], dim: float = 0.45) -> np.ndarray:
    """The image dimmed, with ``mask`` painted half over it in ``colour``."""
    out = image.astype(np.float32) * dim
    out[mask] = 0.5 * image[mask].astype(np.float32) + 0.5 * np.array(colour, np.float32)
    return np.clip(out, 0, 255).astype(np.uint8)


def colour_bar(width: int, height: int, max_disparity: float) -> np.ndarray:
    """A horizontal turbo bar from 0 (left) to ``max_disparity`` px (right): the disparity legend."""
    return disparity_colours(np.tile(np.linspace(0, max_disparity, width), (height, 1)), max_disparity)


def label(image: np.ndarray, text: str, origin: tuple[int, int], scale: float) -> None:
    """White text with a dark outline, in place (readable on any tile)."""
    thick = max(1, int(round(2 * scale)))
    cv2.putText(image, text, origin, FONT, scale, (0, 0, 0), thick + 2, cv2.LINE_AA)
    cv2.putText(image, text, origin, FONT, scale, (255, 255, 255), thick, cv2.LINE_AA)
