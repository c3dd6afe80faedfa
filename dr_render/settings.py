"""Render settings and presets: the one place that holds defaults."""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, replace

from .errors import DrRenderError
from .io.storage import CAMERA_MODES, DEFAULT_STORE, check_precision, default_precision, stored_kinds

DEVICES = ("auto", "cpu", "gpu")  # auto: a GPU when Cycles finds one, else the CPU
DENOISE_QUALITIES, DENOISE_PREFILTERS = ("HIGH", "BALANCED", "FAST"), ("ACCURATE", "FAST", "NONE")


class SettingsError(DrRenderError):
    pass


@dataclass(frozen=True)
class RenderSettings:
    width: int
    height: int
    n_frames: int
    fps: float
    samples: int
    denoise: bool = True
    device: str = "auto"
    threads: int = 0  # 0: all cores
    # Blackman-Harris width in pixels. Smaller gives flow closer to exact at the pixel centre
    # (0.01: <= 2e-4 px) but aliased RGB; 1.5 is Cycles' default anti-aliasing.
    filter_width_px: float = 1.5
    adaptive_threshold: float = 0.05  # 0 disables adaptive sampling
    # Cycles' levers of noise against time, at Blender's defaults (bench/quality_curve.py
    # measures each; docs/PERFORMANCE.md says what the presets take from it). None changes
    # the ground truth, which comes from the first hit of a single-sample layer.
    diffuse_bounces: int = 4
    glossy_bounces: int = 4
    caustics: bool = True  # reflective and refractive caustics
    filter_glossy: float = 1.0  # blur of glossy paths after a diffuse bounce (0: none)
    clamp_indirect: float = 10.0  # largest indirect sample value (0: no clamping)
    light_tree: bool = True  # many-light sampling (lamps, ceiling lights, sun, sky)
    path_guiding: bool = False  # Cycles' learnt guiding of paths (CPU only)
    denoise_quality: str = "HIGH"  # OpenImageDenoise: HIGH, BALANCED or FAST
    denoise_prefilter: str = "ACCURATE"  # of its albedo and normal guides: ACCURATE, FAST or NONE
    trajectory: str = "auto"  # a preset in trajectories/, or "auto": chosen by seed
    # "phone": the image is exposed over a phone's shutter (motion blur) and also developed as
    # the phone would (rgb_camera: noise, auto exposure, white balance, tone curve, JPEG;
    # camera_effects.py); "phone-exr" also keeps the camera's noisy linear image (rgb_camera_exr);
    # "clean": a pinhole's instant, no camera images. Ground truth is the same.
    camera_effects: str = "phone"
    # What is stored: a set of dr_render.io.storage.STORE_SETS or kinds separated by commas; and the
    # precision of the float ground truth (float32 lossless, float24 or half, each with its
    # stated bound: docs/FORMAT.md); "" takes the store's default (storage.default_precision).
    store: str = DEFAULT_STORE
    precision: str = ""
    # How the frames are rendered, not what: tested to give identical ground truth.
    multiview: bool = False  # both views from one render call (Blender's multiview)
    persistent_data: bool = True  # Cycles keeps the scene between render calls (re-syncs what moved)

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 8192 and 16 <= self.height <= 8192):
            raise SettingsError(f"resolution {self.width}x{self.height} is outside 16..8192 pixels per side")
        if self.n_frames < 1:
            raise SettingsError(f"--frames must be at least 1, got {self.n_frames}")
        if self.samples < 1:
            raise SettingsError(f"--samples must be at least 1, got {self.samples}")
        if self.fps <= 0:
            raise SettingsError(f"fps must be positive, got {self.fps}")
        if self.denoise_quality not in DENOISE_QUALITIES:
            raise SettingsError(f"denoise_quality must be one of {', '.join(DENOISE_QUALITIES)}, got {self.denoise_quality!r}")
        if self.denoise_prefilter not in DENOISE_PREFILTERS:
            raise SettingsError(f"denoise_prefilter must be one of {', '.join(DENOISE_PREFILTERS)}, "
                                f"got {self.denoise_prefilter!r}")
        if self.camera_effects not in CAMERA_MODES:
            raise SettingsError(f"--camera must be one of {', '.join(CAMERA_MODES)}, got {self.camera_effects!r}")
        stored_kinds(self.store)
        if not self.precision:
            object.__setattr__(self, "precision", default_precision(self.store))  # frozen: set once, here
        check_precision(self.precision)
        if self.device not in DEVICES:
            raise SettingsError(f"--device must be one of {', '.join(DEVICES)}, got {self.device!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    def identity(self) -> dict:
        """The settings that decide what the sequence is (not how fast it is made)."""
        d = self.to_dict()
        for key in ("device", "threads", "multiview", "persistent_data"):
            d.pop(key)
        return d


PRESETS: dict[str, RenderSettings] = {
    # Finishes in a few minutes on 2 CPU cores. 16 samples: 34.3 dB median against 1024 samples
    # at 320x180, where 8 fall short of 33 dB (docs/PERFORMANCE.md).
    "preview": RenderSettings(width=320, height=180, n_frames=12, fps=30.0, samples=16),
    # The paper's setting: 1280x720, 300 frames at 30 fps, at the cheapest robust sampling whose
    # median PSNR against 1024 samples is 36 dB or more (bench/quality_curve.py,
    # docs/PERFORMANCE.md): 16 samples, 0.34 of the reference's Cycles time per view. (Without
    # the light tree it was 12% cheaper at 36.1 dB, but room_1 lost 2.4 dB at 320x180.)
    "paper": RenderSettings(width=1280, height=720, n_frames=300, fps=30.0, samples=16),
    # The paper's size at the sampling the paper preset had before that measurement (39.9 dB).
    "reference": RenderSettings(width=1280, height=720, n_frames=300, fps=30.0, samples=64),
}


def parse_resolution(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise SettingsError(f"bad resolution {text!r}: write it as WIDTHxHEIGHT, e.g. 640x360")
    return int(match.group(1)), int(match.group(2))


def settings_for(preset: str, **overrides) -> RenderSettings:
    """A preset with the given fields replaced (None values are ignored); another store without a
    precision takes that store's default precision."""
    if preset not in PRESETS:
        raise SettingsError(f"unknown preset {preset!r}; known presets: {', '.join(PRESETS)}")
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if "store" in overrides:
        overrides.setdefault("precision", "")
    return replace(PRESETS[preset], **overrides)
