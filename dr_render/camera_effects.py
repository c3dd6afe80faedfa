"""A phone camera's sensor and image pipeline, applied to the rendered linear image.

The renders are noiseless, exposed once per sequence and perfectly white balanced; footage a
stereo-video model meets in use is not. This models what a phone does to the light (docs/FORMAT.md,
"Camera images"), per sequence and seeded, and leaves the ground truth and the clean images as
they are (``rgb_camera`` is a separate file kind, derived after rendering; ``rgb_camera_exr``,
with ``--camera phone-exr``, the linear signal of steps 1-3 before the tone curve):

1. auto exposure: the exposure follows the frame's log-average luminance (both views metered
   together) towards a target, with a lag (first order, time constant ``ae_lag_s``), a bias and
   a slow drift;
2. the sensor: photon shot noise (Poisson in electrons) and read noise (Gaussian), from a full
   well and an ISO drawn for the scene's brightness (a dim room gets a high ISO), independent per
   view; clipped at saturation;
3. white balance: the auto white balance's residual cast, a chromatic adaptation (CAT02) from
   D65 to a daylight white at ``wb_cct_k`` that drifts slowly, the same for both views;
4. a phone-like tone curve (extended Reinhard), the sRGB transfer function, optional unsharp
   masking and a JPEG round trip at a drawn quality.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import asdict, dataclass
from functools import lru_cache

import cv2
import numpy as np

from .cameras import VIEWS
from .io.layout import SequenceLayout, looks_whole
from .seeding import rng_for
from .io.sequence import Sequence, SequenceError
from .io.exr import write_exr
from .io.files import atomic_write, save_png, write_json

RECORD_NAME = "camera.json"

LUMA = np.array([0.2126, 0.7152, 0.0722])
AE_TARGET = 0.18  # the log-average luminance the auto exposure aims at (Reinhard's key)


@dataclass(frozen=True)
class PhoneCamera:
    iso: float
    full_well_e: float  # electrons at saturation at ISO 100
    read_noise_e: float
    ae_lag_s: float  # time constant of the exposure's response to a change of brightness
    ae_bias_ev: float
    ae_drift_ev: float  # amplitude of a slow sinusoidal drift
    ae_drift_period_s: float
    wb_cct_k: float  # the white the residual cast adapts to (D65 = 6504 K: no cast)
    wb_drift_k: float
    wb_drift_period_s: float
    tone_white: float  # the linear value the tone curve maps to white
    sharpen: float  # unsharp-mask amount (0: none)
    jpeg_quality: int  # 0: no JPEG round trip
    phase: float  # of the drifts, in turns

    @property
    def electrons_per_unit(self) -> float:
        """Electrons for a linear signal of 1 (saturation) at this ISO."""
        return self.full_well_e * 100.0 / self.iso

    def to_dict(self) -> dict:
        return asdict(self)


ROOM_SHUTTER_S = 1 / 60  # the exposure time a room of exposure_ev 0 (a well-lit interior) needs at ISO 100
SHUTTER_LIMIT_S = (1 / 125, 1 / 30)  # the longest a phone allows itself handheld (log-uniform per sequence)
SHUTTER_MIN_S = 1 / 500
ISO_RANGE = (50.0, 3200.0)


@dataclass(frozen=True)
class Exposure:
    shutter_s: float  # the image is blurred over it (the renderer's motion blur), centred on the frame's time
    iso: float


def phone_exposure(seed: int, base_ev: float) -> Exposure:
    """The sequence's exposure, as a phone's program makes it: the light the room needs
    (``base_ev``, the clean images' exposure: more stops for a darker room, spread by the
    metering) is taken by the shutter up to the sequence's handheld limit and by the gain beyond
    it, so a bright room gets a short shutter at base ISO and a dim one the limit and a high ISO."""
    rng = rng_for(seed, "phone-exposure")
    needed = ROOM_SHUTTER_S * 2.0 ** (base_ev + rng.normal(0.0, 0.8))  # seconds at ISO 100
    limit = float(np.exp(rng.uniform(*np.log(SHUTTER_LIMIT_S))))
    shutter = float(np.clip(needed, SHUTTER_MIN_S, limit))
    return Exposure(shutter, round(float(np.clip(100.0 * needed / shutter, *ISO_RANGE)), 1))


def sample_camera(seed: int, base_ev: float) -> PhoneCamera:
    """The sequence's camera, its ISO from the exposure program (``phone_exposure``)."""
    rng = rng_for(seed, "phone-camera")
    return PhoneCamera(
        iso=phone_exposure(seed, base_ev).iso, full_well_e=float(rng.uniform(4000, 9000)),
        read_noise_e=float(rng.uniform(1.5, 4.0)),
        ae_lag_s=float(rng.uniform(0.3, 1.5)), ae_bias_ev=float(rng.normal(0.0, 0.2)),
        ae_drift_ev=float(rng.uniform(0.0, 0.2)), ae_drift_period_s=float(rng.uniform(4.0, 12.0)),
        wb_cct_k=float(np.clip(rng.normal(6504, 700), 4500, 9000)), wb_drift_k=float(rng.uniform(0, 200)),
        wb_drift_period_s=float(rng.uniform(5.0, 15.0)), tone_white=float(rng.uniform(2.0, 6.0)),
        sharpen=float(rng.choice([0.0, rng.uniform(0.2, 0.8)])),
        jpeg_quality=int(rng.choice([0, int(rng.integers(70, 96))], p=[0.3, 0.7])), phase=float(rng.uniform()))


