"""The paper's training augmentations (shared/reference/dynamic_stereo_model.md) as
composable transforms on a sample dict of numpy arrays with a leading (T, 2) frame/view axis:
``img`` (T, 2, H, W, 3) float32 0..255, ``disp``/``disp_valid``/``mask`` (T, 2, H, W), and
optionally ``flow_*`` (T, 2, H, W, 2) with ``flow_*_valid``. Each transform takes the sample
and a numpy Generator, and keeps disparity consistent with the images."""

from __future__ import annotations

import cv2
import numpy as np

GRAY = np.array([0.299, 0.587, 0.114], np.float32)


class Compose:
    def __init__(self, transforms: list):
        self.transforms = list(transforms)

    def __call__(self, sample: dict, rng: np.random.Generator) -> dict:
        for t in self.transforms:
            sample = t(sample, rng)
        return sample


def _hue_rotate(img: np.ndarray, turns: float) -> np.ndarray:
    """Rotate hue by ``turns`` of the colour circle in YIQ space (keeps luma)."""
    to_yiq = np.array([[0.299, 0.587, 0.114], [0.596, -0.274, -0.322], [0.211, -0.523, 0.312]], np.float32)
    a = 2 * np.pi * turns
    rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]], np.float32)
    m = np.linalg.inv(to_yiq) @ rot @ to_yiq
    return img @ m.T.astype(np.float32)


