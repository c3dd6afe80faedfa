"""Bytes per stereo frame, per kind and encoding, and the dataset API's read speed (issue 28).

Usage: .venv/bin/python bench/storage_bench.py [--sequence DIR] [--scene apartment_0 --seed 3]
       [--resolution 1280x720] [--frames 3] [--samples 8]

Without ``--sequence`` it renders one (all kinds, float32, camera effects on) into a scratch
folder. Then:
1. every float kind re-encoded in each precision and EXR compressor (the lossless ones and
   PXR24), as mean bytes per stereo frame, read time per file, and the largest error;
2. the PNG and NPZ kinds as written;
3. per store set and precision (with the compressor dr-render writes), the bytes per stereo
   frame, against the released Dynamic Replica training split's 12.4 MB (1.8 TB over 145,200
   stereo frames);
4. the dataset API's read speed (``DrRenderReader.frame`` with flow) on a copy of the sequence
   written at each precision.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import OpenEXR

from dr_render.cameras import VIEWS
from dr_render.data.readers import DrRenderReader
from dr_render.io.exr import read_exr_channels, write_exr
from dr_render.io.sequence import Sequence
from dr_render.io.storage import FLOAT_KINDS, PRECISIONS, STORE_SETS, bytes_per_stereo_frame, relative_error

RELEASED_MB = 1.8e12 / 145_200 / 1e6  # the released training split per stereo frame
COMPRESSORS = ("ZIP", "ZIPS", "PIZ", "ZSTD", "HTJ2K256", "HTJ2K32", "PXR24")


def render(args, out: Path) -> Sequence:
    cmd = [sys.executable, "-m", "dr_render.cli", "--scene", args.scene, "--seed", str(args.seed), "--frames",
           str(args.frames), "--resolution", args.resolution, "--samples", str(args.samples), "--store", "full",
           "--precision", "float32", "--quiet", "--no-preview", "--out", str(out)]
    started = time.perf_counter()
    subprocess.run(cmd, check=True)
    print(f"rendered {out} in {time.perf_counter() - started:.0f} s", flush=True)
    return Sequence(out)


def encode(channels: dict[str, np.ndarray], path: Path, compression: str, pixel_type: str) -> None:
    data = {k: np.ascontiguousarray(v.astype(pixel_type)) for k, v in channels.items()}
    header = {"compression": getattr(OpenEXR, f"{compression}_COMPRESSION"), "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, data) as exr:
        exr.write(str(path))


def float_table(seq: Sequence, scratch: Path) -> None:
    print("\n1. float kinds: MB per stereo frame / ms to read one file / largest relative error (on values >= 1e-4)")
    header = ["kind"] + [f"{t} {c}" for t in ("float32", "half") for c in COMPRESSORS if c != "PXR24"] + ["float24 PXR24"]
    print(" | ".join(header))
    for kind in FLOAT_KINDS:
        files = [seq.layout.path(v, kind, f) for f in range(seq.n_frames) for v in VIEWS
                 if seq.layout.path(v, kind, f).is_file()]
        cells = []
        for pixel_type, compression in [(t, c) for t in ("float32", "float16") for c in COMPRESSORS if c != "PXR24"] + [
                ("float32", "PXR24")]:
            size, read_s, err = 0, 0.0, 0.0
            for src in files:
                channels = read_exr_channels(src)
                target = scratch / "x.exr"
                encode(channels, target, compression, pixel_type)
                size += target.stat().st_size
                started = time.perf_counter()
                back = read_exr_channels(target)
                read_s += time.perf_counter() - started
                for name, value in channels.items():
                    nonzero = np.abs(value) >= 1e-4  # half is subnormal below 6.1e-5
                    if nonzero.any():
                        rel = np.abs(back[name].astype(np.float32) - value)[nonzero] / np.abs(value[nonzero])
                        err = max(err, float(rel.max()))
            cells.append(f"{2 * size / len(files) / 1e6:.3f} / {1e3 * read_s / len(files):.1f} / {err:.1e}")
        print(" | ".join([kind] + cells), flush=True)


def precision_copy(seq: Sequence, precision: str, out: Path) -> Sequence:
    """``seq`` with its float kinds written again at ``precision`` (the writer's own encoder)."""
    shutil.copytree(seq.root, out)
    copy = Sequence(out)
    for kind in FLOAT_KINDS:
        for frame in range(seq.n_frames):
            for view in VIEWS:
                path = copy.layout.path(view, kind, frame)
                if path.is_file():
                    write_exr(path, read_exr_channels(path), precision=precision)
    meta = json.loads(copy.layout.metadata_path.read_text())
    meta["settings"]["precision"] = precision
    copy.layout.metadata_path.write_text(json.dumps(meta))
    return Sequence(out)


def read_speed(seq: Sequence) -> float:
    """Seconds per sample of the dataset API (both views' images, disparity, masks and flow)."""
    reader = DrRenderReader(seq.root)
    started = time.perf_counter()
    for _ in range(2):
        for frame in range(seq.n_frames):
            reader.frame(frame, with_flow=True)
    return (time.perf_counter() - started) / (2 * seq.n_frames)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sequence", type=Path, help="a sequence rendered with --store full --precision float32")
    p.add_argument("--scene", default="apartment_0")
    p.add_argument("--seed", type=int, default=3)
    p.add_argument("--resolution", default="1280x720")
    p.add_argument("--frames", type=int, default=3)
    p.add_argument("--samples", type=int, default=8)
    args = p.parse_args()
    with tempfile.TemporaryDirectory(prefix="dr-storage-") as tmp:
        scratch = Path(tmp)
        seq = Sequence(args.sequence) if args.sequence else render(args, scratch / "seq")
        if seq.precision != "float32" or seq.metadata["settings"].get("store", "full") != "full":
            raise SystemExit(f"{seq.root}: needs --store full --precision float32")
        print(f"{seq.root.name}: {seq.metadata['width']}x{seq.metadata['height']}, {seq.n_frames} frames")
        float_table(seq, scratch)
        print("\n2. as written: MB per stereo frame")
        written = bytes_per_stereo_frame(seq.layout, seq.n_frames)
        for kind, size in sorted(written.items(), key=lambda kv: -kv[1]):
            if kind not in FLOAT_KINDS:
                print(f"{kind:22s} {size / 1e6:.3f}")
        print("\n3. per store set and precision: MB per stereo frame (released training split: "
              f"{RELEASED_MB:.1f})")
        copies = {precision: precision_copy(seq, precision, scratch / precision) for precision in PRECISIONS}
        sizes = {precision: bytes_per_stereo_frame(copy.layout, copy.n_frames) for precision, copy in copies.items()}
        print("set      " + "  ".join(f"{p:>8s}" for p in PRECISIONS) + "   (kinds; camera images included)")
        for name, kinds in STORE_SETS.items():
            kinds = (*kinds, "rgb_camera")
            row = [sum(sizes[p].get(k, 0.0) for k in kinds) / 1e6 for p in PRECISIONS]
            print(f"{name:8s} " + "  ".join(f"{v:8.2f}" for v in row))
        full_today = sum(written.values()) / 1e6
        print(f"full, float32 as rendered (today's encoding): {full_today:.2f}; relative error bound per precision: "
              + ", ".join(f"{p} {relative_error(p):.1e}" for p in PRECISIONS))
        print("\n4. dataset API, s per sample (both views, with flow)")
        for precision, copy in copies.items():
            print(f"{precision:8s} {read_speed(copy):.3f}", flush=True)


if __name__ == "__main__":
    main()