def metered_luminance(rgb_linear: list[np.ndarray]) -> float:
    """The log-average luminance of the views (unexposed), as the camera meters it."""
    luminance = np.concatenate([(rgb.reshape(-1, 3) @ LUMA) for rgb in rgb_linear])
    return float(np.exp(np.mean(np.log(np.maximum(luminance, 1e-4)))))


def exposure_track(camera: PhoneCamera, metered: np.ndarray, fps: float) -> np.ndarray:
    """Exposure (stops) per frame: the target for each frame's metering, followed with the lag
    (starting settled on the first frame), plus bias and drift."""
    target = np.log2(AE_TARGET / np.maximum(metered, 1e-6))
    follow = 1.0 - np.exp(-1.0 / (fps * camera.ae_lag_s))
    ev = np.empty_like(target)
    ev[0] = target[0]
    for k in range(1, len(target)):
        ev[k] = ev[k - 1] + (target[k] - ev[k - 1]) * follow
    t = np.arange(len(target)) / fps
    drift = camera.ae_drift_ev * np.sin(2 * np.pi * (t / camera.ae_drift_period_s + camera.phase))
    return ev + camera.ae_bias_ev + drift


def white_track(camera: PhoneCamera, n_frames: int, fps: float) -> np.ndarray:
    """The residual cast's white (kelvin) per frame."""
    t = np.arange(n_frames) / fps
    return camera.wb_cct_k + camera.wb_drift_k * np.sin(2 * np.pi * (t / camera.wb_drift_period_s + camera.phase + 0.3))


