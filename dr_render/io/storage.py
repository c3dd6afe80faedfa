"""What a sequence stores and how precisely (docs/FORMAT.md, "What is stored"): named sets of
file kinds, the float precisions of the ground truth and the error each one bounds. Shared by
the settings (checking what a user asks for), the layout, the writer, the readers and validate."""

from __future__ import annotations

from ..cameras import VIEWS
from ..errors import DrRenderError
from .layout import CAMERA_KINDS, DERIVED_FROM, FILE_KINDS, SequenceLayout


class StorageError(DrRenderError):
    pass


# Named sets. "dr" holds what the released Dynamic Replica dataset holds (images, depth,
# foreground masks, instance ids, both flows with their masks, point tracks); "stereo" and
# "flow" what those tasks train on; "full" everything. Disparity is left out of all but "full":
# readers derive it from depth and the baseline (io.sequence.Sequence.load). The camera images
# (rgb_camera) come with every set when camera effects are on.
STORE_SETS: dict[str, tuple[str, ...]] = {
    "full": tuple(k for k in FILE_KINDS if k not in CAMERA_KINDS),
    "dr": ("rgb_png", "depth", "mask", "instance", "flow_fwd", "flow_bwd", "occlusion_fwd", "occlusion_bwd", "tracks"),
    "stereo": ("rgb_png", "depth", "mask", "instance", "occlusion_stereo"),
    "flow": ("rgb_png", "depth", "mask", "instance", "flow_fwd", "flow_bwd", "occlusion_fwd", "occlusion_bwd"),
}

# Camera modes (--camera) and the camera images each stores beside any set: "phone" its 8-bit
# images, "phone-exr" also the camera's noisy linear image (half float: exposed, sensor noise,
# white balance, before the tone curve), "clean" none (camera_effects.py).
CAMERA_MODE_KINDS: dict[str, tuple[str, ...]] = {"phone": ("rgb_camera",),
                                                 "phone-exr": ("rgb_camera", "rgb_camera_exr"), "clean": ()}
CAMERA_MODES = tuple(CAMERA_MODE_KINDS)

# Float ground truth, written at the sequence's precision (the linear RGB is always half float).
FLOAT_KINDS = ("depth", "disparity", "flow_fwd", "flow_bwd", "normal", "scene_flow_fwd", "scene_flow_bwd",
               "disparity_change_fwd", "disparity_change_bwd")

# precision -> (OpenEXR compression name, pixel type, largest relative rounding error, and the
# absolute one below the type's normal range). float32 is lossless; float24 is OpenEXR's PXR24
# (float32 rounded to 15 mantissa bits, read by every OpenEXR reader since 2004); half is IEEE
# float16, the released dataset's precision (values under 6.1e-5 are subnormal: steps of 2^-24).
PRECISIONS: dict[str, tuple[str, str, float, float]] = {
    "float32": ("ZIP", "float32", 0.0, 0.0),
    "float24": ("PXR24", "float32", 2.0**-16, 0.0),
    "half": ("ZIP", "float16", 2.0**-11, 2.0**-25),
}
DEFAULT_STORE, DEFAULT_PRECISION = "full", "float24"
# The dr set comes at the released dataset's own precision: at 1280x720 it then weighs 7.8 MB
# per stereo frame against the released training split's 12.4 (12.9 at float24; PERFORMANCE.md).
SET_PRECISION = {"dr": "half"}
# Kinds the readers compute when a sequence does not store them (Sequence.load).
DERIVABLE = ("disparity",)

def stored_kinds(store: str) -> tuple[str, ...]:
    """The kinds ``store`` names: a set name, or kinds separated by commas (in layout order; flow
    occlusion masks bring the depth they are tested against in the neighbouring frames)."""
    if store in STORE_SETS:
        return STORE_SETS[store]
    kinds = [k.strip() for k in store.split(",") if k.strip()]
    unknown = [k for k in kinds if k not in FILE_KINDS or k in CAMERA_KINDS]
    if unknown or not kinds:
        raise StorageError(f"--store {store!r}: {'unknown kinds ' + ', '.join(unknown) if unknown else 'names nothing'}; "
                           f"give a set ({', '.join(STORE_SETS)}) or kinds separated by commas from: "
                           f"{', '.join(STORE_SETS['full'])}")
    if any(k.startswith("occlusion_") and k != "occlusion_stereo" for k in kinds):
        kinds.append("depth")
    return tuple(k for k in FILE_KINDS if k in kinds)


def default_precision(store: str) -> str:
    """The precision a sequence storing ``store`` gets unless one is asked for."""
    return SET_PRECISION.get(store, DEFAULT_PRECISION)


def check_precision(precision: str) -> str:
    if precision not in PRECISIONS:
        raise StorageError(f"--precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    return precision


def relative_error(precision: str) -> float:
    """The largest relative error rounding to ``precision`` makes: |stored - exact| <= this *
    |exact| + ``absolute_error(precision)``."""
    return PRECISIONS[precision][2]


def absolute_error(precision: str) -> float:
    """The largest error rounding to ``precision`` makes on values below its normal range."""
    return PRECISIONS[precision][3]


def work_kinds(stored: tuple[str, ...]) -> tuple[str, ...]:
    """Kinds that stored derived kinds are made from but that are not stored themselves."""
    return tuple(k for k in FILE_KINDS if k not in stored
                 and any(k in DERIVED_FROM.get(d, ()) for d in stored))


def sequence_layout(root, store: str = DEFAULT_STORE, camera: str = "clean",
                    precision: str = DEFAULT_PRECISION) -> SequenceLayout:
    """The layout of a sequence that stores ``store`` plus the camera images of its ``camera`` mode."""
    stored = stored_kinds(store) + CAMERA_MODE_KINDS[camera]
    return SequenceLayout(root, stored, work_kinds(stored), check_precision(precision))


def layout_for(root, settings) -> SequenceLayout:
    """The layout of a sequence rendered with ``settings`` (a RenderSettings)."""
    return sequence_layout(root, settings.store, settings.camera_effects, settings.precision)


def bytes_per_stereo_frame(layout: SequenceLayout, n_frames: int) -> dict[str, float]:
    """Per stored kind, the mean bytes of its files per stereo frame (both views) in a sequence
    on disk, over the frames that have the kind."""
    out = {}
    for kind in layout.stored:
        sizes = [p.stat().st_size for f in range(n_frames) if kind in layout.kinds_for_frame(f, n_frames)
                 for p in (layout.path(v, kind, f) for v in VIEWS) if p.is_file()]
        if sizes:
            out[kind] = 2.0 * sum(sizes) / len(sizes)
    return out


def describe_bytes(per_kind: dict[str, float]) -> str:
    """'12.3 MB per stereo frame (depth 1.2, flow_fwd 3.4, ...)', largest first."""
    parts = ", ".join(f"{k} {v / 1e6:.2g}" for k, v in sorted(per_kind.items(), key=lambda kv: -kv[1]))
    return f"{sum(per_kind.values()) / 1e6:.3g} MB per stereo frame ({parts})"