class ColorJitter:
    """Brightness and contrast 0.4, saturation 0..1.4, hue 0.16; one draw for every frame and
    view, or (with probability ``p_independent``) one per frame and view."""

    def __init__(self, brightness=0.4, contrast=0.4, saturation=(0.0, 1.4), hue=0.16, p_independent=0.2):
        self.brightness, self.contrast, self.saturation, self.hue = brightness, contrast, saturation, hue
        self.p_independent = p_independent

    def _jitter(self, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        img = img * rng.uniform(1 - self.brightness, 1 + self.brightness)
        mean = (img @ GRAY).mean()
        img = (img - mean) * rng.uniform(1 - self.contrast, 1 + self.contrast) + mean
        gray = (img @ GRAY)[..., None]
        img = gray + (img - gray) * rng.uniform(*self.saturation)
        img = _hue_rotate(img, rng.uniform(-self.hue, self.hue))
        return np.clip(img, 0.0, 255.0)

    def __call__(self, sample: dict, rng: np.random.Generator) -> dict:
        img = sample["img"]
        if rng.random() < self.p_independent:
            out = np.stack([np.stack([self._jitter(img[t, v], rng) for v in range(img.shape[1])])
                            for t in range(img.shape[0])])
        else:
            state = rng.bit_generator.state
            out = np.empty_like(img)
            for t in range(img.shape[0]):
                for v in range(img.shape[1]):
                    rng.bit_generator.state = state  # the same draw for every frame and view
                    out[t, v] = self._jitter(img[t, v], rng)
        return {**sample, "img": out.astype(np.float32)}


class Erase:
    """With probability ``p``, paint 1-2 boxes of 50-100 px in the right view with its mean
    colour (occlusion-like; the ground truth stays that of the left view)."""

    def __init__(self, p=0.5, size=(50, 100), max_boxes=2):
        self.p, self.size, self.max_boxes = p, size, max_boxes

    def __call__(self, sample: dict, rng: np.random.Generator) -> dict:
        if rng.random() >= self.p:
            return sample
        img = sample["img"].copy()
        _, _, h, w, _ = img.shape
        for _ in range(int(rng.integers(1, self.max_boxes + 1))):
            bw, bh = rng.integers(self.size[0], self.size[1] + 1, 2)
            x0, y0 = int(rng.integers(0, max(w - bw, 1))), int(rng.integers(0, max(h - bh, 1)))
            for t in range(img.shape[0]):
                img[t, 1, y0:y0 + bh, x0:x0 + bw] = img[t, 1].reshape(-1, 3).mean(axis=0)
        return {**sample, "img": img}


def _resize_stack(arr: np.ndarray, size: tuple[int, int], interpolation: int) -> np.ndarray:
    """Resize every (H, W[, C]) image of a (T, 2, H, W[, C]) stack to ``size`` = (W, H)."""
    out = [[cv2.resize(arr[t, v].astype(np.float32), size, interpolation=interpolation) for v in range(arr.shape[1])]
           for t in range(arr.shape[0])]
    return np.array(out, dtype=np.float32)


class ScaleStretch:
    """With probability ``p``: scale by 2^U(-0.2, 0.4), times an extra per-axis stretch of
    2^U(-0.2, 0.2). Disparity and horizontal flow scale with x, vertical flow with y."""

    def __init__(self, p=0.8, scale=(-0.2, 0.4), stretch=(-0.2, 0.2), min_size: tuple[int, int] | None = None):
        self.p, self.scale, self.stretch, self.min_size = p, scale, stretch, min_size

    def __call__(self, sample: dict, rng: np.random.Generator) -> dict:
        if rng.random() >= self.p:
            return sample
        h, w = sample["img"].shape[2:4]
        s = 2.0 ** rng.uniform(*self.scale)
        sx, sy = s * 2.0 ** rng.uniform(*self.stretch), s * 2.0 ** rng.uniform(*self.stretch)
        if self.min_size:  # keep room for the crop that follows
            sx, sy = max(sx, (self.min_size[1] + 8) / w), max(sy, (self.min_size[0] + 8) / h)
        return scale_sample(sample, sx, sy)


def scale_sample(sample: dict, sx: float, sy: float) -> dict:
    h, w = sample["img"].shape[2:4]
    size = (int(round(w * sx)), int(round(h * sy)))
    sx, sy = size[0] / w, size[1] / h  # the scale actually applied
    out = dict(sample)
    out["img"] = _resize_stack(sample["img"], size, cv2.INTER_LINEAR)
    # Ground truth is resampled by nearest neighbour so it never mixes surfaces at edges.
    out["disp"] = _resize_stack(sample["disp"], size, cv2.INTER_NEAREST) * sx
    for key in ("disp_valid", "mask", "flow_fwd_valid", "flow_bwd_valid"):
        if key in sample:
            out[key] = _resize_stack(sample[key].astype(np.float32), size, cv2.INTER_NEAREST) > 0.5
    for key in ("flow_fwd", "flow_bwd"):
        if key in sample:
            out[key] = _resize_stack(sample[key], size, cv2.INTER_NEAREST) * np.array([sx, sy], np.float32)
    return out


class RandomCrop:
    """The same random (H, W) window from every frame and view."""

    def __init__(self, size: tuple[int, int]):
        self.size = size

    def __call__(self, sample: dict, rng: np.random.Generator) -> dict:
        h, w = sample["img"].shape[2:4]
        ch, cw = self.size
        if ch > h or cw > w:
            raise ValueError(f"crop {ch}x{cw} is larger than the {h}x{w} sample; scale it up first")
        y0, x0 = int(rng.integers(0, h - ch + 1)), int(rng.integers(0, w - cw + 1))
        return {k: (v[:, :, y0:y0 + ch, x0:x0 + cw] if isinstance(v, np.ndarray) and v.ndim >= 4 and v.shape[1] == 2
                    else v) for k, v in sample.items()}


class RightVerticalJitter:
    """Shift the right view's images by up to ``max_px`` vertically (imperfect rectification,
    as the paper trains with); the ground truth is the left view's and stays unchanged."""

    def __init__(self, max_px: float = 2.0, p: float = 0.5):
        self.max_px, self.p = max_px, p

    def __call__(self, sample: dict, rng: np.random.Generator) -> dict:
        if rng.random() >= self.p:
            return sample
        dy = rng.uniform(-self.max_px, self.max_px)
        img = sample["img"].copy()
        shift = np.float32([[1, 0, 0], [0, 1, dy]])
        h, w = img.shape[2:4]
        for t in range(img.shape[0]):
            img[t, 1] = cv2.warpAffine(img[t, 1], shift, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return {**sample, "img": img}


def paper_augmentation(crop_size: tuple[int, int] = (384, 512)) -> Compose:
    """The released training recipe: jitter, erasing, scale and stretch, crop, right-view jitter."""
    return Compose([ColorJitter(), Erase(), ScaleStretch(min_size=crop_size), RandomCrop(crop_size),
                    RightVerticalJitter()])
