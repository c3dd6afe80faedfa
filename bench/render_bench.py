"""Render speed, pipeline overhead and memory on this machine.

Usage: .venv/bin/python bench/render_bench.py [--scene apartment_0] [--seed 3]
       [--preview-frames 12] [--paper-frames 1] [--memory-frames 300] [--psnr] [--device auto|cpu|gpu]

Prints, in one run:
- per preset (preview, paper) and per mode (two single-view render calls per frame, the
  default; one multiview call for both views): wall seconds per stereo frame, Cycles' own
  seconds per stereo frame (sync + path tracing of the image and the single-sample ground
  truth layer, from the EXR headers), their ratio (pipeline overhead: scene building,
  decoding, derived ground truth, writing), and peak resident memory;
- resident memory at frame 10 and at the last frame of a long sequence (``--memory-frames``,
  at 128x72 so that it finishes on a CPU), and its growth;
- with ``--psnr``: PSNR of the preview preset's denoised sRGB frame against a 1024-sample
  render of the same frame.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
from dataclasses import replace

import numpy as np

from dr_render.pipeline import plan_sequence, render_sequence
from dr_render.sequence import Sequence
from dr_render.settings import DEVICES, settings_for


def _rss_gb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize() / 1024**3


def run(settings, scene: str, seed: int, on_frame=None, keep_left0: bool = False):
    plan = plan_sequence(scene, seed, settings)
    with tempfile.TemporaryDirectory() as out:
        report = render_sequence(plan, settings, out, progress=False, on_frame=on_frame)
        image = Sequence(out).load("left", "rgb_png", 0) if keep_left0 else None
    return report, image


def speed_row(preset: str, frames: int, multiview: bool, args) -> dict:
    settings = settings_for(preset, n_frames=frames, device=args.device, multiview=multiview)
    report, _ = run(settings, args.scene, args.seed)
    return {"preset": preset, "mode": "multiview" if multiview else "two calls",
            "resolution": f"{settings.width}x{settings.height}", "samples": settings.samples, "frames": frames,
            "wall": report.wall_seconds / frames, "cycles": report.render_seconds / frames,
            "overhead": report.wall_seconds / max(report.render_seconds, 1e-9),
            "peak_rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2}


def memory_probe(frames: int, args) -> dict[int, float]:
    settings = settings_for("preview", n_frames=frames, width=128, height=72, samples=4, device=args.device)
    rss: dict[int, float] = {}
    run(settings, args.scene, args.seed, on_frame=lambda f: rss.__setitem__(f, _rss_gb()))
    return rss


def psnr(args) -> float:
    base = settings_for("preview", n_frames=1, device=args.device)
    _, preview = run(base, args.scene, args.seed, keep_left0=True)
    _, reference = run(replace(base, samples=1024, adaptive_threshold=0.0), args.scene, args.seed, keep_left0=True)
    mse = np.mean((preview.astype(np.float64) - reference.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0**2 / max(mse, 1e-12)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="apartment_0")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--preview-frames", type=int, default=12)
    parser.add_argument("--paper-frames", type=int, default=1)
    parser.add_argument("--memory-frames", type=int, default=300)
    parser.add_argument("--psnr", action="store_true")
    parser.add_argument("--device", default="auto", choices=DEVICES)
    args = parser.parse_args()
    rows = []
    for preset, frames in (("preview", args.preview_frames), ("paper", args.paper_frames)):
        for multiview in (False, True):
            if frames:
                rows.append(speed_row(preset, frames, multiview, args))
    print(f"{'preset':8s} {'mode':10s} {'resolution':>10s} {'spp':>4s} {'frames':>6s} {'wall s/frame':>12s} "
          f"{'cycles s/frame':>14s} {'overhead':>8s} {'peak RSS GB':>11s}")
    for r in rows:
        print(f"{r['preset']:8s} {r['mode']:10s} {r['resolution']:>10s} {r['samples']:>4d} {r['frames']:>6d} "
              f"{r['wall']:>12.2f} {r['cycles']:>14.2f} {r['overhead']:>8.3f} {r['peak_rss']:>11.2f}")
    if args.memory_frames >= 11:
        rss = memory_probe(args.memory_frames, args)
        last = max(rss)
        print(f"resident memory (128x72, {args.memory_frames} frames): frame 10 {rss[10]:.3f} GB, frame {last} "
              f"{rss[last]:.3f} GB, growth {100 * (rss[last] / rss[10] - 1):+.1f}%")
    if args.psnr:
        print(f"PSNR of the preview preset (16 spp, denoised) vs 1024 spp, sRGB 8-bit: {psnr(args):.2f} dB")


if __name__ == "__main__":
    main()
