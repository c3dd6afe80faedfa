"""Image quality per second of Cycles time, for choosing the presets (issue 22).

Usage: .venv/bin/python bench/quality_curve.py [--size 1280x720] [--crop 192x108]
       [--scenes apartment_0 ...] [--seed 1] [--frame 1] [--samples 4 8 16 32 64]
       [--configs today lean ...] [--reference-samples 1024] [--device auto|cpu|gpu]
       [--json out.json] [--plot out.png]

For each scene it plans the sequence at ``--size``, renders one crop of the left view of
``--frame`` with 1024 samples (adaptive sampling off, denoised, Blender's other defaults) as
the reference, then the same crop for every configuration and sample count, and prints one
row each: Cycles seconds of the crop (image and ground-truth layers, from the EXR header),
the same estimated for the whole view (the image layer's tracing and denoising scaled by
the pixels, the syncs and the single-sample layer counted once), PSNR and SSIM of the 8-bit sRGB image against the reference (one exposure for all: the
reference's, as the pipeline picks it), then the medians over the scenes with the knee
marked (per configuration, the cheapest row within KNEE_DB of its best PSNR), and the
cheapest row at ``--min-psnr`` or more. ``--from-json`` prints and plots saved rows again.

The crop is a border region rendered at full resolution (Cycles traces the same rays there
as for the whole frame): ``--crop`` pixels centred on the first actor's chest, moved inside
the frame, so it holds a moving person or animal and the room behind. Knee and choice go by
the whole-view estimate; ratios between rows of one run are what to compare.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from dr_render.annotations import exposure_ev
from dr_render.srgb import linear_to_srgb8
from dr_render.cameras import invert_rigid, project
from dr_render.pipeline import plan_sequence
from dr_render.settings import DEVICES, RenderSettings, parse_resolution, settings_for

SCENES = ("apartment_0", "frl_apartment_4", "hotel_0", "office_3", "room_1")  # furnished, glossy floors, sun, lamps
# Each configuration: changes to Blender's defaults (today's presets), at every sample count.
CONFIGS: dict[str, dict] = {
    "today": {},
    "guiding": {"path_guiding": True},
    "no_light_tree": {"light_tree": False},
    "adaptive_0.1": {"adaptive_threshold": 0.1},
    "adaptive_0.01": {"adaptive_threshold": 0.01},
    "bounces_2": {"diffuse_bounces": 2, "glossy_bounces": 2},
    "no_caustics": {"caustics": False},
    "clamp_3": {"clamp_indirect": 3.0},
    "oidn_balanced": {"denoise_quality": "BALANCED"},
    "prefilter_fast": {"denoise_prefilter": "FAST"},
    "lean": {"diffuse_bounces": 2, "glossy_bounces": 2, "caustics": False, "clamp_indirect": 3.0,
             "adaptive_threshold": 0.1},
    "no_light_tree_prefilter_fast": {"light_tree": False, "denoise_prefilter": "FAST"},
}


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0**2 / max(mse, 1e-12)))


def ssim(a: np.ndarray, b: np.ndarray) -> float:
    """Mean SSIM of the grey images (Wang et al. 2004: Gaussian window, sigma 1.5)."""
    x, y = (cv2.cvtColor(im, cv2.COLOR_RGB2GRAY).astype(np.float64) for im in (a, b))
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2

    def blur(z):
        return cv2.GaussianBlur(z, (11, 11), 1.5)

    mx, my = blur(x), blur(y)
    sxx, syy, sxy = blur(x * x) - mx**2, blur(y * y) - my**2, blur(x * y) - mx * my
    return float(np.mean((2 * mx * my + c1) * (2 * sxy + c2) / ((mx**2 + my**2 + c1) * (sxx + syy + c2))))


def crop_box(plan, frame: int, crop: tuple[int, int]) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) pixels of the crop around the first actor's chest, inside the frame."""
    k = plan.path.intrinsics
    w, h = crop
    if plan.scene.actors:
        actor = plan.scene.actors[0]
        chest = actor.root_path[frame + 1] + [0.0, 0.0, actor.focus_height_m]
        uv, z = project(chest, k.K, invert_rigid(plan.path.cam2world("left", frame)))
        cx, cy = (uv if z > 0 else (k.width / 2, k.height / 2))
    else:
        cx, cy = k.width / 2, k.height / 2
    x0 = int(np.clip(round(cx - w / 2), 0, k.width - w))
    y0 = int(np.clip(round(cy - h / 2), 0, k.height - h))
    return x0, y0, x0 + w, y0 + h


def _set_border(scene, box: tuple[int, int, int, int], width: int, height: int) -> None:
    """Cycles' border region: x from the left, y from the bottom, as fractions of the frame."""
    x0, y0, x1, y1 = box
    r = scene.render
    r.use_border = r.use_crop_to_border = True
    r.border_min_x, r.border_max_x = x0 / width, x1 / width
    r.border_min_y, r.border_max_y = 1.0 - y1 / height, 1.0 - y0 / height


