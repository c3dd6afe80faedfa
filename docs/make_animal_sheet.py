"""Render docs/animal_sheet.jpg: every animal category walking through a room as the sequence's
left camera frames it, the artist model (0 A.D.'s, where it has the category) beside the
procedural one, and a strip of one artist animal walking.

Usage: .venv/bin/python docs/make_animal_sheet.py [--scene room_0] [--seed 2] [--size 640x360]
       [--strip horse]
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from dr_render.assembly.animals import procedural, artist
from dr_render.assembly import assemble, frame_times
from dr_render.assembly.actors import sample_walk_loop
from dr_render.assembly.locomotion import NoRoomError
from dr_render.pipeline import SequencePlan, render_sequence
from dr_render.seeding import rng_for
from dr_render.io.sequence import Sequence
from dr_render.settings import parse_resolution, settings_for
from dr_render.spec import load_spec
from dr_render.trajectory import sample_rig_path


VISIBLE_SHARE = 0.004  # of a tile's pixels: an animal showing less is hidden (behind furniture, out of frame)


def tiles(scene_name: str, seed: int, category: str, source: str, width: int, height: int,
          frames: int = 1, tries: int = 4) -> list[np.ndarray]:
    """``frames`` left-view frames (every 8th of the sequence) of one animal of ``category``
    from ``source`` ("0ad" or "procedural") walking through the room: of the first ``tries``
    room seeds from ``seed`` whose floor has room for its loop, the first in which the animal
    shows on at least ``VISIBLE_SHARE`` of the first frame (else the one it shows most in)."""
    best: tuple[float, list[np.ndarray]] | None = None
    room_seed = seed
    for _ in range(tries):
        room_seed, images, shown = _render_tile(scene_name, seed, room_seed, category, source, width, height, frames)
        if best is None or shown > best[0]:
            best = (shown, images)
        if shown >= VISIBLE_SHARE:
            break
        room_seed += 1
    for image in best[1]:
        cv2.putText(image, f"{category} ({source})", (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2,
                    cv2.LINE_AA)
    return best[1]


def _render_tile(scene_name: str, seed: int, first_room_seed: int, category: str, source: str, width: int,
                 height: int, frames: int) -> tuple[int, list[np.ndarray], float]:
    """The room seed used, the frames rendered, and the share of the first frame the animal covers."""
    settings = settings_for("preview", width=width, height=height, n_frames=8 * (frames - 1) + 1, samples=24,
                            trajectory="static")
    size = procedural.CATEGORIES[category].length_m[1]
    for room_seed in range(first_room_seed, first_room_seed + 10):  # the first seed with room for the loop
        room = assemble(load_spec(scene_name), room_seed, settings.n_frames, settings.fps, n_actors=0)
        rng = rng_for(seed, f"sheet-{category}")
        try:
            loop = sample_walk_loop(room.occupancy, rng, clearance_m=max(0.4, 0.75 * size))
            break
        except NoRoomError:
            continue
    else:
        raise NoRoomError(f"{scene_name}: no seed from {first_room_seed} has room for a {category}")
    times = frame_times(settings.n_frames, settings.fps)
    if source == "0ad":
        actor, materials, _, _ = artist.build_actor(category, rng, category, len(room.objects) + 1, times, loop)
    else:
        actor, materials, _ = procedural.build_animal_actor(category, rng, category, len(room.objects) + 1, times, loop)
    scene = replace(room, actors=(actor,), materials={**room.materials, **{m.name: m for m in materials}})
    path, camera = sample_rig_path(scene, room_seed, width, height, settings.trajectory)
    with tempfile.TemporaryDirectory() as out:
        render_sequence(SequencePlan(scene, path, {"scene": scene.params, "camera": camera, "n_actors": 1}),
                        settings, out, progress=False)
        sequence = Sequence(out)
        images = [cv2.cvtColor(sequence.load("left", "rgb_png", k), cv2.COLOR_RGB2BGR)
                  for k in range(0, settings.n_frames, 8)]
        shown = float((sequence.load("left", "instance", 0) == actor.instance_id).mean())
    return room_seed, images, shown


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scene", default="room_0")
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--strip", default="horse", help="the category whose artist model walks along the last row")
    parser.add_argument("--categories", nargs="+", default=list(procedural.CATEGORIES))
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "animal_sheet.jpg")
    args = parser.parse_args()
    width, height = parse_resolution(args.size)
    blank = np.zeros((height, width, 3), np.uint8)
    rows = []
    for category in args.categories:
        model = tiles(args.scene, args.seed, category, "0ad", width, height)[0] if category in artist.categories() \
            else blank
        rows.append(np.concatenate([model, tiles(args.scene, args.seed, category, "procedural", width, height)[0]], 1))
    if args.strip in artist.categories():
        strip = tiles(args.scene, args.seed, args.strip, "0ad", width // 2, height // 2, frames=4)
        rows.append(np.concatenate(strip, axis=1))
    cv2.imwrite(str(args.out), np.concatenate(rows, axis=0), [cv2.IMWRITE_JPEG_QUALITY, 85])
    print(args.out)


if __name__ == "__main__":
    main()
