"""Render docs/people_strip.jpg: the cast of several seeds (top row) and one person's motion
over time (bottom row), as the left camera sees them.

Usage: .venv/bin/python docs/make_people_strip.py [--scene apartment_0] [--seeds 1 2 3 4]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from dr_render.pipeline import plan_sequence, render_sequence
from dr_render.io.sequence import Sequence
from dr_render.settings import settings_for


def left_frames(scene: str, seed: int, width: int, height: int, frames: list[int], actors: int) -> list[np.ndarray]:
    settings = settings_for("preview", width=width, height=height, n_frames=max(frames) + 1, samples=24)
    with tempfile.TemporaryDirectory() as out:
        render_sequence(plan_sequence(scene, seed, settings, n_actors=actors), settings, out, progress=False)
        seq = Sequence(out)
        return [cv2.cvtColor(seq.load("left", "rgb_png", f), cv2.COLOR_RGB2BGR) for f in frames]


def label(tile: np.ndarray, text: str) -> np.ndarray:
    cv2.putText(tile, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return tile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scene", default="apartment_0")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "people_strip.jpg")
    args = parser.parse_args()
    cast = [label(left_frames(args.scene, seed, 480, 270, [0], 3)[0], f"{args.scene} seed {seed}, 3 people")
            for seed in args.seeds]
    steps = [0, 4, 8, 12]
    motion = [label(tile, f"seed {args.seeds[0]}, frame {f}")
              for tile, f in zip(left_frames(args.scene, args.seeds[0], 480, 270, steps, 1), steps)]
    cv2.imwrite(str(args.out), np.concatenate([np.concatenate(cast, axis=1), np.concatenate(motion, axis=1)], axis=0),
                [cv2.IMWRITE_JPEG_QUALITY, 88])
    print(args.out)


if __name__ == "__main__":
    main()
