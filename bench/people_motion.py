"""How varied and how clean the people's motion is (the figures in docs/PEOPLE.md). Over seeded
people, each in the walking style and pace they are drawn with, walking a straight line: the
spread of stride length, cadence and arm swing, measured from the skinned vertices
(dr_render.motion_metrics). Over the same seeds cast into one room as the CLI casts them: the
share of time walking, standing, acting and sitting, and foot sliding per step (median and
95th percentile).

Usage: .venv/bin/python bench/people_motion.py [--people 100] [--frames 300] [--scene frl_apartment_0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dr_render.assembly import assemble, frame_times, locomotion
from dr_render.assembly.people import clothing, gait, human_body
from dr_render.assembly.actors import PACE_RANGE, build_person, posed_vertices
from dr_render.motion_metrics import measure_gait, walking_frames
from dr_render.spec import load_spec

STANDING_MPS = 0.1


def _spread(values: list[float], unit: str) -> str:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    p5, p50, p95 = np.percentile(v, [5, 50, 95])
    return f"p5 {p5:.2f}  median {p50:.2f}  p95 {p95:.2f} {unit}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--people", type=int, default=100)
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--scene", default="frl_apartment_0")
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
        straight = measure_gait(body.mesh.vertices, posed_vertices(body, show.rotations, show.root),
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
    shares = {"walking": 0, "standing": 0, "acting": 0}
    started = time.perf_counter()
    for seed in range(args.people):
        actor, _, record, _ = build_person(np.random.default_rng(seed), "person_1", 1, room.occupancy, times, None)
        walking = walking_frames(times, record["acts"])
        slides += list(measure_gait(actor.rest.vertices, actor.vertex_frames, walking, fps).slide_m)
        speed = np.linalg.norm(np.gradient(actor.root_path[:, :2], axis=0), axis=1) * fps
        acting = ~walking_frames(times, record["acts"], 0.0)
        still = (speed < STANDING_MPS) & ~acting
        shares["acting"] += int(acting.sum())
        shares["standing"] += int(still.sum())
        shares["walking"] += int((~still & ~acting).sum())
    total = sum(shares.values())
    print(f"the same seeds cast into {args.scene} ({time.perf_counter() - started:.0f} s)")
    print("time           " + "  ".join(f"{k} {100 * v / total:.1f}%" for k, v in shares.items())
          + "  sitting 0% (people do not sit yet)")
    s = np.asarray(slides)
    print(f"foot sliding   median {100 * np.median(s):.2f} cm  p95 {100 * np.percentile(s, 95):.2f} cm per step "
          f"({len(s)} steps)")


if __name__ == "__main__":
    main()
