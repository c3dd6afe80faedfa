"""Trajectory sampler: stereo camera paths that look like a person filming the action.

Presets live in ``trajectories/*.toml`` (docs/TRAJECTORIES.md); each names a motion model
(``drift``: standing and wandering slightly, ``walk``: walking a loop through the room,
``orbit``: circling the actors) and ranges that are sampled per seed. Every path is checked
against the floor map, the actors and the preset's speed, acceleration and jerk bounds.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .assembly import frame_times
from .assembly.actors import sample_walk_loop
from .assembly.locomotion import NoRoomError
from .assembly.types import AssembledScene, OccupancyGrid
from .cameras import Intrinsics, StereoCameraPath, look_at
from .errors import DrRenderError
from .paths import TRAJECTORIES_DIR
from .io.reading import reading
from .seeding import rng_for

MIN_ACTOR_VISIBILITY = 0.9  # share of frames in which every actor's focus point is in the image
MOTIONS = {
    "drift": ("distance_m", "drift_amplitude_m", "drift_period_s"),
    "walk": ("walk_speed_mps", "step_hz", "bob_m"),
    "orbit": ("orbit_radius_m", "orbit_deg_per_s", "orbit_arc_deg"),
}
AUTO = "auto"

Range = tuple[float, float]


class TrajectoryError(DrRenderError):
    pass


@dataclass(frozen=True)
class TrajectoryPreset:
    name: str
    description: str
    motion: str
    weight: float
    height_m: Range
    hfov_deg: Range
    baseline_m: Range
    look_lag_s: float
    reframe_margin: float
    shake_deg: Range
    shake_m: Range
    clearance_m: float
    actor_distance_m: float
    max_speed_mps: float
    max_accel_mps2: float
    max_jerk_mps3: float
    distance_m: Range | None = None
    drift_amplitude_m: Range | None = None
    drift_period_s: Range | None = None
    walk_speed_mps: Range | None = None
    step_hz: Range | None = None
    bob_m: Range | None = None
    orbit_radius_m: Range | None = None
    orbit_deg_per_s: Range | None = None
    orbit_arc_deg: Range | None = None


def known_presets(folder: Path = TRAJECTORIES_DIR) -> list[str]:
    return sorted(p.stem for p in folder.glob("*.toml"))


def load_preset(name: str, folder: Path = TRAJECTORIES_DIR) -> TrajectoryPreset:
    path = folder / f"{name}.toml"
    if not path.is_file():
        raise TrajectoryError(f"unknown trajectory preset {name!r}; known presets: {', '.join(known_presets(folder))}"
                              f" (or '{AUTO}': chosen by seed)")
    with reading(path, "trajectory preset (TOML)"):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    allowed = {f.name for f in fields(TrajectoryPreset)}
    required = {f.name for f in fields(TrajectoryPreset) if f.default is not None} | set(MOTIONS.get(data.get("motion"), ()))
    unknown, missing = sorted(set(data) - allowed), sorted(required - set(data))
    if data.get("motion") not in MOTIONS:
        raise TrajectoryError(f"{path}: 'motion' must be one of {', '.join(MOTIONS)}")
    if unknown or missing:
        raise TrajectoryError(f"{path}: unknown keys {unknown}, missing keys {missing}")
    values = {k: _preset_value(path, k, v) for k, v in data.items()}
    if values["name"] != name:
        raise TrajectoryError(f"{path}: 'name' is {values['name']!r} but the file is named {name!r}")
    return TrajectoryPreset(**values)


TEXT_KEYS = ("name", "description", "motion")


def _preset_value(path: Path, key: str, value):
    """A preset's text as it is; its numbers finite and not negative, ranges as [min, max] with
    min <= max: a NaN would pass every comparison below and fly the camera off the map."""
    if key in TEXT_KEYS:
        if not isinstance(value, str):
            raise TrajectoryError(f"{path}: '{key}' must be text, got {value!r}")
        return value
    numbers = value if isinstance(value, list) else [value]
    if not numbers or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x) and x >= 0
                              for x in numbers):
        raise TrajectoryError(f"{path}: '{key}' must be a number >= 0 or a [min, max] range of them, got {value!r}")
    if isinstance(value, list):
        if len(value) != 2 or value[0] > value[1]:
            raise TrajectoryError(f"{path}: '{key}' must be a [min, max] range with min <= max, got {value!r}")
        return tuple(float(x) for x in value)
    return float(value)


def preset_candidates(name: str, seed: int) -> list[TrajectoryPreset]:
    """The named preset; for ``auto`` every preset in an order drawn by seed with the presets'
    weights (the first is the choice, the others are fallbacks for rooms where it finds no path)."""
    if name != AUTO:
        return [load_preset(name)]
    presets = [load_preset(n) for n in known_presets()]
    weights = np.array([p.weight for p in presets], float)
    order = rng_for(seed, "trajectory/choice").choice(len(presets), size=len(presets), replace=False,
                                                     p=weights / weights.sum())
    return [presets[i] for i in order]


def sample_rig_path(scene: AssembledScene, seed: int, width: int, height: int,
                    trajectory: str) -> tuple[StereoCameraPath, dict]:
    """A path from the named preset, or for ``auto`` from the first seeded choice that fits the room."""
    errors = []
    for preset in preset_candidates(trajectory, seed):
        try:
            return sample_camera_path(scene, seed, width, height, preset)
        except TrajectoryError as exc:
            errors.append(str(exc))
    raise TrajectoryError("; ".join(errors))


def _band_limited(rng: np.random.Generator, times: np.ndarray, freqs: Range, n: int) -> np.ndarray:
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


def focus_track(scene: AssembledScene) -> np.ndarray:
    """Where the operator wants to aim (T, 3): the actors' centroid at chest height, or the room centre."""
    n = scene.n_frames + 2
    if not scene.actors:
        lo, hi = np.array(scene.room_bounds[0]), np.array(scene.room_bounds[1])
        centre = (lo + hi) / 2
        centre[2] = 1.0
        return np.repeat(centre[None], n, axis=0)
    return np.mean([a.root_path + [0.0, 0.0, a.focus_height_m] for a in scene.actors], axis=0)


