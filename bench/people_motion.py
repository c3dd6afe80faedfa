"""How varied and how clean the people's motion is (the figures in docs/PEOPLE.md). Over seeded
people, each in the walking style and pace they are drawn with, walking a straight line: the
spread of stride length, cadence and arm swing, measured from the skinned vertices
(dr_render.motion_metrics). Over the same seeds cast into one room as the CLI casts them: the
share of time walking, standing, acting and sitting (the top of the head more than an eighth
of the stature below its standing height), and foot sliding per step (median and 95th
percentile). Over the scenes whose specs have sofas or armchairs, at ``--seeds`` seeds, as
planned for rendering (assembly and camera path): the share of sequences with a seat in view
(its centre inside the left image in some frame) that show someone sitting down or standing
up (the change inside the sequence, the person inside the image).

Usage: .venv/bin/python bench/people_motion.py [--people 100] [--frames 300] [--scene frl_apartment_0] [--seeds 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dr_render.assembly import assemble, frame_times, locomotion
from dr_render.assembly.people import clothing, gait, human_body
from dr_render.assembly.actors import PACE_RANGE, build_person, posed_vertices
from dr_render.cameras import invert_rigid, project
from dr_render.motion_metrics import measure_gait, walking_frames
from dr_render.pipeline import plan_sequence
from dr_render.settings import settings_for
from dr_render.spec import known_scenes, load_spec

STANDING_MPS = 0.1


def _spread(values: list[float], unit: str) -> str:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    p5, p50, p95 = np.percentile(v, [5, 50, 95])
    return f"p5 {p5:.2f}  median {p50:.2f}  p95 {p95:.2f} {unit}"


def seated(vertex_frames: np.ndarray) -> np.ndarray:
    """Frames in which a person sits: the top of the head an eighth of the stature below its
    highest (standing) height."""
    top = vertex_frames[:, :, 2].max(axis=1)
    return top < 0.88 * top.max()


def in_view(points: np.ndarray, plan, frame: int) -> np.ndarray:
    """Whether world points (N, 3) project inside the left image of ``frame`` (in front of the camera)."""
    k = plan.path.intrinsics
    K = np.array([[k.fx, 0, k.cx], [0, k.fy, k.cy], [0, 0, 1]])
    uv, z = project(points, K, invert_rigid(plan.path.cam2world("left", frame)))
    return (z > 0.1) & (uv[:, 0] >= 0) & (uv[:, 0] < k.width) & (uv[:, 1] >= 0) & (uv[:, 1] < k.height)


def seat_sequences(seeds: int, frames: int) -> None:
    """The share of sequences with a seat in view that show someone sitting down or getting up."""
    settings = settings_for("preview", n_frames=frames)
    with_seat = showing = 0
    started = time.perf_counter()
    for name in known_scenes():
        spec = load_spec(name)
        if not {"sofa", "armchair"} & {*spec.furniture, *(spec.annex.furniture if spec.annex else ())}:
            continue
        for seed in range(seeds):
            plan = plan_sequence(name, seed, settings)
            seats = np.array([[*(s.box[:2] + s.box[2:]) / 2, 0.5] for s in plan.scene.places
                              if s.use == "sit"]).reshape(-1, 3)
            if not len(seats) or not any(in_view(seats, plan, f).any() for f in range(frames)):
                continue
            with_seat += 1
            for actor in plan.scene.actors:
                sits = seated(actor.vertex_frames[1:-1])
                changes = np.flatnonzero(np.diff(sits.astype(int)) != 0)
                if any(in_view(actor.vertex_frames[1 + f].mean(axis=0, keepdims=True), plan, f)[0] for f in changes):
                    showing += 1
                    break
    print(f"sequences with a seat in view ({time.perf_counter() - started:.0f} s): {with_seat}, of which "
          f"{showing} ({100 * showing / max(with_seat, 1):.0f}%) show someone sitting down or getting up")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--people", type=int, default=100)
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--scene", default="frl_apartment_0")
    p.add_argument("--seeds", type=int, default=3, help="seeds per scene with seats, for the sitting share")
    args = p.parse_args()
    fps = 30.0
    times = frame_times(args.frames, fps)
    strides, cadences, swings = [], [], []
    started = time.perf_counter()
    for seed in range(args.people):
        rng = np.random.default_rng(seed)
        params = human_body.sample_shape_params(rng)
        body = clothing.dress(human_body.build_shape(params), clothing.sample_outfit(rng, params))
        style, pace = gait.sample_gait_style(rng), float(rng.uniform(*PACE_RANGE))
        show = locomotion.walk_only(body.skeleton, style, pace, times, fps)
        straight = measure_gait(body.mesh.vertices, posed_vertices(body, show.rotations, show.root, fps),
                                np.arange(len(times)) > fps, fps)  # after the first second
        strides.append(np.median(straight.stride_m))
        cadences.append(np.median(straight.cadence_spm))
        swings.append(straight.arm_swing_m)
    print(f"{args.people} people walking a straight line for {args.frames} frames "
          f"({time.perf_counter() - started:.0f} s)")
    print(f"stride length  {_spread(strides, 'm')}")
    print(f"cadence        {_spread(cadences, 'steps/min')}")
    print(f"arm swing      {_spread(swings, 'm')} (fore-aft range of the hands)")

    room = assemble(load_spec(args.scene), 0, 2, fps, n_actors=0)
    slides = []
    shares = {"walking": 0, "standing": 0, "acting": 0, "sitting": 0}
    started = time.perf_counter()
    for seed in range(args.people):
        actor, _, record, _ = build_person(np.random.default_rng(seed), "person_1", 1, room.occupancy, times, None,
                                           places=room.places)
        walking = walking_frames(times, record["acts"])
        slides += list(measure_gait(actor.rest.vertices, actor.vertex_frames, walking, fps).slide_m)
        speed = np.linalg.norm(np.gradient(actor.root_path[:, :2], axis=0), axis=1) * fps
        sitting = seated(actor.vertex_frames)
        acting = ~walking_frames(times, record["acts"], 0.0) & ~sitting
        still = (speed < STANDING_MPS) & ~acting & ~sitting
        shares["acting"] += int(acting.sum())
        shares["sitting"] += int(sitting.sum())
        shares["standing"] += int(still.sum())
        shares["walking"] += int((~still & ~acting & ~sitting).sum())
    total = sum(shares.values())
    print(f"the same seeds cast into {args.scene} ({time.perf_counter() - started:.0f} s)")
    print("time           " + "  ".join(f"{k} {100 * v / total:.1f}%" for k, v in shares.items()))
    s = np.asarray(slides)
    print(f"foot sliding   median {100 * np.median(s):.2f} cm  p95 {100 * np.percentile(s, 95):.2f} cm per step "
          f"({len(s)} steps)")
    seat_sequences(args.seeds, args.frames)


if __name__ == "__main__":
    main()
