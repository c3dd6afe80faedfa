"""Render docs/sitting_strip.jpg: a person walking to a sofa, sitting down, sitting and getting
up again, as the left camera sees it (six moments of the visit, labelled with their frame).

Usage: .venv/bin/python docs/make_sitting_strip.py [--scene frl_apartment_0] [--seed 1]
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
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default=str(Path(__file__).with_name("sitting_strip.jpg")))
    args = p.parse_args()
    settings = settings_for("preview", n_frames=300, samples=24)
    plan = plan_sequence(args.scene, args.seed, settings)
    visit = next((a for r in plan.scene.params["actors"] for a in r.get("acts", []) if a["clip"].startswith("sit on")),
                 None)
    if visit is None:
        raise SystemExit(f"nobody sits in {args.scene} at seed {args.seed}: try another seed")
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
    print(f"wrote {args.out} ({visit['clip']}, frames {', '.join(map(str, frames))})")


if __name__ == "__main__":
    main()