def _aim(centres: np.ndarray, focus: np.ndarray, fps: float, lag_s: float, margin_rad: float) -> np.ndarray:
    """Look-at points of an operator who follows the action with a lag and catches up four
    times faster once it drifts ``margin_rad`` off the view axis; smoothed so that the
    orientation has no kinks."""
    slow = 1.0 - np.exp(-1.0 / (fps * lag_s))
    fast = 1.0 - np.exp(-4.0 / (fps * lag_s))
    out = np.empty_like(focus)
    out[0] = focus[0]
    for k in range(1, len(focus)):
        a, b = out[k - 1] - centres[k], focus[k] - centres[k]
        angle = np.arccos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-12), -1.0, 1.0))
        gain = slow + (fast - slow) * np.clip(angle / margin_rad - 1.0, 0.0, 1.0)
        out[k] = out[k - 1] + gain * (focus[k] - out[k - 1])
    kernel = np.exp(-0.5 * (np.arange(-6, 7) / 2.0) ** 2)
    kernel /= kernel.sum()
    padded = np.pad(out, ((6, 6), (0, 0)), mode="edge")
    return np.stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(3)], axis=1)


def _drift_centres(rng, preset, times, anchor, height) -> tuple[np.ndarray, dict]:
    amplitude = rng.uniform(*preset.drift_amplitude_m)
    band = (1 / preset.drift_period_s[1], 1 / preset.drift_period_s[0])
    drift = np.stack([_band_limited(rng, times, band, 3) for _ in range(2)], axis=1) * amplitude / np.sqrt(2)
    bob = 0.05 * amplitude * _band_limited(rng, times, band, 3)  # hands rise and sink far less than they wander
    return np.column_stack([anchor + drift, height + bob]), {"drift_amplitude_m": float(amplitude)}


