"""Render a stereo sequence whose camera follows a person's head from 0.85 m (at 640x360 and 40 degrees,
the head and shoulders fill about a fifth of the frame), for `dr-render validate` on hair and faces
close up (docs/PEOPLE.md). The scene, cast and motion are the sequence's own; only the camera path is
replaced (a smoothed follow of the first person's hair, from the front-side), and recorded.

Usage: .venv/bin/python docs/render_head_closeup.py SCENE SEED FRAMES OUT
       then: .venv/bin/dr-render validate OUT
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from dr_render.cameras import Intrinsics, StereoCameraPath, look_at
from dr_render.pipeline import plan_sequence, render_sequence
from dr_render.settings import settings_for

DISTANCE_M, HFOV_DEG, BASELINE_M = 0.85, 40.0, 0.06
SMOOTHING_FRAMES = 9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scene")
    parser.add_argument("seed", type=int)
    parser.add_argument("frames", type=int)
    parser.add_argument("out")
    args = parser.parse_args()
    settings = replace(settings_for("preview"), width=640, height=360, n_frames=args.frames, samples=16,
                       camera_effects="clean")
    plan = plan_sequence(args.scene, args.seed, settings)
    actor = next(a for a in plan.scene.actors if a.category == "person")
    hair = actor.rest.face_material == actor.materials.index(f"{actor.name}_strands")
    strands = np.unique(actor.rest.faces[hair])
    heads = actor.vertex_frames[:, strands].mean(axis=1)
    kernel = np.ones(SMOOTHING_FRAMES) / SMOOTHING_FRAMES
    pad = SMOOTHING_FRAMES // 2
    smooth = np.stack([np.convolve(np.pad(heads[:, k], pad, mode="edge"), kernel, mode="valid") for k in range(3)],
                      axis=1)
    ahead = (actor.root_path[-1] - actor.root_path[0]) * [1.0, 1.0, 0.0]
    ahead /= max(np.linalg.norm(ahead), 1e-6)
    side = np.array([-ahead[1], ahead[0], 0.0])
    direction = (side + ahead) / np.linalg.norm(side + ahead)
    cams = np.stack([look_at(h + DISTANCE_M * direction + [0.0, 0.0, 0.05], h) for h in smooth])
    path = StereoCameraPath(Intrinsics.from_hfov(640, 360, HFOV_DEG), BASELINE_M, settings.fps, cams)
    camera = {**plan.sampled["camera"], "hfov_deg": HFOV_DEG, "baseline_m": BASELINE_M,
              "close_up": f"following {actor.name}'s head from {DISTANCE_M} m (docs/render_head_closeup.py)"}
    render_sequence(replace(plan, path=path, sampled={**plan.sampled, "camera": camera}), settings, args.out,
                    progress=False)
    print(args.out)


if __name__ == "__main__":
    main()
