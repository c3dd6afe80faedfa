"""DynamicStereo speed and memory on this machine.

Usage: .venv/bin/python bench/model_bench.py [--threads 2] [--repeats 3] [--device cpu|cuda]
       [--video 1280x720] [--windows 4,8] [--video-iters 2] [--train-crop 128x256]

Prints, each measured in a fresh process so peak memory is its own:
- forward pass at T=5, 128x256, 20 iterations, test mode (the released code: 14-17 s on
  2 CPU threads): seconds (best and median of ``--repeats``) and peak memory;
- one training step (forward over every estimate, loss, backward, AdamW) at T=5, 10
  iterations, on a ``--train-crop`` crop: seconds and peak memory;
- video inference at ``--video`` per window length (``--windows``): peak memory, and the
  per-frame increment fitted over the windows (so the released window of 20 can be
  predicted where it is too slow to run here); iterations do not change peak memory
  (each step's tensors are freed), so ``--video-iters`` keeps this quick.
Peak memory: resident set on the CPU, torch.cuda.max_memory_allocated on a GPU.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time


def _peak_gb(device: str) -> float:
    import torch

    if device.startswith("cuda"):
        return torch.cuda.max_memory_allocated() / 1024**3
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def _child(args: argparse.Namespace) -> None:
    """One measurement, printed as a JSON line."""
    import torch

    from dynamic_stereo import DynamicStereo, infer_video
    from dynamic_stereo.losses import sequence_loss
    from dynamic_stereo.train import optimizer_and_schedule

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    device = torch.device(args.device)
    model = DynamicStereo().to(device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    h, w = args.size
    rand = lambda *shape: torch.rand(*shape, device=device) * 255  # noqa: E731
    times = []
    if args.job == "forward":
        model.eval()
        left, right = rand(1, 5, 3, h, w), rand(1, 5, 3, h, w)
        with torch.no_grad():
            for _ in range(args.repeats):
                sync(); start = time.perf_counter()
                model(left, right, iters=20, test_mode=True)
                sync(); times.append(time.perf_counter() - start)
    elif args.job == "train":
        model.train()
        optimizer, _ = optimizer_and_schedule(model, 3e-4, 1e-5, 100)
        left, right = rand(1, 5, 3, h, w), rand(1, 5, 3, h, w)
        disparity, valid = rand(1, 5, 1, h, w) / 4, torch.ones(1, 5, 1, h, w, device=device)
        for _ in range(args.repeats):
            sync(); start = time.perf_counter()
            loss, _ = sequence_loss(model(left, right, iters=10), disparity, valid)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            sync(); times.append(time.perf_counter() - start)
    else:
        left, right = rand(args.window, 3, h, w), rand(args.window, 3, h, w)
        sync(); start = time.perf_counter()
        infer_video(model, left, right, iters=args.video_iters, window=args.window, device=device)
        sync(); times.append(time.perf_counter() - start)
    print(json.dumps({"times": times, "peak_gb": _peak_gb(args.device)}))


def _measure(job: str, size: tuple[int, int], args: argparse.Namespace, **extra) -> dict:
    cmd = [sys.executable, __file__, "--child", job, "--size", f"{size[1]}x{size[0]}", "--threads", str(args.threads),
           "--repeats", str(args.repeats), "--device", args.device, "--video-iters", str(args.video_iters)]
    for key, value in extra.items():
        cmd += [f"--{key}", str(value)]
    result = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(result.stdout.strip().splitlines()[-1])


def _wxh(text: str) -> tuple[int, int]:
    w, h = (int(v) for v in text.lower().split("x"))
    return h, w


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--device", default="cpu")
    p.add_argument("--video", type=_wxh, default=(720, 1280), help="WxH of the video inference measurement")
    p.add_argument("--windows", default="4,8", help="window lengths to measure video inference at")
    p.add_argument("--video-iters", type=int, default=2)
    p.add_argument("--train-crop", type=_wxh, default=(128, 256), help="WxH of the training step measurement")
    p.add_argument("--child", choices=("forward", "train", "video"), help=argparse.SUPPRESS)
    p.add_argument("--size", type=_wxh, default=(128, 256), help=argparse.SUPPRESS)
    p.add_argument("--window", type=int, default=20, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        args.job = args.child
        return _child(args)

    print(f"device {args.device}, {args.threads} threads")
    r = _measure("forward", (128, 256), args)
    print(f"forward T=5 256x128 20 iters: best {min(r['times']):.2f} s, median {statistics.median(r['times']):.2f} s, "
          f"peak {r['peak_gb']:.2f} GB")
    r = _measure("train", args.train_crop, args)
    print(f"train step T=5 {args.train_crop[1]}x{args.train_crop[0]} 10 iters: best {min(r['times']):.2f} s, "
          f"peak {r['peak_gb']:.2f} GB")
    peaks = {}
    for window in (int(v) for v in args.windows.split(",")):
        r = _measure("video", args.video, args, window=window)
        peaks[window] = r["peak_gb"]
        print(f"video {args.video[1]}x{args.video[0]} window {window}: peak {r['peak_gb']:.2f} GB "
              f"({r['times'][0]:.1f} s at {args.video_iters} iters)")
    if len(peaks) >= 2:
        (w0, p0), (w1, p1) = sorted(peaks.items())[0], sorted(peaks.items())[-1]
        per_frame = (p1 - p0) / (w1 - w0)
        print(f"  per frame of window: {per_frame:.3f} GB; predicted window 20: {p1 + per_frame * (20 - w1):.2f} GB")


if __name__ == "__main__":
    main()