WALK_ACCEL_MPS2 = 0.6  # how quickly the walker slows down for an actor and picks up again


def _walk_centres(rng, preset, times, loop, height, actors_xy: np.ndarray) -> tuple[np.ndarray, dict]:
    """Walk ``loop`` at a cruising speed, slowing to a stop (bounded deceleration) while an
    actor stands in the way and walking on once it has passed; head bob follows the steps."""
    speed, step_hz, bob = rng.uniform(*preset.walk_speed_mps), rng.uniform(*preset.step_hz), rng.uniform(*preset.bob_m)
    closed = np.vstack([loop, loop[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])

    def at(dist):
        dist = np.asarray(dist) % arc[-1]
        return np.stack([np.interp(dist, arc, closed[:, 0]), np.interp(dist, arc, closed[:, 1])], axis=-1)

    dt = times[1] - times[0]
    keep = preset.actor_distance_m + 0.4
    s, v = np.empty(len(times)), speed
    s[0] = rng.uniform(0, arc[-1])
    for k in range(1, len(times)):
        ahead = at(s[k - 1] + np.linspace(0.0, 0.5, 6))  # the next half metre of the path
        blocked = actors_xy.shape[1] > 0 and np.min(np.linalg.norm(ahead[:, None] - actors_xy[k][None], axis=-1)) < keep
        v += np.clip((0.0 if blocked else speed) - v, -WALK_ACCEL_MPS2 * dt, WALK_ACCEL_MPS2 * dt)
        s[k] = s[k - 1] + v * dt
    xy = at(s)
    tangent = at(s + 0.05) - xy
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True) + 1e-12
    lateral = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    step_phase = 2 * np.pi * step_hz * np.concatenate([[0.0], np.cumsum(np.diff(s))]) / speed + rng.uniform(0, 2 * np.pi)
    gait = np.clip(np.gradient(s) / dt / speed, 0.0, 1.0)  # no bob while standing
    z = height + gait * bob * np.sin(step_phase)  # up and down once per step
    sway = gait * 0.5 * bob * np.sin(0.5 * step_phase)  # side to side once per stride
    params = {"walk_speed_mps": float(speed), "step_hz": float(step_hz), "bob_m": float(bob),
              "stopped_share": float(np.mean(gait < 0.1))}
    return np.column_stack([xy + sway[:, None] * lateral, z]), params


