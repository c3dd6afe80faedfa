"""Render docs/contact_sheet.jpg: one frame of every named scene at two seeds.

Usage: .venv/bin/python docs/make_contact_sheet.py [--seeds 0 1] [--size 240x135]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from dr_render.pipeline import plan_sequence, render_sequence
from dr_render.io.sequence import Sequence
from dr_render.settings import parse_resolution, settings_for
from dr_render.spec import known_scenes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--size", default="240x135")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "contact_sheet.jpg")
    args = parser.parse_args()
    width, height = parse_resolution(args.size)
    settings = settings_for("preview", width=width, height=height, n_frames=1)
    rows = []
    for name in known_scenes():
        tiles = []
        for seed in args.seeds:
            with tempfile.TemporaryDirectory() as out:
                render_sequence(plan_sequence(name, seed, settings), settings, out, progress=False)
                tile = cv2.cvtColor(Sequence(out).load("left", "rgb_png", 0), cv2.COLOR_RGB2BGR)
            cv2.putText(tile, f"{name} seed {seed}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1,
                        cv2.LINE_AA)
            tiles.append(tile)
        rows.append(np.concatenate(tiles, axis=1))
    pairs = [np.concatenate(rows[i:i + 2], axis=1) if i + 1 < len(rows) else
             np.concatenate([rows[i], np.zeros_like(rows[i])], axis=1) for i in range(0, len(rows), 2)]
    cv2.imwrite(str(args.out), np.concatenate(pairs, axis=0), [cv2.IMWRITE_JPEG_QUALITY, 90])
    print(args.out)


if __name__ == "__main__":
    main()
