"""Render docs/people_sheet.jpg: stock people in their outfits, each from the front, the side and
the back while walking, and (last column) a moment of their own performance: sitting where the
person visits a seat, else later in the walk. The room keeps its shell (floor, walls, windows,
lights) and loses its furniture, so that nothing stands between the camera and the person.

Usage: .venv/bin/python docs/make_people_sheet.py [--scene apartment_0] [--people 12] [--size 640x360]
       [--samples 24] [--out docs/people_sheet.jpg]
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from dr_render.assembly import assemble, frame_times
from dr_render.assembly.actors import plan_person
from dr_render.cameras import Intrinsics, StereoCameraPath, look_at
from dr_render.io.sequence import Sequence
from dr_render.pipeline import SequencePlan, render_sequence
from dr_render.seeding import rng_for
from dr_render.settings import parse_resolution, settings_for
from dr_render.spec import load_spec

SHELL = {"floor", "wall", "ceiling", "window", "door", "light_fixture", "curtain", "radiator", "picture"}
DISTANCE_M = 2.8  # of the camera from the person, at most (less where a wall is nearer)
HFOV_DEG = 70.0  # wide enough that a standing person fits the frame from 1.8 m
WALKING_ANGLES = (0.0, np.pi / 2, np.pi, np.pi / 4)  # front, side, back, three-quarter
SEATED_ANGLES = (0.0, -np.pi / 4, np.pi / 4, 0.0)  # a sitter's back is to the seat: front, both quarters, closer
SEATED = ("sofa", "armchair")  # the furniture a sitter needs kept
FPS = 30.0


def person_in_room(scene_name: str, seed: int, frames: int, sitting: bool):
    """The room and one person in it; when ``sitting``, the first (room, person) try from
    ``seed`` whose person sits down."""
    times = frame_times(frames, FPS)
    for attempt in range(150 if sitting else 1):
        room = assemble(load_spec(scene_name), seed + 100 * (attempt // 15), frames, FPS, n_actors=0)
        rng = rng_for(seed + 1000 * attempt, "people-sheet")
        centre = np.mean(room.room_bounds, axis=0)[:2]
        planned, materials, record, _ = plan_person(rng, "person_1", len(room.objects) + 1, room.occupancy, times,
                                                    None if sitting else centre, places=room.places if sitting else ())
        sat = [a for a in record["acts"] if a["clip"].startswith("sit on")]
        if not sitting or sat:  # posed only once found: posing is most of a person's cost
            return room, planned.actor(), materials, record, sat
    raise RuntimeError(f"{scene_name} seed {seed}: nobody sat down in 150 tries")


def facing(actor, frame: int, seated: bool) -> np.ndarray:
    """The horizontal way the person faces: a walker's way ahead, a sitter's from the seat to the feet."""
    if seated:
        vertices = actor.vertex_frames[frame + 1]
        feet = vertices[vertices[:, 2] < np.percentile(vertices[:, 2], 3)]
        ahead = feet[:, :2].mean(axis=0) - vertices[:, :2].mean(axis=0)
    else:
        ahead = (actor.root_path[min(frame + 6, len(actor.root_path) - 1)] - actor.root_path[max(frame - 4, 0)])[:2]
    return ahead / np.linalg.norm(ahead) if np.linalg.norm(ahead) > 1e-3 else np.array([1.0, 0.0])


def _camera(room, vertices: np.ndarray, heading: np.ndarray, angle: float, close: bool) -> np.ndarray:
    """A camera ``angle`` round from the body's front at the furthest distance the room allows
    (trying directions up to 75 degrees either side before coming nearer) with nothing but
    floor between it and the person's last 0.7 m, aimed at the body's middle; where the room has
    no such place (a person facing a near wall), the place that comes closest to it (the sheet
    showed a wall for such a person: the last place tried, inside it)."""
    tall = vertices[:, 2].max()
    at = np.array([*vertices[:, :2].mean(axis=0), 0.5 * tall])
    (x0, y0, _), (x1, y1, _) = room.room_bounds
    best, best_score = None, -np.inf
    for distance in np.linspace(1.6 if close else DISTANCE_M, 1.2 if close else 1.8, 5):
        for turn in np.radians([0, 15, -15, 30, -30, 45, -45, 60, -60, 75, -75]):
            c, s = np.cos(angle + turn), np.sin(angle + turn)
            direction = np.array([c * heading[0] - s * heading[1], s * heading[0] + c * heading[1], 0.0])
            eye = at + direction * distance + [0, 0, 1.15 - 0.5 * tall]
            if not (x0 + 0.3 < eye[0] < x1 - 0.3 and y0 + 0.3 < eye[1] < y1 - 0.3):
                continue
            sight = eye[:2] + np.linspace(0.0, 1.0 - 0.7 / distance, 12)[:, None] * (at[:2] - eye[:2])
            score = min(room.occupancy.clearance_at(eye[None, :2])[0] / 0.35,
                        room.occupancy.clearance_at(sight).min() / 0.05)  # 1: room round it, no wall in between
            if score >= 1.0:
                return look_at(eye, at)
            if score > best_score:
                best, best_score = eye, score
    return look_at(best if best is not None else eye, at)  # nothing inside the room: as asked


def _tiles(scene_name: str, seed: int, width: int, height: int, samples: int, sitting: bool) -> list[np.ndarray]:
    """Left-view tiles of one person: front, side and back at the walk's first frame, and a
    fourth look (seated when ``sitting``)."""
    frames = 240 if sitting else 4
    room, actor, materials, record, sat = person_in_room(scene_name, seed, frames, sitting)
    keep = SHELL | (set(SEATED) if sitting else set())
    room = replace(room, objects=tuple(o for o in room.objects if o.category in keep), places=())
    moments = [0, 0, 0, 3]
    if sat:
        seated = int(round((0.5 * (sat[0]["start_s"] + sat[0]["end_s"])) * FPS))
        moments = [seated] * 4
    cams = [_camera(room, actor.vertex_frames[frame + 1], facing(actor, frame, bool(sat)), angle, sat and k == 3)
            for k, (frame, angle) in enumerate(zip(moments, SEATED_ANGLES if sat else WALKING_ANGLES))]
    tiles = render_tiles(room, actor, materials, moments, cams, Intrinsics.from_hfov(width, height, HFOV_DEG), samples)
    outfit = ", ".join(g["type"] for g in record["outfit"]["garments"])
    views = ("seated front", "seated, right", "seated, left", "seated, close") if sat else \
        ("front", "side", "back", "three-quarter")
    for tile, view in zip(tiles, views):
        cv2.putText(tile, f"seed {seed} {view}: {outfit}", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1,
                    cv2.LINE_AA)
    return tiles


def render_tiles(room, actor, materials, frames: list[int], cams: list[np.ndarray], intrinsics: Intrinsics,
                 samples: int) -> list[np.ndarray]:
    """Left-view images (BGR) of ``actor`` in ``room`` at its ``frames``, each through its own
    camera (world-to-camera ``cams``)."""
    # The renderer renders every frame of the path: one per tile, each with its own camera.
    picked = [f + 1 for f in [frames[0], *frames, frames[-1]]]  # the path's frames -1 .. n, one per tile
    shown = replace(actor, vertex_frames=actor.vertex_frames[picked], root_path=actor.root_path[picked])
    scene = replace(room, n_frames=len(frames), materials={**room.materials, **{m.name: m for m in materials}},
                    actors=(shown,))
    path = StereoCameraPath(intrinsics, 0.1, FPS, np.stack([cams[0], *cams, cams[-1]]))
    settings = settings_for("preview", width=intrinsics.width, height=intrinsics.height, n_frames=len(frames),
                            samples=samples, camera_effects="clean", store="stereo")
    with tempfile.TemporaryDirectory() as out:
        render_sequence(SequencePlan(scene, path, {"scene": scene.params, "camera": {}, "n_actors": 1}), settings, out,
                        progress=False)
        sequence = Sequence(out)
        return [cv2.cvtColor(sequence.load("left", "rgb_png", k), cv2.COLOR_RGB2BGR) for k in range(len(frames))]


def sheet_arguments(description: str, out: str) -> argparse.ArgumentParser:
    """The options every sheet of people takes (``out``: its file name under docs/)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--scene", default="apartment_0")
    parser.add_argument("--people", type=int, default=12)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--samples", type=int, default=24)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / out)
    return parser


def main() -> None:
    parser = sheet_arguments(__doc__, "people_sheet.jpg")
    parser.add_argument("--sitting-every", type=int, default=3, help="every Nth person is filmed sitting too")
    args = parser.parse_args()
    width, height = parse_resolution(args.size)
    rows = []
    for k in range(args.people):
        seed = args.first_seed + k
        sitting = args.sitting_every > 0 and k % args.sitting_every == args.sitting_every - 1
        rows.append(np.concatenate(_tiles(args.scene, seed, width, height, args.samples, sitting), axis=1))
        print(f"person {k + 1}/{args.people} done", flush=True)
    cv2.imwrite(str(args.out), np.concatenate(rows, axis=0), [cv2.IMWRITE_JPEG_QUALITY, 88])  # a PNG: 14 MB
    print(args.out)


if __name__ == "__main__":
    main()
