"""Render speed, pipeline overhead and memory on this machine.

Usage: .venv/bin/python bench/render_bench.py [--scene apartment_0] [--seed 3]
       [--preview-frames 30] [--paper-frames 2] [--memory-frames 900] [--psnr] [--device auto|cpu|gpu]

Prints, in one run (each measurement in a fresh process, so peaks are its own):
- per preset (preview, paper) and per mode: wall seconds per stereo frame, Cycles' own
  seconds per stereo frame (sync + path tracing of the image and of the single-sample ground
  truth layer, from the EXR headers), their ratio (the pipeline overhead: scene building,
  decoding, derived ground truth, writing) and peak resident memory. Modes:
  ``default`` (two single-view calls per frame, persistent data), ``multiview`` (one call
  for both views, persistent data) and ``naive`` (two single-view calls, Cycles rebuilds
  the scene for each);
- resident memory of the default mode at frames 10, 300 and the last of a long sequence
  (``--memory-frames``, at 128x72 and 4 samples so that it finishes on a CPU), and growth;
- with ``--psnr``: PSNR of the preview preset's denoised sRGB frame against a 1024-sample
  render of the same frame.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from multiprocessing import get_context

import numpy as np

from dr_render.pipeline import plan_sequence, render_sequence
from dr_render.io.sequence import Sequence
from dr_render.settings import DEVICES, settings_for

MODES = {"default": {}, "multiview": {"multiview": True}, "naive": {"persistent_data": False}}


def _rss_gb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize() / 1024**3


def _peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def _run(settings, scene: str, seed: int, on_frame=None, keep_left0: bool = False):
    plan = plan_sequence(scene, seed, settings)
    with tempfile.TemporaryDirectory() as out:
        report = render_sequence(plan, settings, out, progress=False, on_frame=on_frame)
        image = Sequence(out).load("left", "rgb_png", 0) if keep_left0 else None
    return report, image


def speed_row(preset: str, frames: int, mode: str, scene: str, seed: int, device: str) -> dict:
    settings = settings_for(preset, n_frames=frames, device=device, **MODES[mode])
    report, _ = _run(settings, scene, seed)
    return {"preset": preset, "mode": mode, "resolution": f"{settings.width}x{settings.height}",
            "samples": settings.samples, "frames": frames, "wall": report.wall_seconds / frames,
            "cycles": report.render_seconds / frames,
            "overhead": report.wall_seconds / max(report.render_seconds, 1e-9), "peak_rss": _peak_rss_gb()}


def memory_probe(frames: int, scene: str, seed: int, device: str) -> dict[int, float]:
    settings = settings_for("preview", n_frames=frames, width=128, height=72, samples=4, device=device)
    rss: dict[int, float] = {}
    _run(settings, scene, seed, on_frame=lambda f: rss.__setitem__(f + 1, _rss_gb()))
    return rss


def psnr(scene: str, seed: int, device: str) -> float:
    base = settings_for("preview", n_frames=1, device=device)
    _, preview = _run(base, scene, seed, keep_left0=True)
    _, reference = _run(replace(base, samples=1024, adaptive_threshold=0.0), scene, seed, keep_left0=True)
    mse = np.mean((preview.astype(np.float64) - reference.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0**2 / max(mse, 1e-12)))


def _fresh(fn, *args):
    """``fn(*args)`` in a new spawned process: its own Blender, its own peak memory."""
    with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as pool:
        return pool.submit(fn, *args).result()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="apartment_0")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--preview-frames", type=int, default=30)
    parser.add_argument("--paper-frames", type=int, default=2)
    parser.add_argument("--memory-frames", type=int, default=900)
    parser.add_argument("--modes", default=",".join(MODES), help=f"comma-separated subset of {', '.join(MODES)}")
    parser.add_argument("--psnr", action="store_true")
    parser.add_argument("--device", default="auto", choices=DEVICES)
    args = parser.parse_args()
    where = (args.scene, args.seed, args.device)
    print(f"{'preset':8s} {'mode':10s} {'resolution':>10s} {'spp':>4s} {'frames':>6s} {'wall s/frame':>12s} "
          f"{'cycles s/frame':>14s} {'overhead':>8s} {'peak RSS GB':>11s}", flush=True)
    for preset, frames in (("preview", args.preview_frames), ("paper", args.paper_frames)):
        for mode in args.modes.split(",") if frames else ():
            r = _fresh(speed_row, preset, frames, mode, *where)
            print(f"{r['preset']:8s} {r['mode']:10s} {r['resolution']:>10s} {r['samples']:>4d} {r['frames']:>6d} "
                  f"{r['wall']:>12.2f} {r['cycles']:>14.2f} {r['overhead']:>8.3f} {r['peak_rss']:>11.2f}", flush=True)
    if args.memory_frames >= 10:
        rss = _fresh(memory_probe, args.memory_frames, *where)
        marks = ", ".join(f"frame {f} {rss[f]:.3f} GB" for f in sorted({10, 300, max(rss)}) if f in rss)
        print(f"resident memory (default mode, 128x72, {args.memory_frames} frames): {marks}; growth from frame 10 "
              f"{100 * (rss[max(rss)] / rss[10] - 1):+.1f}%", flush=True)
    if args.psnr:
        print(f"PSNR of the preview preset (16 spp, denoised) vs 1024 spp, sRGB 8-bit: {_fresh(psnr, *where):.2f} dB")


if __name__ == "__main__":
    main()
