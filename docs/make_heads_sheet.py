"""Render docs/heads_sheet.jpg: close-ups of stock people's heads, each from the front with the eyes
open, from the side, and from the front at the person's first blink (lids closed) or, for people who
smile or talk first, at that moment. The room keeps its shell and loses its furniture, as on the
people sheet.

Usage: .venv/bin/python docs/make_heads_sheet.py [--scene apartment_0] [--people 12] [--size 640x360]
       [--samples 24] [--out docs/heads_sheet.jpg]
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from dr_render.cameras import Intrinsics, look_at
from dr_render.settings import parse_resolution
from make_people_sheet import SHELL, facing, person_in_room, render_tiles, sheet_arguments

HFOV_DEG = 30.0
DISTANCE_M = 0.75  # of the camera from the head's centre
FRAMES = 150


def _head_centre(vertices: np.ndarray) -> np.ndarray:
    top = vertices[:, 2].max()
    head = vertices[vertices[:, 2] > top - 0.24]
    return np.array([*np.median(head[:, :2], axis=0), top - 0.12])


def _moment(record: dict) -> tuple[int, str]:
    """The middle of the person's first smile or word away from a blink, else the first blink."""
    shown = [((a + b) // 2, e["name"]) for e in record["expressions"][1:] if e["name"] in ("smile", "talk")
             for a, b in [e["frames"]]]
    shown = [(f, name) for f, name in shown if all(abs(f - k) > 5 for k in record["blinks"])]
    blinks = [(f, "blink") for f in record["blinks"]]
    return min(shown) if shown else min(blinks) if blinks else (FRAMES - 1, "rest")


def _tiles(scene_name: str, seed: int, width: int, height: int, samples: int) -> list[np.ndarray]:
    room, actor, materials, record, _ = person_in_room(scene_name, seed, FRAMES, False)
    room = replace(room, objects=tuple(o for o in room.objects if o.category in SHELL), places=())
    open_frame = next(f for f in range(FRAMES) if all(abs(f - b) > 8 for b in record["blinks"]))
    moment, shows = _moment(record)
    frames = [open_frame, open_frame, moment]
    cams = []
    for k, frame in enumerate(frames):
        ahead = facing(actor, frame, False)
        angle = np.pi / 2 if k == 1 else 0.0
        c, s = np.cos(angle), np.sin(angle)
        direction = np.array([c * ahead[0] - s * ahead[1], s * ahead[0] + c * ahead[1], 0.0])
        centre = _head_centre(actor.vertex_frames[frame + 1])
        cams.append(look_at(centre + DISTANCE_M * direction, centre))
    tiles = render_tiles(room, actor, materials, frames, cams, Intrinsics.from_hfov(width, height, HFOV_DEG), samples)
    for tile, view in zip(tiles, ("front", "side", f"front, {shows} (frame {moment})")):
        cv2.putText(tile, f"seed {seed} {view}: {record['hair']['style']}", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return tiles


def main() -> None:
    args = sheet_arguments(__doc__, "heads_sheet.jpg").parse_args()
    width, height = parse_resolution(args.size)
    rows = []
    for k in range(args.people):
        rows.append(np.concatenate(_tiles(args.scene, args.first_seed + k, width, height, args.samples), axis=1))
        print(f"head {k + 1}/{args.people} done", flush=True)
    cv2.imwrite(str(args.out), np.concatenate(rows, axis=0))
    print(args.out)


if __name__ == "__main__":
    main()
