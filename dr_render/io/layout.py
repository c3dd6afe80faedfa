"""The on-disk layout of one rendered sequence (docs/FORMAT.md), shared by writer and readers."""

from __future__ import annotations

from pathlib import Path

from ..cameras import VIEWS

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
    "rgb_camera": ("rgb_camera", "png"),
    "rgb_camera_exr": ("rgb_camera_exr", "exr"),
}
# Written after the frames they compare are rendered (flow occlusion needs the neighbour's depth;
# the camera's exposure follows the frames before), and the kinds each is made from. A source
# that is not stored is kept in the sequence's work folder until the sequence is complete.
DERIVED_FROM: dict[str, tuple[str, ...]] = {
    "occlusion_fwd": ("depth", "scene_flow_fwd"),
    "occlusion_bwd": ("depth", "scene_flow_bwd"),
    "rgb_camera": ("rgb_exr",),
    "rgb_camera_exr": ("rgb_exr",),
}
DERIVED_KINDS = tuple(DERIVED_FROM)
# Stored only with camera effects on (the camera modes of io.storage; camera_effects.py).
CAMERA_KINDS = ("rgb_camera", "rgb_camera_exr")


WORK_FOLDER = ".work"  # sources of derived kinds that are not stored, removed once the sequence is complete


class SequenceLayout:
    """Where each file of a sequence lives. ``stored``: the kinds the sequence keeps (default: all
    but the camera images); ``work``: kinds written only to make stored ones from, kept under
    WORK_FOLDER until the sequence is complete; ``precision`` of its float ground truth
    (io.storage)."""

    def __init__(self, root: str | Path, stored: tuple[str, ...] | None = None, work: tuple[str, ...] = (),
                 precision: str = "float32"):
        self.root = Path(root)
        self.stored = tuple(k for k in FILE_KINDS if k not in CAMERA_KINDS) if stored is None else tuple(stored)
        self.work = tuple(work)
        self.precision = precision
        # The sequence's own files (docs/FORMAT.md).
        self.metadata_path, self.cameras_path = self.root / "metadata.json", self.root / "cameras.json"
        self.topdown_path, self.log_path = self.root / "topdown.png", self.root / "render.log"
        self.work_root = self.root / WORK_FOLDER

    def path(self, view: str, kind: str, frame: int) -> Path:
        folder, ext = FILE_KINDS[kind]
        base = self.work_root if kind in self.work else self.root
        return base / view / folder / f"{frame:0{FRAME_DIGITS}d}.{ext}"

    def kinds_for_frame(self, frame: int, n_frames: int, derived: bool = True) -> list[str]:
        """Files a frame has: forward kinds (``*_fwd``) stop one frame before the end, backward
        kinds start one frame after the beginning (they would point at frames not in the
        sequence). ``derived=True``: every stored kind; ``derived=False``: what rendering writes
        (the stored kinds not made after rendering, and the work kinds)."""
        kinds = self.stored if derived else [k for k in FILE_KINDS if (k in self.stored and k not in DERIVED_KINDS)
                                             or k in self.work]
        return [kind for kind in FILE_KINDS if kind in kinds
                and not (kind.endswith("_fwd") and frame == n_frames - 1)
                and not (kind.endswith("_bwd") and frame == 0)]

    def frame_files(self, frame: int, n_frames: int, derived: bool = True) -> list[Path]:
        return [self.path(view, kind, frame) for view in VIEWS
                for kind in self.kinds_for_frame(frame, n_frames, derived)]

    def frame_complete(self, frame: int, n_frames: int, derived: bool = True) -> bool:
        """Every file of the frame is there and looks whole (``looks_whole``): a damaged one
        makes the frame count as not done, so a rerun renders it again."""
        return all(looks_whole(p) for p in self.frame_files(frame, n_frames, derived))

    def frame_rendered(self, frame: int, n_frames: int) -> bool:
        """Nothing of the frame needs rendering again: its stored rendered kinds are whole, and so
        is each work kind, unless everything made from it is already whole at this frame (the
        work folder is gone once a sequence is done)."""
        kinds = self.kinds_for_frame(frame, n_frames)
        if not all(looks_whole(self.path(v, k, frame)) for v in VIEWS for k in kinds if k not in DERIVED_KINDS):
            return False
        for work in self.kinds_for_frame(frame, n_frames, derived=False):
            if work not in self.work:
                continue
            made = [d for d in kinds if work in DERIVED_FROM.get(d, ())]
            for view in VIEWS:
                if not looks_whole(self.path(view, work, frame)) and not all(
                        looks_whole(self.path(view, d, frame)) for d in made):
                    return False
        return True

    @staticmethod
    def relative_pattern(kind: str) -> str:
        folder, ext = FILE_KINDS[kind]
        return f"{{view}}/{folder}/{{frame:0{FRAME_DIGITS}d}}.{ext}"


# What the first bytes of each file kind are, and what its last bytes must hold.
_PNG_SIGNATURE, _EXR_MAGIC, _ZIP_END = b"\x89PNG\r\n\x1a\n", b"\x76\x2f\x31\x01", b"PK\x05\x06"


def looks_whole(path: Path) -> bool:
    """A cheap check (a few bytes read) that ``path`` is a whole file of its kind: PNG signature
    and closing IEND chunk, EXR magic number, or a zip's (NPZ's) end record. Catches missing,
    truncated and overwritten files; ``dr-render validate`` reads every file in full."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(8)
            fh.seek(max(size - 64, 0))
            tail = fh.read()
    except OSError:
        return False
    if path.suffix == ".png":
        return head == _PNG_SIGNATURE and b"IEND" in tail[-12:]
    if path.suffix == ".exr":
        return head[:4] == _EXR_MAGIC and size > 64
    if path.suffix == ".npz":
        return head[:2] == b"PK" and _ZIP_END in tail
    return size > 0
