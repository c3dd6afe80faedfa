"""Top-down plot of a planned sequence: floor map, actor paths and the camera path (PNG).

Needs only the plan (no renderer), so it can be drawn before rendering (``dr-render
inspect``) and is written beside every rendered sequence as ``topdown.png``.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .cameras import VIEWS

PX_PER_M = 80
ACTOR_COLOURS = [(40, 120, 230), (40, 170, 60), (200, 90, 40), (160, 60, 170), (30, 180, 200)]  # BGR


def topdown_image(plan) -> np.ndarray:
    """BGR image: free floor white, walls and furniture grey, actor paths coloured (dot at the
    first frame), camera centres black with the viewing direction drawn every second."""
    scene, path = plan.scene, plan.path
    occ = scene.occupancy
    free = (occ.clearance_m > 0).astype(np.uint8)
    scale = PX_PER_M * occ.cell_m
    img = np.where(free[..., None] > 0, 255, 150).astype(np.uint8).repeat(3, axis=2)
    img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    margin = 30
    img = cv2.copyMakeBorder(img, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=(90, 90, 90))

    def px(xy) -> np.ndarray:  # world metres -> image pixels; image rows grow towards -y (north up)
        xy = np.atleast_2d(xy)
        u = (xy[:, 0] - occ.origin_xy[0]) * PX_PER_M + margin
        v = (xy[:, 1] - occ.origin_xy[1]) * PX_PER_M + margin
        return np.stack([u, v], axis=1).round().astype(np.int32)

    for i, actor in enumerate(scene.actors):
        colour = ACTOR_COLOURS[i % len(ACTOR_COLOURS)]
        cv2.polylines(img, [px(actor.root_path[1:-1, :2])], False, colour, 2, cv2.LINE_AA)
        cv2.circle(img, tuple(px(actor.root_path[1, :2])[0]), 5, colour, -1, cv2.LINE_AA)
    centres = path.left_cam2world[1:-1, :3, 3]
    cv2.polylines(img, [px(centres[:, :2])], False, (0, 0, 0), 2, cv2.LINE_AA)
    step = max(1, int(round(path.fps)))
    for k in range(0, path.n_frames, step):
        cam = path.cam2world(VIEWS[0], k)
        forward = cam[:2, 2] / (np.linalg.norm(cam[:2, 2]) + 1e-12)
        a, b = px(cam[:2, 3])[0], px(cam[:2, 3] + 0.4 * forward)[0]
        cv2.arrowedLine(img, tuple(a), tuple(b), (0, 0, 200), 1, cv2.LINE_AA, tipLength=0.3)
    img = cv2.flip(img, 0)  # north (+y) up
    label = f"{scene.name} seed {scene.seed}  camera: {plan.sampled.get('camera', {}).get('preset', 'custom')}  1 m = {PX_PER_M} px"
    cv2.putText(img, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def write_topdown(plan, out_path: str | Path) -> Path:
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(f".{out_path.stem}.tmp.png")
    if not cv2.imwrite(str(tmp), topdown_image(plan)):
        raise OSError(f"could not write {out_path}")
    tmp.replace(out_path)
    return out_path