def _without_actor_paths(scene: AssembledScene, keep_m: float) -> OccupancyGrid:
    """The floor map with every cell closer than ``keep_m`` to an actor's path marked occupied."""
    occ = scene.occupancy
    if not scene.actors:
        return occ
    rows, cols = occ.clearance_m.shape
    centres = np.stack(np.meshgrid(occ.origin_xy[0] + (np.arange(cols) + 0.5) * occ.cell_m,
                                   occ.origin_xy[1] + (np.arange(rows) + 0.5) * occ.cell_m), axis=-1).reshape(-1, 2)
    walked = np.concatenate([a.root_path[::3, :2] for a in scene.actors])
    near = np.zeros(len(centres), bool)
    for chunk in np.array_split(np.arange(len(centres)), max(1, len(centres) // 4096)):
        near[chunk] = np.min(np.linalg.norm(centres[chunk, None] - walked[None], axis=-1), axis=1) < keep_m
    clearance = np.where(near.reshape(rows, cols), 0.0, occ.clearance_m).astype(np.float32)
    return OccupancyGrid(occ.origin_xy, occ.cell_m, clearance, occ.see_through)


def _free_arcs(scene: AssembledScene, centre: np.ndarray, radius: float, arc: float, clearance: float) -> np.ndarray:
    """Start angles from which an arc of ``arc`` radians at ``radius`` around ``centre`` stays clear."""
    starts = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    offsets = np.linspace(0.0, arc, 24)
    angles = starts[:, None] + offsets[None, :]
    pts = centre + radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    return starts[np.all(scene.occupancy.clearance_at(pts) >= clearance + 0.05, axis=1)]


def _orbit_centres(rng, preset, times, centre, height, scene: AssembledScene,
                   shrink: float) -> tuple[np.ndarray, dict] | None:
    """Circle the action on a free arc, swinging back and forth along it if the sequence is
    long enough to reach its end (rooms are rarely free all the way round). ``shrink`` (1 .. 0.5)
    narrows radius and arc as attempts fail."""
    radius = rng.uniform(*preset.orbit_radius_m) * (0.6 + 0.4 * shrink)
    omega = np.radians(rng.uniform(*preset.orbit_deg_per_s))
    arc = np.radians(rng.uniform(*preset.orbit_arc_deg)) * shrink
    starts = _free_arcs(scene, centre, radius, arc, preset.clearance_m)
    if len(starts) == 0:
        return None
    start = starts[rng.integers(len(starts))]
    period = np.pi * arc / omega  # a swing of amplitude arc/2 whose peak angular speed is omega
    phase = rng.uniform(0, 2 * np.pi)
    angle = start + 0.5 * arc * (1.0 + np.sin(2 * np.pi * (times - times[0]) / period + phase))
    xy = centre + radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    params = {"orbit_radius_m": float(radius), "orbit_deg_per_s": float(np.degrees(omega)),
              "orbit_arc_deg": float(np.degrees(arc))}
    return np.column_stack([xy, np.full(len(times), height)]), params


def path_dynamics(centres: np.ndarray, fps: float) -> dict[str, float]:
    """Peak speed (m/s), acceleration (m/s^2) and jerk (m/s^3) of camera centres sampled at ``fps``."""
    out = {}
    for name, order in (("speed", 1), ("accel", 2), ("jerk", 3)):
        steps = np.linalg.norm(np.diff(centres, n=order, axis=0), axis=1)
        out[name] = float(steps.max() * fps**order) if len(steps) else 0.0  # too few frames to tell
    return out


def sample_camera_path(scene: AssembledScene, seed: int, width: int, height: int,
                       preset: TrajectoryPreset, attempts: int = 300) -> tuple[StereoCameraPath, dict]:
    """A stereo path for ``scene`` following ``preset``, and its sampled parameters."""
    rng = rng_for(seed, f"trajectory/{preset.name}")
    baseline = float(rng.uniform(*preset.baseline_m))
    hfov = float(rng.uniform(*preset.hfov_deg))
    intrinsics = Intrinsics.from_hfov(width, height, hfov)
    times = frame_times(scene.n_frames, scene.fps)
    focus = focus_track(scene)
    centroid = focus[:, :2].mean(axis=0)
    anchors = _anchor_candidates(scene, focus[1, :2], preset, rng) if preset.motion == "drift" else None
    away_from_actors = _without_actor_paths(scene, preset.actor_distance_m + 0.2) if preset.motion == "walk" else None
    actors_xy = np.stack([a.root_path[:, :2] for a in scene.actors], axis=1) if scene.actors else np.zeros((len(times), 0, 2))
    rejected = {"walls or furniture": 0, "too close to an actor": 0, "actors out of view": 0, "too jerky": 0}
    for attempt in range(attempts):
        cam_height = float(rng.uniform(*preset.height_m))
        if preset.motion == "drift":
            anchor = anchors[rng.integers(min(len(anchors), 20 + attempt))]  # widen the choice as attempts fail
            centres, motion = _drift_centres(rng, preset, times, anchor, cam_height)
        elif preset.motion == "walk":
            try:  # alternately: a loop that keeps out of the actors' paths, or one near the action
                grid = away_from_actors if attempt % 2 == 0 else scene.occupancy
                loop = sample_walk_loop(grid, rng, near=None if attempt % 2 == 0 else centroid,
                                        clearance_m=preset.clearance_m + 0.05)
            except NoRoomError:
                rejected["walls or furniture"] += 1
                continue
            centres, motion = _walk_centres(rng, preset, times, loop, cam_height, actors_xy)
        else:
            orbit = _orbit_centres(rng, preset, times, centroid, cam_height, scene, 1.0 - 0.5 * attempt / attempts)
            if orbit is None:
                rejected["walls or furniture"] += 1
                continue
            centres, motion = orbit
        shake_m = rng.uniform(*preset.shake_m)
        centres = centres + shake_m * np.stack([_band_limited(rng, times, (0.5, 3.0), 4) for _ in range(3)], axis=1)
        shake_rms = np.radians(rng.uniform(*preset.shake_deg))
        shake = [shake_rms * _band_limited(rng, times, (0.3, 3.0), 6) for _ in range(3)]
        target = _aim(centres, focus, scene.fps, preset.look_lag_s, preset.reframe_margin * np.radians(hfov) / 2)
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
        dynamics = path_dynamics(centres, scene.fps)
        if (dynamics["speed"] > preset.max_speed_mps or dynamics["accel"] > preset.max_accel_mps2
                or dynamics["jerk"] > preset.max_jerk_mps3):
            rejected["too jerky"] += 1
            continue
        visibility = actor_visibility(scene, left, intrinsics)
        if visibility and min(visibility.values()) < MIN_ACTOR_VISIBILITY:
            rejected["actors out of view"] += 1
            continue
        path = StereoCameraPath(intrinsics, baseline, scene.fps, left)
        params = {"preset": preset.name, "motion": preset.motion, "baseline_m": baseline, "hfov_deg": hfov,
                  "fx_px": intrinsics.fx, "height_m": cam_height, "shake_rms_deg": float(np.degrees(shake_rms)),
                  "shake_rms_m": float(shake_m), **motion, "peak_dynamics": dynamics, "actor_visibility": visibility}
        return path, params
    raise TrajectoryError(
        f"no {preset.name} camera path found for scene {scene.name!r} seed {seed} in {attempts} attempts "
        f"(rejected: {', '.join(f'{k} {v}' for k, v in rejected.items())}); try another seed, preset or fewer actors"
    )


def _anchor_candidates(scene: AssembledScene, focus_xy: np.ndarray, preset: TrajectoryPreset,
                       rng: np.random.Generator) -> np.ndarray:
    """Free floor points for a standing operator, out of every actor's way, those whose distance
    to the action is closest to the preset's range first (in random order within equal preference)."""
    cells = scene.occupancy.free_cells_xy(preset.clearance_m + 0.1)
    if len(cells) == 0:
        raise TrajectoryError(f"scene {scene.name!r} has no free floor space for the camera")
    if scene.actors:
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


def actor_visibility(scene: AssembledScene, left_cam2world: np.ndarray, intrinsics: Intrinsics) -> dict[str, float]:
    """Per actor, the share of frames whose left image contains its focus point (chest) with
    no wall between (an actor in the next room is not in view through the wall)."""
    world2cam = np.linalg.inv(left_cam2world[1:-1])  # (T, 4, 4)
    out = {}
    for actor in scene.actors:
        pts = actor.root_path[1:-1] + [0.0, 0.0, actor.focus_height_m]
        cam = np.einsum("tij,tj->ti", world2cam[:, :3, :3], pts) + world2cam[:, :3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = intrinsics.fx * cam[:, 0] / cam[:, 2] + intrinsics.cx
            v = intrinsics.fy * cam[:, 1] / cam[:, 2] + intrinsics.cy
        inside = (cam[:, 2] > 0) & (u >= -0.5) & (u < intrinsics.width - 0.5) & (v >= -0.5) & (v < intrinsics.height - 0.5)
        inside &= scene.occupancy.sees(left_cam2world[1:-1, :2, 3], pts[:, :2])
        out[actor.name] = float(inside.mean())
    return out
