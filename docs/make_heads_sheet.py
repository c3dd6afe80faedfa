"""Render docs/heads_sheet.png: close-ups of stock people's heads, each from the front with the eyes
open, from the side, and from the front at the person's first blink (lids closed) or, for people who
smile or talk first, at that moment. The room keeps its shell and loses its furniture, as on the
people sheet.

Usage: .venv/bin/python docs/make_heads_sheet.py [--scene apartment_0] [--people 12] [--size 640x360]
       [--samples 24] [--out docs/heads_sheet.png]
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from dr_render.cameras import Intrinsics, StereoCameraPath, look_at
from dr_render.io.sequence import Sequence
from dr_render.pipeline import SequencePlan, render_sequence
from dr_render.settings import parse_resolution, settings_for
from make_people_sheet import FPS, SHELL, _heading, _person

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
    room, actor, materials, record, _ = _person(scene_name, seed, FRAMES, False)
    room = replace(room, objects=tuple(o for o in room.objects if o.category in SHELL), places=())
    open_frame = next(f for f in range(FRAMES) if all(abs(f - b) > 8 for b in record["blinks"]))
    moment, shows = _moment(record)
    frames = [open_frame, open_frame, moment]
    cams = []
    for k, frame in enumerate(frames):
        heading = _heading(actor, frame, False)
        angle = np.pi / 2 if k == 1 else 0.0
        c, s = np.cos(angle), np.sin(angle)
        direction = np.array([c * heading[0] - s * heading[1], s * heading[0] + c * heading[1], 0.0])
        centre = _head_centre(actor.vertex_frames[frame + 1])
        cams.append(look_at(centre + DISTANCE_M * direction, centre))
    picked = [f + 1 for f in [frames[0], *frames, frames[-1]]]  # the path's frames -1 .. n, one per tile
    scene = replace(room, n_frames=len(frames), materials={**room.materials, **{m.name: m for m in materials}},
                    actors=(replace(actor, vertex_frames=actor.vertex_frames[picked], root_path=actor.root_path[picked]),))
    path = StereoCameraPath(Intrinsics.from_hfov(width, height, HFOV_DEG), 0.1, FPS, np.stack([cams[0], *cams, cams[-1]]))
    settings = settings_for("preview", width=width, height=height, n_frames=len(frames), samples=samples,
                            camera_effects="clean", store="stereo")
    with tempfile.TemporaryDirectory() as out:
        render_sequence(SequencePlan(scene, path, {"scene": scene.params, "camera": {}, "n_actors": 1}), settings, out,
                        progress=False)
        sequence = Sequence(out)
        tiles = [cv2.cvtColor(sequence.load("left", "rgb_png", k), cv2.COLOR_RGB2BGR) for k in range(len(frames))]
    for tile, view in zip(tiles, ("front", "side", f"front, {shows} (frame {moment})")):
        cv2.putText(tile, f"seed {seed} {view}: {record['outfit']['head']}", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return tiles


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scene", default="apartment_0")
    parser.add_argument("--people", type=int, default=12)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--samples", type=int, default=24)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "heads_sheet.png")
    args = parser.parse_args()
    width, height = parse_resolution(args.size)
    rows = []
    for k in range(args.people):
        rows.append(np.concatenate(_tiles(args.scene, args.first_seed + k, width, height, args.samples), axis=1))
        print(f"head {k + 1}/{args.people} done", flush=True)
    cv2.imwrite(str(args.out), np.concatenate(rows, axis=0))
    print(args.out)


if __name__ == "__main__":
    main()
