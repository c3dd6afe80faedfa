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
}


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
    def kinds_for_frame(frame: int, n_frames: int) -> list[str]:
        """Files a frame has: forward flow stops one frame before the end, backward flow
        starts one frame after the beginning (they would point at frames not in the sequence)."""
        kinds = list(FILE_KINDS)
        if frame == n_frames - 1:
            kinds.remove("flow_fwd")
        if frame == 0:
            kinds.remove("flow_bwd")
        return kinds

    def frame_files(self, frame: int, n_frames: int) -> list[Path]:
        return [self.path(view, kind, frame) for view in VIEWS for kind in self.kinds_for_frame(frame, n_frames)]

    def frame_complete(self, frame: int, n_frames: int) -> bool:
        return all(p.is_file() for p in self.frame_files(frame, n_frames))

    @staticmethod
    def relative_pattern(kind: str) -> str:
        folder, ext = FILE_KINDS[kind]
        return f"{{view}}/{folder}/{{frame:0{FRAME_DIGITS}d}}.{ext}"