def measure_scene(scene_name: str, seed: int, frame: int, size: tuple[int, int], crop: tuple[int, int],
                  samples: list[int], configs: list[str], reference_samples: int, device: str = "auto") -> list[dict]:
    from dr_render.backends.blender.renderer import BlenderRenderer, configure_sampling

    base = settings_for("reference", width=size[0], height=size[1], n_frames=frame + 1, device=device)
    plan = plan_sequence(scene_name, seed, base)
    box = crop_box(plan, frame, crop)
    with tempfile.TemporaryDirectory() as tmp:
        renderer = BlenderRenderer(plan.scene, plan.path, base, Path(tmp) / "blender.log")
        _set_border(renderer.scene, box, *size)

        def render(settings: RenderSettings):
            configure_sampling(renderer.scene, settings)
            started = time.perf_counter()
            view = renderer.render_frame(frame, views=("left",))["left"]
            return view, time.perf_counter() - started

        reference, _ = render(replace(base, samples=reference_samples, adaptive_threshold=0.0))
        ev = exposure_ev([reference.rgb_linear], [reference.depth_m > 0])
        truth = linear_to_srgb8(reference.rgb_linear, ev)
        rows = []
        for name in configs:
            for spp in samples:
                settings = replace(base, samples=spp, **CONFIGS[name])
                view, wall = render(settings)
                image = linear_to_srgb8(view.rgb_linear, ev)
                rows.append({"scene": scene_name, "seed": seed, "frame": frame, "size": list(size), "crop": box,
                             "reference_samples": reference_samples, "config": name,
                             "samples": spp, "cycles_s": view.render_seconds, "wall_s": wall,
                             "frame_s": full_frame_seconds(view, box, size),
                             "psnr": psnr(image, truth), "ssim": ssim(image, truth)})
                print(f"{scene_name:16s} {name:14s} {spp:4d} {view.render_seconds:8.2f} {rows[-1]['frame_s']:8.1f} "
                      f"{rows[-1]['psnr']:7.2f} "
                      f"{rows[-1]['ssim']:6.4f}", flush=True)
        renderer.close()
    return rows


def full_frame_seconds(view, box: tuple[int, int, int, int], size: tuple[int, int]) -> float:
    """Cycles seconds of the whole view, estimated from the crop: the image layer's tracing and
    denoising scale with the pixels, the syncs and the single-sample layer are paid once."""
    area = (box[2] - box[0]) * (box[3] - box[1])
    return view.render_seconds + view.image_trace_seconds * (size[0] * size[1] / area - 1.0)


KNEE_DB = 2.0  # doubling the samples buys 1.4-2.5 dB here: the knee is where little of that is left


def medians(rows: list[dict]) -> list[dict]:
    """Per configuration and sample count, medians over the scenes; ``knee`` on the cheapest
    row of each configuration within KNEE_DB of its best median PSNR."""
    keys = sorted({(r["config"], r["samples"]) for r in rows}, key=lambda k: (list(CONFIGS).index(k[0]), k[1]))
    out = []
    for config, spp in keys:
        sel = [r for r in rows if r["config"] == config and r["samples"] == spp]
        out.append({"config": config, "samples": spp, **{k: float(np.median([r[k] for r in sel]))
                                                        for k in ("cycles_s", "frame_s", "psnr", "ssim")}})
    for config in {m["config"] for m in out}:
        mine = [m for m in out if m["config"] == config]
        best = max(m["psnr"] for m in mine)
        min((m for m in mine if m["psnr"] >= best - KNEE_DB), key=lambda m: m["frame_s"])["knee"] = True
    return out


def cheapest(table: list[dict], min_psnr: float) -> dict | None:
    ok = [m for m in table if m["psnr"] >= min_psnr]
    return min(ok, key=lambda m: m["frame_s"]) if ok else None


PALETTE = [(180, 60, 30), (30, 120, 30), (40, 40, 200), (0, 140, 200), (160, 0, 160), (90, 90, 90),
           (0, 90, 160), (130, 100, 0), (200, 0, 90), (0, 0, 0), (60, 160, 120), (120, 40, 200)]  # BGR


