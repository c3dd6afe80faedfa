"""Render docs/hood_strip.jpg: two of the people sheet's hoodie wearers (apartment_0, sheet seeds 0
and 6) from behind, the side and three-quarters behind, framed on the upper back, where the hood
lies (docs/PEOPLE.md, "Clothes").

Usage: .venv/bin/python docs/make_hood_strip.py [--size 480x270] [--samples 16] [--out docs/hood_strip.jpg]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from dr_render.cameras import Intrinsics, look_at
from dr_render.settings import parse_resolution
from make_people_sheet import SHELL, facing, person_in_room, render_tiles

ANGLES = (np.pi, np.pi / 2, 3 * np.pi / 4)  # behind, side, three-quarters behind


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--size", default="480x270")
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "hood_strip.jpg")
    args = parser.parse_args()
    width, height = parse_resolution(args.size)
    rows = []
    for seed in (0, 6):
        room, actor, materials, _, _ = person_in_room("apartment_0", seed, 4, False)
        room = replace(room, objects=tuple(o for o in room.objects if o.category in SHELL), places=())
        vertices, heading = actor.vertex_frames[1], facing(actor, 0, False)
        at = np.array([*vertices[:, :2].mean(axis=0), vertices[:, 2].max() - 0.4])  # the upper back
        cams = []
        for angle in ANGLES:
            c, s = np.cos(angle), np.sin(angle)
            way = np.array([c * heading[0] - s * heading[1], s * heading[0] + c * heading[1], 0.0])
            cams.append(look_at(at + 1.3 * way + [0.0, 0.0, 0.25], at))
        tiles = render_tiles(room, actor, materials, [0, 0, 0], cams, Intrinsics.from_hfov(width, height, 50.0),
                             args.samples)
        rows.append(np.concatenate(tiles, axis=1))
    cv2.imwrite(str(args.out), np.concatenate(rows, axis=0), [cv2.IMWRITE_JPEG_QUALITY, 85])
    print(args.out)


if __name__ == "__main__":
    main()