def _colour():
    """colour-science, imported when first needed (it takes a second), without its note that
    matplotlib (for its plots, unused here) is missing."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message='"Matplotlib" related API features are not available')
        import colour
    return colour


@lru_cache(maxsize=256)
def cast_matrix(cct_k: float) -> np.ndarray:
    """Linear sRGB -> linear sRGB: the chromatic adaptation (CAT02) from D65 to the daylight
    white of ``cct_k`` (colour-science)."""
    colour = _colour()
    space = colour.RGB_COLOURSPACES["sRGB"]
    white = colour.xy_to_XYZ(colour.temperature.CCT_to_xy_CIE_D(cct_k))
    d65 = colour.xy_to_XYZ(space.whitepoint)
    cat = colour.adaptation.matrix_chromatic_adaptation_VonKries(d65, white, transform="CAT02")
    m = space.matrix_XYZ_to_RGB @ cat @ space.matrix_RGB_to_XYZ
    return m / float(LUMA @ m @ np.ones(3))  # white keeps its luminance


def sensor(exposed: np.ndarray, camera: PhoneCamera, rng: np.random.Generator) -> np.ndarray:
    """Shot noise (Poisson in electrons) and read noise (Gaussian) on the exposed linear signal,
    clipped at saturation: variance ``x / e + (r / e)^2`` for a signal x (e electrons per unit,
    r the read noise in electrons)."""
    e = camera.electrons_per_unit
    electrons = rng.poisson(np.clip(exposed, 0.0, None) * e).astype(np.float32)
    electrons += rng.normal(0.0, camera.read_noise_e, exposed.shape).astype(np.float32)
    return np.clip(electrons / np.float32(e), 0.0, 1.0)


def tone(x: np.ndarray, white: float) -> np.ndarray:
    """Extended Reinhard on linear values (``white`` maps to 1), then the sRGB transfer function."""
    colour = _colour()
    mapped = x * (1.0 + x / white**2) / (1.0 + x)
    return colour.cctf_encoding(np.clip(mapped, 0.0, 1.0), function="sRGB")


def capture(rgb_linear: np.ndarray, camera: PhoneCamera, ev: float, cct_k: float,
            rng: np.random.Generator) -> np.ndarray:
    """One view's linear camera signal from its rendered linear RGB: exposed, with the sensor's
    noise (1 is saturation) and white-balanced; what ``rgb_camera_exr`` stores."""
    raw = sensor(rgb_linear * np.float32(2.0**ev), camera, rng)
    return np.clip(raw @ cast_matrix(round(cct_k, 1)).T.astype(np.float32), 0.0, None)


def finish(balanced: np.ndarray, camera: PhoneCamera) -> np.ndarray:
    """The camera image (8-bit sRGB) from its linear signal: tone curve, sharpening, JPEG."""
    encoded = tone(balanced, camera.tone_white).astype(np.float32)
    if camera.sharpen > 0:
        encoded = encoded + camera.sharpen * (encoded - cv2.GaussianBlur(encoded, (0, 0), 1.0))
    image = np.rint(np.clip(encoded, 0.0, 1.0) * 255.0).astype(np.uint8)
    if camera.jpeg_quality:
        ok, data = cv2.imencode(".jpg", image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, camera.jpeg_quality])
        image = cv2.imdecode(data, cv2.IMREAD_COLOR)[..., ::-1]
    return np.ascontiguousarray(image)


def develop(rgb_linear: np.ndarray, camera: PhoneCamera, ev: float, cct_k: float,
            rng: np.random.Generator) -> np.ndarray:
    """One view's camera image (8-bit sRGB) from its rendered linear RGB."""
    return finish(capture(rgb_linear, camera, ev, cct_k, rng), camera)


def write_camera_images(layout: SequenceLayout, seed: int, base_ev: float) -> None:
    """After rendering: the camera image of every view and frame (``rgb_camera``) from the
    linear RGB (stored, or kept in the work folder until the sequence is complete), and
    ``camera.json`` (the camera, and each frame's exposure and white). The exposure's lag makes
    each frame depend on the ones before it: frames whose linear RGB is gone are metered from
    the previous camera.json and keep their images; the others are developed (again), which
    gives the same files as before where nothing changed."""
    seq = Sequence(layout.root)
    n, fps = seq.n_frames, float(seq.metadata["fps"])
    camera = sample_camera(seed, base_ev)
    record = layout.root / RECORD_NAME
    before = json.loads(record.read_text())["frames"] if record.is_file() else []
    linear_kept = [all(looks_whole(layout.path(view, "rgb_exr", k)) for view in VIEWS) for k in range(n)]
    metered = np.array([metered_luminance([seq.load(view, "rgb_exr", k) for view in VIEWS]) if linear_kept[k]
                        else _recorded(before, k, "metered_luminance", record) for k in range(n)])
    evs, whites = exposure_track(camera, metered, fps), white_track(camera, n, fps)
    for k in range(n):
        if not linear_kept[k]:
            continue
        linear = {view: seq.load(view, "rgb_exr", k) for view in VIEWS}
        for view in VIEWS:
            signal = capture(linear[view], camera, float(evs[k]), float(whites[k]), rng_for(seed, f"sensor-{view}-{k}"))
            if "rgb_camera_exr" in layout.stored:
                atomic_write(layout.path(view, "rgb_camera_exr", k),
                             lambda p: write_exr(p, {"RGB": signal}, precision="half"))
            save_png(layout.path(view, "rgb_camera", k), finish(signal, camera)[..., ::-1])
    shutter = phone_exposure(seed, base_ev).shutter_s
    write_json(record, {"camera": camera.to_dict(), "shutter_s": shutter, "shutter_frames": shutter * fps, "frames": [
        {"frame": k, "metered_luminance": float(m), "exposure_ev": float(e), "white_cct_k": float(w)}
        for k, (m, e, w) in enumerate(zip(metered, evs, whites))]})


def _recorded(frames: list[dict], frame: int, key: str, record) -> float:
    if frame < len(frames) and key in frames[frame]:
        return float(frames[frame][key])
    raise SequenceError(f"{record}: no {key} for frame {frame}, whose linear RGB is not kept; delete the "
                        "sequence's rgb_camera folders and render it again")
