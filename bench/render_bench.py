"""Seconds per stereo frame of the preview and paper presets on this machine.

Usage: .venv/bin/python bench/render_bench.py [--scene apartment_0] [--seed 3]
       [--preview-frames 12] [--paper-frames 1] [--device cpu|gpu]

Prints, per preset: wall seconds per stereo frame, Cycles' own seconds per stereo frame
(sync + path tracing, read from the EXR headers), their ratio (pipeline overhead, which
includes scene building), and peak resident memory of the process.
"""

from __future__ import annotations

import argparse
import resource
import tempfile

from dr_render.pipeline import plan_sequence, render_sequence
from dr_render.settings import settings_for


def run(preset: str, frames: int, scene: str, seed: int, device: str) -> dict:
    settings = settings_for(preset, n_frames=frames, device=device)
    plan = plan_sequence(scene, seed, settings)
    with tempfile.TemporaryDirectory() as out:
        report = render_sequence(plan, settings, out, progress=False)
    return {
        "preset": preset,
        "resolution": f"{settings.width}x{settings.height}",
        "samples": settings.samples,
        "frames": frames,
        "wall_s_per_stereo_frame": report.wall_seconds / frames,
        "cycles_s_per_stereo_frame": report.render_seconds / frames,
        "overhead_ratio": report.wall_seconds / max(report.render_seconds, 1e-9),
        "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="apartment_0")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--preview-frames", type=int, default=12)
    parser.add_argument("--paper-frames", type=int, default=1)
    parser.add_argument("--device", default="cpu", choices=("cpu", "gpu"))
    args = parser.parse_args()
    rows = []
    if args.preview_frames:
        rows.append(run("preview", args.preview_frames, args.scene, args.seed, args.device))
    if args.paper_frames:
        rows.append(run("paper", args.paper_frames, args.scene, args.seed, args.device))
    print(f"{'preset':8s} {'resolution':>10s} {'spp':>4s} {'frames':>6s} {'wall s/frame':>12s} "
          f"{'cycles s/frame':>14s} {'overhead':>8s} {'peak RSS GB':>11s}")
    for r in rows:
        print(f"{r['preset']:8s} {r['resolution']:>10s} {r['samples']:>4d} {r['frames']:>6d} "
              f"{r['wall_s_per_stereo_frame']:>12.2f} {r['cycles_s_per_stereo_frame']:>14.2f} "
              f"{r['overhead_ratio']:>8.3f} {r['peak_rss_gb']:>11.2f}")


if __name__ == "__main__":
    main()
