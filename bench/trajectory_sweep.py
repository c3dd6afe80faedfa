"""How often each camera path preset finds a path, and its peak dynamics, over every named
scene (the figures in docs/TRAJECTORIES.md).

Usage: .venv/bin/python bench/trajectory_sweep.py [--seeds 0 1] [--frames 300] [--plans]

``--plans`` plans whole sequences instead (``pipeline.plan_sequence`` with the default settings
but for ``--frames``: the ``auto`` preset, re-blocking the cast and filming fewer actors where no
path fits) and counts the seeds filmed at once, re-blocked, with fewer actors, and lost.
"""

from __future__ import annotations

import argparse
import time

from dr_render.assembly import assemble
from dr_render.spec import known_scenes, load_spec
from dr_render.trajectory import TrajectoryError, load_preset, sample_camera_path, sample_rig_path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--plans", action="store_true", help="plan whole sequences: re-blocked, fewer actors, lost")
    args = p.parse_args()
    if args.plans:
        return sweep_plans(args.seeds, args.frames)
    scenes = [(name, seed, assemble(load_spec(name), seed, args.frames, 30.0)) for name in known_scenes() for seed in args.seeds]
    for preset_name in ("handheld", "static", "ar_glasses", "orbit"):
        preset = load_preset(preset_name)
        found, peaks, visibility = 0, {"speed": 0.0, "accel": 0.0, "jerk": 0.0}, 1.0
        for name, seed, scene in scenes:
            try:
                _, params = sample_camera_path(scene, seed, 320, 180, preset)
            except TrajectoryError:
                continue
            found += 1
            peaks = {k: max(v, params["peak_dynamics"][k]) for k, v in peaks.items()}
            visibility = min([visibility, *params["actor_visibility"].values()])
        print(f"{preset_name:10s} found {found}/{len(scenes)}  peak speed {peaks['speed']:.2f} m/s  "
              f"accel {peaks['accel']:.1f} m/s^2  jerk {peaks['jerk']:.0f} m/s^3  lowest actor visibility {visibility:.2f}")
    missed = 0
    for name, seed, scene in scenes:
        try:
            sample_rig_path(scene, seed, 320, 180, "auto")
        except TrajectoryError:
            missed += 1
    print(f"auto       found {len(scenes) - missed}/{len(scenes)} (falling back to the next preset where one fails)")


def sweep_plans(seeds: list[int], frames: int) -> None:
    from dr_render.pipeline import plan_sequence
    from dr_render.settings import settings_for

    settings = settings_for("reference", n_frames=frames)
    outcomes: dict[str, list[str]] = {"at once": [], "re-blocked": [], "fewer actors": [], "lost": []}
    started = time.perf_counter()
    for seed in seeds:
        for name in known_scenes():
            try:
                plan = plan_sequence(name, seed, settings)
            except TrajectoryError as exc:
                outcomes["lost"].append(f"{name} seed {seed}: {str(exc)[:160]}")
                continue
            fewer = "actors_sampled" in plan.scene.params
            kind = "fewer actors" if fewer else "re-blocked" if plan.sampled.get("reblocked") else "at once"
            outcomes[kind].append(f"{name} seed {seed}" + (f" (blocking {plan.sampled['reblocked']})"
                                                          if plan.sampled.get("reblocked") else ""))
            print(f"{name} seed {seed}: {kind}", flush=True)
    total = sum(len(v) for v in outcomes.values())
    print(f"{total} plans of {frames} frames in {time.perf_counter() - started:.0f} s: " +
          ", ".join(f"{k} {len(v)}" for k, v in outcomes.items()))
    for kind in ("re-blocked", "fewer actors", "lost"):
        for line in outcomes[kind]:
            print(f"  {kind}: {line}")


if __name__ == "__main__":
    main()
