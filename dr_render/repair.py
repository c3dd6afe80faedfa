"""Re-render what validation found damaged: the frames whose files are missing, unreadable or
malformed are removed and rendered again from the sequence's own metadata (assembly and camera
paths are deterministic), so a copied or half-synced dataset can be mended in place."""

from __future__ import annotations

from pathlib import Path

from .pipeline import plan_from_metadata, render_sequence
from .io.sequence import Sequence
from .settings import RenderSettings
from .validate import file_problems


def repair_sequence(root: str | Path) -> list[int]:
    """Frames re-rendered (none when nothing was damaged, or only cameras.json, which the
    render rewrites). A sequence whose metadata cannot be read cannot be re-planned and raises."""
    seq = Sequence(root)
    problems = file_problems(seq)
    if not problems:
        return []
    frames = sorted({frame for frame, _ in problems if frame is not None})
    plan = plan_from_metadata(root)
    settings = RenderSettings(**seq.metadata["settings"])
    for frame in frames:
        for path in seq.layout.frame_files(frame, seq.n_frames, derived=True):
            path.unlink(missing_ok=True)
    render_sequence(plan, settings, root, progress=False)
    return frames