def plot(table: list[dict], path: Path, title: str, bar_db: float | None = None) -> None:
    """PSNR against seconds per view (log scale), one line per configuration, knees circled,
    the preset's bar dashed; drawn with OpenCV (no plotting library in the environment)."""
    w, h, pad, legend = 1100, 560, 70, 290
    img = np.full((h, w, 3), 255, np.uint8)
    secs = np.log10([m["frame_s"] for m in table])
    db = np.array([m["psnr"] for m in table])
    sx0, sx1, dy0, dy1 = secs.min() - 0.05, secs.max() + 0.05, np.floor(db.min()) - 1, np.ceil(db.max()) + 1
    right = w - legend

    def to_px(s, d):
        return (int(pad + (s - sx0) / (sx1 - sx0) * (right - 2 * pad)), int(h - pad - (d - dy0) / (dy1 - dy0) * (h - 2 * pad)))

    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.rectangle(img, (pad, pad), (right - pad, h - pad), (0, 0, 0), 1)
    for d in range(int(dy0), int(dy1) + 1, 2):
        cv2.putText(img, f"{d}", (pad - 35, to_px(sx0, d)[1] + 5), font, 0.45, (0, 0, 0), 1)
    step = 0.25 if sx1 - sx0 > 1.0 else 0.1
    for s in np.arange(np.ceil(sx0 / step) * step, sx1, step):
        value = 10**s
        cv2.putText(img, f"{value:.0f}" if value >= 10 else f"{value:.2g}", (to_px(s, dy0)[0] - 12, h - pad + 20), font,
                    0.45, (0, 0, 0), 1)
    if bar_db is not None and dy0 < bar_db < dy1:
        y = to_px(sx0, bar_db)[1]
        for x in range(pad, right - pad, 12):
            cv2.line(img, (x, y), (min(x + 6, right - pad), y), (0, 0, 0), 1)
        cv2.putText(img, f"{bar_db:g} dB", (right - pad - 60, y - 6), font, 0.45, (0, 0, 0), 1)
    cv2.putText(img, title, (pad, pad - 25), font, 0.55, (0, 0, 0), 1)
    cv2.putText(img, "Cycles s per view, full frame (log)  /  median PSNR dB (circles: knees)", (pad, h - 20), font,
                0.5, (0, 0, 0), 1)
    for i, config in enumerate(dict.fromkeys(m["config"] for m in table)):
        colour = PALETTE[i % len(PALETTE)]
        mine = [m for m in table if m["config"] == config]
        pts = [to_px(np.log10(m["frame_s"]), m["psnr"]) for m in mine]
        cv2.polylines(img, [np.array(pts, np.int32)], False, colour, 2)
        for m, pt in zip(mine, pts):
            cv2.circle(img, pt, 6 if m.get("knee") else 2, colour, 2 if m.get("knee") else -1)
        cv2.line(img, (right - 10, pad + 14 + 22 * i), (right + 20, pad + 14 + 22 * i), colour, 2)
        cv2.putText(img, config, (right + 28, pad + 19 + 22 * i), font, 0.5, colour, 1)
    cv2.imwrite(str(path), img)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--size", default="1280x720")
    p.add_argument("--crop", default="192x108")
    p.add_argument("--scenes", nargs="+", default=list(SCENES))
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--frame", type=int, default=1)
    p.add_argument("--samples", type=int, nargs="+", default=[4, 8, 16, 32, 64])
    p.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    p.add_argument("--reference-samples", type=int, default=1024)
    p.add_argument("--min-psnr", type=float, default=36.0, help="the preset's bar: cheapest row at or above it")
    p.add_argument("--device", default="auto", choices=DEVICES)
    p.add_argument("--json", type=Path, help="write every row and the medians here")
    p.add_argument("--from-json", type=Path, help="read the rows of an earlier run instead of rendering")
    p.add_argument("--plot", type=Path)
    args = p.parse_args()
    size, crop = parse_resolution(args.size), parse_resolution(args.crop)
    if args.from_json:
        rows = json.loads(args.from_json.read_text())["rows"]
        args.scenes, args.samples = sorted({r["scene"] for r in rows}), sorted({r["samples"] for r in rows})
        x0, y0, x1, y1 = rows[0]["crop"]
        args.size, args.crop = "{}x{}".format(*rows[0]["size"]), f"{x1 - x0}x{y1 - y0}"
        args.reference_samples = rows[0]["reference_samples"]
    else:
        print(f"{'scene':16s} {'config':14s} {'spp':>4s} {'crop s':>8s} {'frame s':>8s} {'PSNR':>7s} {'SSIM':>6s}")
        rows = [r for scene in args.scenes
                for r in measure_scene(scene, args.seed, args.frame, size, crop, args.samples, args.configs,
                                       args.reference_samples, args.device)]
    table = medians(rows)
    today64 = next((m for m in table if m["config"] == "today" and m["samples"] == max(args.samples)), None)
    print(f"\nmedians over {len(args.scenes)} scenes, {args.size}, crop {args.crop}, reference "
          f"{args.reference_samples} spp" + (f"; cost relative to today at {today64['samples']} spp" if today64 else ""))
    for m in table:
        rel = f"{m['frame_s'] / today64['frame_s']:6.3f}" if today64 else ""
        print(f"{m['config']:28s} {m['samples']:4d} {m['cycles_s']:8.2f} {m['frame_s']:8.1f} {rel} {m['psnr']:7.2f} "
              f"{m['ssim']:6.4f}"
              f"{'  <- knee' if m.get('knee') else ''}")
    choice = cheapest(table, args.min_psnr)
    print(f"cheapest at >= {args.min_psnr} dB: " + (f"{choice['config']} at {choice['samples']} spp, "
                                                     f"{choice['frame_s']:.1f} s per view, {choice['psnr']:.2f} dB" if choice else "none"))
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "medians": table}, indent=1))
    if args.plot:
        plot(table, args.plot, f"{args.size}, crop {args.crop}, {len(args.scenes)} scenes, vs {args.reference_samples} spp",
             args.min_psnr)


if __name__ == "__main__":
    main()
