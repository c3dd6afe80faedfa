"""Trajectory sampler: a smooth handheld stereo camera path for a scene and its cast.

Presets live in ``trajectories/*.toml``; each names ranges that are sampled per seed.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .assembly import frame_times
from .assembly.types import AssembledScene
from .cameras import Intrinsics, StereoCameraPath, look_at
from .errors import DrRenderError
from .paths import TRAJECTORIES_DIR
from .seeding import rng_for

MIN_ACTOR_VISIBILITY = 0.9  # share of frames in which every actor's focus point is in the image


class TrajectoryError(DrRenderError):
    pass


@dataclass(frozen=True)
class TrajectoryPreset:
    name: str
    description: str
    height_m: tuple[float, float]
    distance_m: tuple[float, float]
    drift_amplitude_m: tuple[float, float]
    drift_period_s: tuple[float, float]
    look_lag_s: float
    shake_deg: tuple[float, float]
    hfov_deg: tuple[float, float]
    baseline_m: tuple[float, float]
    clearance_m: float
    actor_distance_m: float


def known_presets(folder: Path = TRAJECTORIES_DIR) -> list[str]:
    return sorted(p.stem for p in folder.glob("*.toml"))


def load_preset(name: str, folder: Path = TRAJECTORIES_DIR) -> TrajectoryPreset:
    path = folder / f"{name}.toml"
    if not path.is_file():
        raise TrajectoryError(f"unknown trajectory preset {name!r}; known presets: {', '.join(known_presets(folder))}")
    with path.open("rb") as fh:
        data = tomllib.load(fh)
    fields = TrajectoryPreset.__dataclass_fields__
    unknown = sorted(set(data) - set(fields))
    missing = sorted(set(fields) - set(data))
    if unknown or missing:
        raise TrajectoryError(f"{path}: unknown keys {unknown}, missing keys {missing}")
    values = {k: tuple(float(x) for x in v) if isinstance(v, list) else v for k, v in data.items()}
    return TrajectoryPreset(**values)


def _band_limited(rng: np.random.Generator, times: np.ndarray, freqs: tuple[float, float], n: int) -> np.ndarray:
    """Smooth zero-mean noise with unit RMS and a 1/f amplitude spectrum (like a hand), not white."""
    f = rng.uniform(*freqs, n)
    amp = 1.0 / f
    phase = rng.uniform(0, 2 * np.pi, n)
    signal = (amp[None, :] * np.sin(2 * np.pi * f[None, :] * times[:, None] + phase[None, :])).sum(axis=1)
    return signal / np.sqrt(0.5 * np.sum(amp**2))


def _rotation(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (0, 2), (0, 1)][axis]
    r = np.eye(4)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _focus_track(scene: AssembledScene) -> np.ndarray:
    """Where the operator aims (T, 3): the actors' centroid at chest height, or the room centre."""
    n = scene.n_frames + 2
    if not scene.actors:
        lo, hi = np.array(scene.room_bounds[0]), np.array(scene.room_bounds[1])
        centre = (lo + hi) / 2
        centre[2] = 1.0
        return np.repeat(centre[None], n, axis=0)
    pts = [a.root_path + [0.0, 0.0, a.focus_height_m] for a in scene.actors]
    return np.mean(pts, axis=0)


def _lagged(track: np.ndarray, fps: float, lag_s: float) -> np.ndarray:
    """Causal exponential smoothing: the operator reacts with a delay."""
    alpha = 1.0 - np.exp(-1.0 / (fps * lag_s)) if lag_s > 0 else 1.0
    out = np.empty_like(track)
    out[0] = track[0]
    for k in range(1, len(track)):
        out[k] = out[k - 1] + alpha * (track[k] - out[k - 1])
    return out


