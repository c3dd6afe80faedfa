"""How full the rooms are, measured on what the camera sees (issue 20).

Usage: .venv/bin/python bench/scene_stats.py [--seeds 0 1 2] [--scenes NAME ...] [--frames 2]

Renders every named scene at each seed on the preview preset (``--frames`` frames) and prints,
per scene and seed, then the medians over all of them:
- instances: objects and actors in the assembled scene;
- visible: distinct instance ids in the left view (median over the frames);
- textured: share of left-view pixels whose grey-level gradient exceeds 0.01 (`validate.textured`: Sobel / 8 on
  the sRGB PNG, as in the issue);
- largest: share of the frame covered by its largest instance (a bare wall scores high);
- s/frame: wall seconds of the first stereo frame (scene build and first sync) and the mean
  of the later ones (persistent data: only what moved is synced again);
- sync s/view: Cycles' synchronisation time per view after the first frame (from the EXR
  headers; the issue's bar is 0.2 s), with ``--frames`` 2 or more: the mean over the views, as
  the rebuilds fall on the first view rendered after the frame or the blur changes.

``--by-category`` also prints, over all frames, each category's share of the pixels and the
share of those above the gradient threshold: where the untextured pixels are.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from dr_render.backends.blender.renderer import BlenderRenderer
from dr_render.pipeline import plan_sequence, render_sequence
from dr_render.io.sequence import Sequence
from dr_render.settings import settings_for
from dr_render.spec import known_scenes
from dr_render.validate import textured


def by_category(seq: Sequence, ids: list[np.ndarray], tex: list[np.ndarray]) -> dict[str, tuple[int, int]]:
    """Category -> (pixels, textured pixels) over the frames (``tex``: their ``textured`` masks);
    id 0 is 'sky'."""
    category = {row["id"]: row["category"] for row in seq.metadata["instances"]}
    counts: dict[str, list[int]] = {}
    for i, mask in zip(ids, tex):
        for value in np.unique(i):
            here = i == value
            c = counts.setdefault("sky" if value == 0 else category.get(int(value), "?"), [0, 0])
            c[0] += int(here.sum())
            c[1] += int((here & mask).sum())
    return {k: (v[0], v[1]) for k, v in counts.items()}


def measure(scene: str, seed: int, frames: int) -> dict:
    settings = settings_for("preview", n_frames=frames)
    plan = plan_sequence(scene, seed, settings)
    stamps, syncs = [time.perf_counter()], []
    with tempfile.TemporaryDirectory() as out, tempfile.TemporaryDirectory() as logs:
        renderer = BlenderRenderer(plan.scene, plan.path, settings, Path(logs) / "render.log")
        render_frame = renderer.render_frame

        def timed(frame, **kw):
            views = render_frame(frame, **kw)
            if frame > 0:
                syncs.extend(v.sync_seconds for v in views.values())
            return views

        renderer.render_frame = timed
        try:
            render_sequence(plan, settings, out, progress=False, renderer=renderer,
                            on_frame=lambda *_: stamps.append(time.perf_counter()))
        finally:
            renderer.close()
        seq = Sequence(out)
        ids = [seq.load("left", "instance", f) for f in range(frames)]
        tex = [textured(seq.load("left", "rgb_png", f)) for f in range(frames)]
        categories = by_category(seq, ids, tex)
    visible = [len(np.setdiff1d(np.unique(i), [0])) for i in ids]
    largest = [np.bincount(i[i > 0].ravel()).max() / i.size if (i > 0).any() else 0.0 for i in ids]
    steps = np.diff(stamps)
    return {"scene": scene, "seed": seed, "instances": len(plan.scene.objects) + len(plan.scene.actors),
            "visible": float(np.median(visible)), "textured": float(np.median([t.mean() for t in tex])),
            "largest": float(np.median(largest)), "first_s": float(steps[0]),
            "later_s": float(steps[1:].mean()) if len(steps) > 1 else float("nan"),
            "sync_s": float(np.mean(syncs)) if syncs else float("nan"), "categories": categories}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--scenes", nargs="+", default=None)
    p.add_argument("--frames", type=int, default=2)
    p.add_argument("--by-category", action="store_true", help="also print each category's pixels and texture")
    args = p.parse_args()
    rows = []
    print(f"{'scene':16s} {'seed':>4s} {'instances':>9s} {'visible':>7s} {'textured':>8s} {'largest':>7s} "
          f"{'first s':>7s} {'later s':>7s} {'sync s':>6s}")
    for scene in args.scenes or known_scenes():
        for seed in args.seeds:
            r = measure(scene, seed, args.frames)
            rows.append(r)
            print(f"{scene:16s} {seed:4d} {r['instances']:9d} {r['visible']:7.1f} {r['textured']:8.1%} "
                  f"{r['largest']:7.1%} {r['first_s']:7.1f} {r['later_s']:7.1f} {r['sync_s']:6.3f}", flush=True)
    med = {k: float(np.median([r[k] for r in rows])) for k in ("instances", "visible", "textured", "largest",
                                                                  "first_s", "later_s", "sync_s")}
    print(f"{'median':16s} {'':4s} {med['instances']:9.0f} {med['visible']:7.1f} {med['textured']:8.1%} "
          f"{med['largest']:7.1%} {med['first_s']:7.1f} {med['later_s']:7.1f} {med['sync_s']:6.3f}")
    if args.by_category:
        total: dict[str, list[int]] = {}
        for r in rows:
            for k, (n, t) in r["categories"].items():
                total.setdefault(k, [0, 0])
                total[k][0] += n
                total[k][1] += t
        pixels = sum(n for n, _ in total.values())
        print(f"\n{'category':16s} {'pixels':>7s} {'textured':>8s} {'untextured, of all':>18s}")
        for k, (n, t) in sorted(total.items(), key=lambda kv: kv[1][0] - kv[1][1], reverse=True):
            print(f"{k:16s} {n / pixels:7.1%} {t / n:8.1%} {(n - t) / pixels:18.1%}")


if __name__ == "__main__":
    main()
