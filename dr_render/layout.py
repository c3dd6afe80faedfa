"""The on-disk layout of one rendered sequence (docs/FORMAT.md), shared by writer and readers."""

from __future__ import annotations

from pathlib import Path

from .cameras import VIEWS

FORMAT_VERSION = "dr-render/1"
FRAME_DIGITS = 6

# kind -> (folder, extension)
FILE_KINDS: dict[str, tuple[str, str]] = {
    "rgb_exr": ("rgb", "exr"),
    "rgb_png": ("rgb", "png"),
    "depth": ("depth", "exr"),
    "disparity": ("disparity", "exr"),
    "flow_fwd": ("flow_fwd", "exr"),
    "flow_bwd": ("flow_bwd", "exr"),
    "instance": ("instance", "png"),
    "mask": ("mask", "png"),
    "tracks": ("tracks", "npz"),
    "semantic": ("semantic", "png"),
    "normal": ("normal", "exr"),
    "scene_flow_fwd": ("scene_flow_fwd", "exr"),
    "scene_flow_bwd": ("scene_flow_bwd", "exr"),
    "disparity_change_fwd": ("disparity_change_fwd", "exr"),
    "disparity_change_bwd": ("disparity_change_bwd", "exr"),
    "occlusion_stereo": ("occlusion_stereo", "png"),
    "occlusion_fwd": ("occlusion_fwd", "png"),
    "occlusion_bwd": ("occlusion_bwd", "png"),
}
# Written after the frames they compare are rendered (flow occlusion needs the neighbour's depth).
DERIVED_KINDS = ("occlusion_fwd", "occlusion_bwd")


class SequenceLayout:
    def __init__(self, root: str | Path):
        self.root = Path(root)

    @property
    def metadata_path(self) -> Path:
        return self.root / "metadata.json"

    @property
    def cameras_path(self) -> Path:
        return self.root / "cameras.json"

    @property
    def topdown_path(self) -> Path:
        return self.root / "topdown.png"

    @property
    def log_path(self) -> Path:
        return self.root / "render.log"

    def path(self, view: str, kind: str, frame: int) -> Path:
        folder, ext = FILE_KINDS[kind]
        return self.root / view / folder / f"{frame:0{FRAME_DIGITS}d}.{ext}"

    @staticmethod
    def kinds_for_frame(frame: int, n_frames: int, derived: bool = True) -> list[str]:
        """Files a frame has: forward kinds (``*_fwd``) stop one frame before the end, backward
        kinds start one frame after the beginning (they would point at frames not in the
        sequence); ``derived=False`` leaves out the kinds written after rendering."""
        return [kind for kind in FILE_KINDS
                if not (kind.endswith("_fwd") and frame == n_frames - 1)
                and not (kind.endswith("_bwd") and frame == 0)
                and (derived or kind not in DERIVED_KINDS)]

    def frame_files(self, frame: int, n_frames: int, derived: bool = True) -> list[Path]:
        return [self.path(view, kind, frame) for view in VIEWS for kind in self.kinds_for_frame(frame, n_frames, derived)]

    def frame_complete(self, frame: int, n_frames: int, derived: bool = True) -> bool:
        return all(p.is_file() for p in self.frame_files(frame, n_frames, derived))

    @staticmethod
    def relative_pattern(kind: str) -> str:
        folder, ext = FILE_KINDS[kind]
        return f"{{view}}/{folder}/{{frame:0{FRAME_DIGITS}d}}.{ext}"
