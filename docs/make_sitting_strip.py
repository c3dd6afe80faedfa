"""Render docs/sitting_strip.jpg: a person walking to a sofa, sitting down, sitting and getting
up again, as the left camera sees it (six moments of the visit, labelled with their frame), in
the first sequence from ``--seed`` on in which somebody sits.

Usage: .venv/bin/python docs/make_sitting_strip.py [--scene frl_apartment_0] [--seed 0] [--verb "sit on"]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from dr_render.backends.blender.renderer import BlenderRenderer
from dr_render.pipeline import plan_sequence
from dr_render.settings import settings_for
from dr_render.srgb import linear_to_srgb8


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", default="frl_apartment_0")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--verb", default="sit on", help='the visit to show: "sit on" or "reach onto"')
    p.add_argument("--out", default=str(Path(__file__).with_name("sitting_strip.jpg")))
    args = p.parse_args()
    settings = settings_for("preview", n_frames=300, samples=24)
    for seed in range(args.seed, args.seed + 20):
        plan = plan_sequence(args.scene, seed, settings)
        visit = next((a for r in plan.scene.params["actors"] for a in r.get("acts", [])
                      if a["clip"].startswith(args.verb)), None)
        if visit is not None:
            break
    else:
        raise SystemExit(f"nobody visits furniture ({args.verb}) in {args.scene} at seeds {args.seed}-{args.seed + 19}")
    fps = plan.scene.fps
    frames = np.linspace(visit["start_s"] * fps + 10, min(visit["end_s"] * fps, 299), 6).astype(int)
    tiles = []
    with tempfile.TemporaryDirectory() as logs:
        renderer = BlenderRenderer(plan.scene, plan.path, settings, Path(logs) / "render.log")
        try:
            for f in frames:
                tile = cv2.cvtColor(linear_to_srgb8(renderer.render_frame(int(f), views=("left",))["left"].rgb_linear),
                                    cv2.COLOR_RGB2BGR)
                cv2.putText(tile, f"frame {f}", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
                tiles.append(tile)
        finally:
            renderer.close()
    cv2.imwrite(args.out, np.concatenate([np.concatenate(tiles[:3], 1), np.concatenate(tiles[3:], 1)], 0),
                [cv2.IMWRITE_JPEG_QUALITY, 88])
    print(f"wrote {args.out} (seed {seed}, {visit['clip']}, frames {', '.join(map(str, frames))})")


if __name__ == "__main__":
    main()
