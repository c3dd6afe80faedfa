"""Render docs/animal_sheet.jpg: every animal category walking through a room, one tile each,
as the sequence's left camera frames it.

Usage: .venv/bin/python docs/make_animal_sheet.py [--scene room_0] [--seed 2] [--size 320x240]
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from dr_render.assembly import animals, assemble, frame_times
from dr_render.assembly.actors import sample_walk_loop
from dr_render.pipeline import SequencePlan, render_sequence
from dr_render.seeding import rng_for
from dr_render.sequence import Sequence
from dr_render.settings import parse_resolution, settings_for
from dr_render.spec import load_spec
from dr_render.trajectory import sample_rig_path


def tile(scene_name: str, seed: int, category: str, width: int, height: int) -> np.ndarray:
    settings = settings_for("preview", width=width, height=height, n_frames=1, samples=24, trajectory="static")
    room = assemble(load_spec(scene_name), seed, settings.n_frames, settings.fps, n_actors=0)
    rng = rng_for(seed, f"sheet-{category}")
    size = animals.CATEGORIES[category].length_m[1]
    loop = sample_walk_loop(room.occupancy, rng, clearance_m=max(0.4, 0.75 * size))
    actor, materials, _ = animals.build_animal_actor(category, rng, category, len(room.objects) + 1,
                                                     frame_times(settings.n_frames, settings.fps), loop)
    scene = replace(room, actors=(actor,), materials={**room.materials, **{m.name: m for m in materials}})
    path, camera = sample_rig_path(scene, seed, width, height, settings.trajectory)
    with tempfile.TemporaryDirectory() as out:
        render_sequence(SequencePlan(scene, path, {"scene": scene.params, "camera": camera, "n_actors": 1}),
                        settings, out, progress=False)
        image = cv2.cvtColor(Sequence(out).load("left", "rgb_png", 0), cv2.COLOR_RGB2BGR)
    cv2.putText(image, category, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
    return image


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scene", default="room_0")
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "animal_sheet.jpg")
    args = parser.parse_args()
    width, height = parse_resolution(args.size)
    tiles = [tile(args.scene, args.seed, c, width, height) for c in animals.CATEGORIES]
    tiles += [np.zeros_like(tiles[0])] * (-len(tiles) % 5)
    rows = [np.concatenate(tiles[i:i + 5], axis=1) for i in range(0, len(tiles), 5)]
    cv2.imwrite(str(args.out), np.concatenate(rows, axis=0), [cv2.IMWRITE_JPEG_QUALITY, 88])
    print(args.out)


if __name__ == "__main__":
    main()
