"""dr-train, dr-eval and dr-infer (docs/MODEL.md)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from dr_render.data.readers import DataError, open_sequences

from .checkpoint import CheckpointError, load_model
from .inference import infer_video
from .metrics import format_table, report, sequence_errors
from .train import TrainConfig, train
from .videos import read_stereo_video, write_disparity, write_preview


def _size(text: str) -> tuple[int, int]:
    """'HxW' -> (H, W)."""
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected HEIGHTxWIDTH such as 384x512, got {text!r}") from None
    return h, w


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise CheckpointError("--device cuda asked for, but torch sees no CUDA device: use --device cpu")
    return torch.device(name)


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", required=True, help="released or dr-train checkpoint (.pth)")
    parser.add_argument("--iters", type=int, default=20, help="refinement iterations (20 as released)")
    parser.add_argument("--window", type=int, default=20,
                        help="frames per window, a multiple of 4 (20 as released; memory grows with it)")
    parser.add_argument("--frames", type=int, default=None, help="only the first N frames of each sequence")
    parser.add_argument("--device", default="auto", help="auto, cpu or cuda[:N]")
    parser.add_argument("--threads", type=int, default=None, help="CPU threads for torch")


def _run(main, argv) -> int:
    try:
        return main(argv)
    except (DataError, CheckpointError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def _root_and_ratio(item: str) -> tuple[str, float]:
    """'DIR:0.5' -> ('DIR', 0.5); a DIR without a numeric suffix gets ratio 1."""
    root, sep, ratio = item.rpartition(":")
    try:
        return (root, float(ratio)) if sep else (item, 1.0)
    except ValueError:
        return item, 1.0


def _train(argv) -> int:
    p = argparse.ArgumentParser(prog="dr-train", description="Train DynamicStereo (the paper's recipe by default). "
                                "Multi-GPU: torchrun --nproc_per_node N -m dynamic_stereo.cli train ...")
    p.add_argument("--data", action="append", required=True, metavar="DIR[:RATIO]",
                   help="a dataset root (dr-render output, Dynamic Replica split, SceneFlow); repeat to mix, "
                        "with an optional mixing ratio after a colon")
    p.add_argument("--out", required=True, help="run folder: config.json, train_log.csv, checkpoints/ (resumes from there)")
    for name, kind, default, text in [("steps", int, 100_000, "optimizer steps"), ("batch-size", int, 1, "clips per process"),
                                      ("sample-len", int, 5, "frames per clip (T)"), ("iters", int, 10, "refinement iterations"),
                                      ("lr", float, 3e-4, "peak learning rate"), ("weight-decay", float, 1e-5, "AdamW weight decay"),
                                      ("workers", int, 2, "DataLoader worker processes (spawned)"),
                                      ("save-every", int, 1000, "steps between checkpoints"),
                                      ("log-every", int, 10, "steps between log rows"), ("seed", int, 0, "data and init seed")]:
        p.add_argument(f"--{name}", type=kind, default=default, help=f"{text} (default {default})")
    p.add_argument("--crop", type=_size, default=(384, 512), help="training crop HxW (default 384x512)")
    p.add_argument("--no-augment", action="store_true", help="random crops only")
    p.add_argument("--stop-at", type=int, default=None,
                   help="stop after this step with a checkpoint (the same command resumes)")
    p.add_argument("--init", default=None, help="start from these weights, e.g. a released checkpoint")
    p.add_argument("--device", default="auto", help="auto, cpu or cuda")
    args = p.parse_args(argv)
    roots, ratios = zip(*(_root_and_ratio(item) for item in args.data))
    config = TrainConfig(data=roots, ratios=ratios, out=args.out, steps=args.steps, batch_size=args.batch_size,
                         crop=args.crop, sample_len=args.sample_len, iters=args.iters, lr=args.lr,
                         weight_decay=args.weight_decay, augment=not args.no_augment, workers=args.workers,
                         save_every=args.save_every, log_every=args.log_every, seed=args.seed, device=args.device,
                         init=args.init)
    last = train(config, stop_at=args.stop_at)
    print(json.dumps(last))
    return 0


def _eval(argv) -> int:
    p = argparse.ArgumentParser(prog="dr-eval", description="EPE, bad-N px, TEPE per sequence and pooled, in the "
                                "standard definition and the released evaluator's")
    p.add_argument("data", nargs="+", help="dataset roots (dr-render output, Dynamic Replica split, SceneFlow)")
    _common(p)
    p.add_argument("--out", default=None, help="write the results as JSON here")
    p.add_argument("--definition", choices=("standard", "released"), default="standard", help="which table to print")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    device = _device(args.device)
    model = load_model(args.checkpoint, device)
    results = []
    for root in args.data:
        for seq in open_sequences(root):
            n = min(seq.n_frames, args.frames or seq.n_frames)
            frames = [seq.frame(i) for i in range(n)]
            left, right = (torch.from_numpy(np.stack([f["img"][v] for f in frames])).permute(0, 3, 1, 2) for v in (0, 1))
            gt = np.stack([f["disp"][0] for f in frames]).astype(np.float32)
            valid = np.stack([f["disp_valid"][0] for f in frames])
            with tqdm(total=n, desc=seq.name, disable=not sys.stderr.isatty()) as bar:
                pred = infer_video(model, left, right, iters=args.iters, window=args.window, device=device, progress=bar.update)
            results.append(sequence_errors(seq.name, pred.numpy(), gt, valid))
    out = report(results)
    print(format_table(out, args.definition))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(out, indent=2))
    return 0


def _infer(argv) -> int:
    p = argparse.ArgumentParser(prog="dr-infer", description="Disparity of a stereo video: EXR and 16-bit PNG per "
                                "frame and a side-by-side preview video")
    p.add_argument("input", help="folder with left/ and right/ frames (or left.mp4 and right.mp4), or a dataset root")
    p.add_argument("--out", required=True, help="output folder: <sequence>/disparity/*.exr|png, <sequence>/preview.mp4")
    _common(p)
    p.add_argument("--no-png", action="store_true", help="EXR only")
    p.add_argument("--no-video", action="store_true", help="skip the preview video")
    p.add_argument("--fps", type=float, default=30.0, help="preview frame rate")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    device = _device(args.device)
    model = load_model(args.checkpoint, device)
    for name, left, right in read_stereo_video(args.input, args.frames):
        to_tensor = lambda x: torch.from_numpy(x).permute(0, 3, 1, 2)  # noqa: E731
        with tqdm(total=len(left), desc=name, disable=not sys.stderr.isatty()) as bar:
            disparity = infer_video(model, to_tensor(left), to_tensor(right), iters=args.iters, window=args.window,
                                    device=device, progress=bar.update).numpy()
        folder = Path(args.out) / name
        for i, d in enumerate(disparity):
            write_disparity(folder / "disparity", i, d, png=not args.no_png)
        if not args.no_video:
            write_preview(folder / "preview.mp4", left, disparity, args.fps)
        print(f"{name}: {len(disparity)} frames -> {folder}")
    return 0


def train_main(argv: list[str] | None = None) -> int:
    return _run(_train, argv)


def eval_main(argv: list[str] | None = None) -> int:
    return _run(_eval, argv)


def infer_main(argv: list[str] | None = None) -> int:
    return _run(_infer, argv)


COMMANDS = {"train": train_main, "eval": eval_main, "infer": infer_main}

if __name__ == "__main__":  # python -m dynamic_stereo.cli train|eval|infer ... (what torchrun runs)
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        sys.exit(f"usage: python -m dynamic_stereo.cli {{{','.join(COMMANDS)}}} ...")
    sys.exit(COMMANDS[sys.argv[1]](sys.argv[2:]))
