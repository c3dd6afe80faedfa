"""Videos written with what the installed OpenCV can encode, chosen by the file's suffix.

OpenCV's wheels carry FFmpeg without an H.264 encoder, so a browser-playable video is WebM with
VP8 (Chrome, Firefox, Edge and Safari 14.1+ play it); ``.mp4`` is MPEG-4 Part 2 (``mp4v``: VLC
and FFmpeg play it, browsers do not) and ``.avi`` Motion JPEG."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path

import cv2
import numpy as np

from ..errors import DrRenderError
from .files import atomic_write

CODECS = {".webm": ("VP80", "WebM, VP8"), ".mp4": ("mp4v", "MP4, MPEG-4 Part 2"), ".avi": ("MJPG", "AVI, Motion JPEG")}


class VideoError(DrRenderError):
    pass


def codec_for(path: Path) -> tuple[str, str]:
    """(FourCC, description) for the file's suffix; an unknown suffix names the known ones."""
    try:
        return CODECS[path.suffix.lower()]
    except KeyError:
        raise VideoError(f"{path}: cannot write {path.suffix or 'a file without a suffix'} videos; "
                         f"name a {', '.join(CODECS)} file") from None


@contextlib.contextmanager
def _stderr_silenced() -> Iterator[None]:
    """FFmpeg inside OpenCV prints that a WebM has no codec tags ("tag ... is not supported") on
    every open, in C, whatever OpenCV's log level: hide it while the writer opens."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: float) -> int:
    """Encode (H, W, 3) uint8 RGB frames of one size into ``path`` atomically; the frame count."""
    path = Path(path)
    fourcc, what = codec_for(path)
    count = 0

    def write(tmp: Path) -> None:
        nonlocal count
        writer = None
        try:
            for frame in frames:
                if writer is None:
                    with _stderr_silenced():
                        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*fourcc), fps, frame.shape[1::-1])
                    if not writer.isOpened():
                        raise VideoError(f"{path}: this OpenCV cannot encode {what}; try another suffix "
                                         f"({', '.join(CODECS)})")
                writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
                count += 1
        finally:
            if writer is not None:
                writer.release()
        if count == 0:
            raise VideoError(f"{path}: no frames to write")

    atomic_write(path, write)
    return count
