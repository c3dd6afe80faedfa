"""Render docs/camera_strip.png: one frame of a sequence rendered clean (``--camera clean``) and
with camera effects (the default): the clean render, the blurred render as the phone camera
developed it, the same at ISO 3200, and with the exposure 0.7 stops off and a warm white (what
auto exposure drift and white balance do), 2x2 at twice the render's size.

Usage: .venv/bin/python docs/make_camera_strip.py PHONE_SEQUENCE CLEAN_SEQUENCE [--frame 3]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from dr_render.camera_effects import RECORD_NAME, PhoneCamera, develop
from dr_render.seeding import rng_for
from dr_render.io.sequence import Sequence
from dr_render.visualize import label


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("sequence", type=Path, help="a sequence rendered with camera effects (the default)")
    parser.add_argument("clean", type=Path, help="the same sequence rendered with --camera clean")
    parser.add_argument("--frame", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "camera_strip.png")
    args = parser.parse_args()
    seq = Sequence(args.sequence)
    record = json.loads((seq.root / RECORD_NAME).read_text())
    camera, frame = PhoneCamera(**record["camera"]), record["frames"][args.frame]
    linear = seq.load("left", "rgb_exr", args.frame)
    rng = rng_for(int(seq.metadata["seed"]), f"sensor-left-{args.frame}")
    ev, white = frame["exposure_ev"], frame["white_cct_k"]
    tiles = [(Sequence(args.clean).load("left", "rgb_png", args.frame), "clean render"),
             (seq.load("left", "rgb_camera", args.frame),
              f"phone: 1/{1 / record['shutter_s']:.0f} s, ISO {camera.iso:.0f}"),
             (develop(linear, replace(camera, iso=3200.0), ev, white, rng), "ISO 3200"),
             (develop(linear, camera, ev + 0.7, 4700.0, rng), "exposure +0.7 EV, white 4700 K")]
    out = []
    for image, text in tiles:
        big = cv2.resize(image, (2 * image.shape[1], 2 * image.shape[0]), interpolation=cv2.INTER_NEAREST)
        label(big, text, (10, 30), 0.8)
        out.append(big)
    grid = np.concatenate([np.concatenate(out[:2], 1), np.concatenate(out[2:], 1)], 0)
    cv2.imwrite(str(args.out), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    print(args.out)


if __name__ == "__main__":
    main()