def sample_camera_path(scene: AssembledScene, seed: int, width: int, height: int,
                       preset: TrajectoryPreset, attempts: int = 300) -> tuple[StereoCameraPath, dict]:
    """A stereo path for ``scene`` and its parameters (for the metadata)."""
    rng = rng_for(seed, f"trajectory/{preset.name}")
    baseline = float(rng.uniform(*preset.baseline_m))
    hfov = float(rng.uniform(*preset.hfov_deg))
    intrinsics = Intrinsics.from_hfov(width, height, hfov)
    times = frame_times(scene.n_frames, scene.fps)
    focus = _focus_track(scene)
    target = _lagged(focus, scene.fps, preset.look_lag_s)
    anchors = _anchor_candidates(scene, focus[1, :2], preset, rng)
    rejected = {"walls or furniture": 0, "too close to an actor": 0, "actors out of view": 0}
    for attempt in range(attempts):
        cam_height = rng.uniform(*preset.height_m)
        anchor = anchors[rng.integers(min(len(anchors), 20 + attempt))]  # widen the choice as attempts fail
        distance = float(np.linalg.norm(anchor - focus[1, :2]))
        amplitude = rng.uniform(*preset.drift_amplitude_m) * (1.0 - 0.8 * attempt / attempts)
        drift = np.stack([
            _band_limited(rng, times, (1 / preset.drift_period_s[1], 1 / preset.drift_period_s[0]), 3) for _ in range(2)
        ], axis=1) * amplitude / np.sqrt(2)
        bob = 0.01 * _band_limited(rng, times, (0.2, 0.8), 3)
        centres = np.column_stack([anchor + drift, cam_height + bob])
        shake_rms = np.radians(rng.uniform(*preset.shake_deg))
        shake = [shake_rms * _band_limited(rng, times, (0.3, 3.0), 6) for _ in range(3)]
        left = np.stack([
            look_at(c, t) @ _rotation(0, shake[0][k]) @ _rotation(1, shake[1][k]) @ _rotation(2, 0.5 * shake[2][k])
            for k, (c, t) in enumerate(zip(centres, target))
        ])
        right_centres = centres + baseline * left[:, :3, 0]
        if (np.any(scene.occupancy.clearance_at(centres[:, :2]) < preset.clearance_m)
                or np.any(scene.occupancy.clearance_at(right_centres[:, :2]) < preset.clearance_m)):
            rejected["walls or furniture"] += 1
            continue
        if any(np.min(np.linalg.norm(centres[:, :2] - a.root_path[:, :2], axis=1)) < preset.actor_distance_m
               for a in scene.actors):
            rejected["too close to an actor"] += 1
            continue
        if not _actors_visible(scene, left, intrinsics):
            rejected["actors out of view"] += 1
            continue
        path = StereoCameraPath(intrinsics, baseline, scene.fps, left)
        params = {"preset": preset.name, "baseline_m": baseline, "hfov_deg": hfov, "height_m": float(cam_height),
                  "distance_m": float(distance), "drift_amplitude_m": float(amplitude),
                  "shake_rms_deg": float(np.degrees(shake_rms))}
        return path, params
    raise TrajectoryError(
        f"no camera path found for scene {scene.name!r} seed {seed} in {attempts} attempts "
        f"(rejected: {', '.join(f'{k} {v}' for k, v in rejected.items())}); try another seed or fewer actors"
    )


def _anchor_candidates(scene: AssembledScene, focus_xy: np.ndarray, preset: TrajectoryPreset,
                       rng: np.random.Generator) -> np.ndarray:
    """Free floor points for the camera's resting position, those whose distance to the
    action is closest to the preset's range first (in random order within equal preference)."""
    cells = scene.occupancy.free_cells_xy(preset.clearance_m + 0.1)
    if len(cells) == 0:
        raise TrajectoryError(f"scene {scene.name!r} has no free floor space for the camera")
    if scene.actors:  # keep out of every actor's way for the whole sequence
        walked = np.concatenate([a.root_path[::5, :2] for a in scene.actors])
        gap = np.min(np.linalg.norm(cells[:, None, :] - walked[None, :, :], axis=2), axis=1)
        clear = gap >= preset.actor_distance_m + preset.drift_amplitude_m[1]
        if clear.any():
            cells = cells[clear]
    dist = np.linalg.norm(cells - focus_xy, axis=1)
    lo, hi = preset.distance_m
    off_range = np.maximum(lo - dist, 0.0) + np.maximum(dist - hi, 0.0)
    order = rng.permutation(len(cells))
    cells, off_range = cells[order], off_range[order]
    return cells[np.argsort(np.round(off_range, 1), kind="stable")]


def _actors_visible(scene: AssembledScene, left_cam2world: np.ndarray, intrinsics: Intrinsics) -> bool:
    """Every actor's focus point is inside the left image in enough of the frames."""
    world2cam = np.linalg.inv(left_cam2world[1:-1])  # (T, 4, 4)
    for actor in scene.actors:
        pts = actor.root_path[1:-1] + [0.0, 0.0, actor.focus_height_m]
        cam = np.einsum("tij,tj->ti", world2cam[:, :3, :3], pts) + world2cam[:, :3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = intrinsics.fx * cam[:, 0] / cam[:, 2] + intrinsics.cx
            v = intrinsics.fy * cam[:, 1] / cam[:, 2] + intrinsics.cy
        inside = (cam[:, 2] > 0) & (u >= 0) & (u < intrinsics.width) & (v >= 0) & (v < intrinsics.height)
        if inside.mean() < MIN_ACTOR_VISIBILITY:
            return False
    return True
