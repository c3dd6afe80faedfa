"""Draw docs/gait_strip.png: four seeded people, each in its own walking style, walking a straight
line side by side, seen from the side (orthographic, the skinned mesh filled face by face and
shaded by its normal) at six moments of one stride. No renderer: it shows the animation itself.

Usage: .venv/bin/python docs/make_gait_strip.py [--seeds 1 2 3 4] [--out docs/gait_strip.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from dr_render.assembly.people import clothing, gait, human_body
from dr_render.assembly import frame_times, locomotion
from dr_render.assembly.actors import PACE_RANGE, posed_vertices

FPS = 30.0
PX_PER_M = 120
TILE = (280, 180)  # height, width in pixels


def walk(seed: int, others: list[gait.GaitStyle]) -> tuple[np.ndarray, np.ndarray, gait.GaitStyle, float]:
    """Posed vertices (T, V, 3) and faces of one seeded person walking along +x, its style and pace."""
    rng = np.random.default_rng(seed)
    params = human_body.sample_shape_params(rng)
    body = clothing.dress(human_body.build_shape(params), clothing.sample_outfit(rng, params))
    style = gait.sample_gait_style(rng, others)
    pace = float(rng.uniform(*PACE_RANGE))
    show = locomotion.walk_only(body.skeleton, style, pace, frame_times(int(2.5 * FPS), FPS), FPS)
    return posed_vertices(body, show.rotations, show.root, FPS), body.mesh.faces, style, pace


def side_view(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The mesh seen from its right side (looking along +y), centred on its own x."""
    h, w = TILE
    image = np.full((h, w, 3), 245, np.uint8)
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    shade = np.clip(0.35 + 0.65 * np.abs(normal @ np.array([0.4, -0.7, 0.6]) / 1.05), 0, 1)
    centre_x = verts[:, 0].mean()
    px = np.stack([(tri[..., 0] - centre_x) * PX_PER_M + w / 2, h - 10 - tri[..., 2] * PX_PER_M], axis=-1)
    for k in np.argsort(-tri[:, :, 1].mean(axis=1)):  # far (large y) first
        cv2.fillConvexPoly(image, np.round(px[k] * 4).astype(np.int32), (int(220 * shade[k]),) * 3, cv2.LINE_AA, 2)
    cv2.line(image, (0, h - 10), (w, h - 10), (120, 120, 120), 1)
    return image


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "gait_strip.png")
    args = p.parse_args()
    rows, styles = [], []
    for seed in args.seeds:
        verts, faces, style, pace = walk(seed, styles)
        styles.append(style)
        moments = np.linspace(30, 30 + 36, 6).astype(int)  # one captured stride at 30 fps, after 1 s of walking
        tiles = [side_view(verts[t], faces) for t in moments]
        row = np.concatenate(tiles, axis=1)
        text = (f"seed {seed}: pace x{pace:.2f}, stride x{style.stride_scale:.2f}, arms x{style.arm_swing:.2f} "
                f"({style.hands}), lean {style.lean_deg:+.0f} deg, elbows {style.elbow_deg:.0f} deg"
                + (f", limp {style.limp:.2f}" if style.limp else ""))
        cv2.putText(row, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (30, 30, 30), 1, cv2.LINE_AA)
        rows.append(row)
    cv2.imwrite(str(args.out), np.concatenate(rows, axis=0))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
