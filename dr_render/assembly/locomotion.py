"""A person's whole performance: walking a path through free space, stopping, acting, walking on.

Walking replays a captured walk cycle in place while the root follows the path; the cycle's
phase advances with the distance covered (one cycle per captured stride), so a foot on the
ground stays put instead of sliding. At each stop the walk blends into an in-place window of
another captured clip (dancing, boxing, gesturing, kicking, ...) or a gesture made here
(looking around, a phone, pointing, waving: ``gestures``) and back; where the act itself
steps forward, the path takes over that advance (acts are turned to advance along it and may
stray only a little sideways, so they stay in the path's free corridor). Finally every frame
is lifted or lowered so that the lowest sole point touches the floor whenever the person is
on the ground (flight phases of jumps keep their height).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from .people import gait, gestures
from .people import motion_capture as mc
from .people.human_body import Skeleton
from .people.retarget import Motion, joint_heads, retarget, rotation_between

WALK_CLIP = ("deepmimic", "walk")
ACT_CLIPS = (("deepmimic", "dance_a"), ("deepmimic", "dance_b"), ("deepmimic", "punch"), ("deepmimic", "kick"),
             ("deepmimic", "spin"), ("cmu", "01_01"), ("cmu", "01_03"),
             *(("gesture", name) for name in gestures.GESTURES))
BLEND_S = 0.6  # walk <-> act transitions
MIRRORED_SHARE = 0.5  # of stock acts; a user's own motions play as given
TURN_SLOWDOWN_M = 0.6  # walking speed / (1 + this * curvature): half speed on a 0.6 m radius
ACT_MAX_END_M = 2.5  # an act may advance this far along the path (kicks and punches step forward)
ACT_MAX_SIDEWAYS_M = 0.25  # ... and stray this far sideways of it
ACT_IN_PLACE_M = 0.2  # acts where the path's corridor is narrow stay this close to their start
ACT_CLEARANCE_M = 0.3  # free floor an acting body's centre needs around it
ACT_MAX_RISE_M = 0.25
LEGS = (("LeftUpLeg", "LeftLeg", "LeftFoot"), ("RightUpLeg", "RightLeg", "RightFoot"))
TOES = {"LeftFoot": "LeftToeBase", "RightFoot": "RightToeBase"}
CONTACT_HEIGHT_M = 0.03
CONTACT_SPEED_MPS = 1.0
PLANT_RAMP = 3  # frames
GROUNDED_M = 0.06  # lowest sole point below this: the person is standing on the floor
SKIP_START_S = 1.5  # CMU takes begin in the calibration T-pose


@lru_cache(maxsize=None)
def load_clip(kind: str, name: str) -> mc.Clip:
    """A stock clip (``deepmimic`` / ``cmu`` and its name) or a user's BVH file (``bvh`` and its
    path); read once per process (every person retargets the same clips)."""
    if kind == "bvh":
        return mc.read_bvh(name, mc.USER_LICENCE)
    return mc.deepmimic_clip(name) if kind == "deepmimic" else mc.cmu_clip(name)


def yaw(angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations about +z."""
    return Rotation.from_rotvec(np.multiply.outer(np.asarray(angle), [0.0, 0.0, 1.0])).as_matrix()


def facing(rotations: np.ndarray) -> np.ndarray:
    """Heading (radians from +x) of the root bone's forward direction."""
    fwd = rotations[..., :, 0]
    return np.arctan2(fwd[..., 1], fwd[..., 0])


def mix(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rotations between ``a`` (w = 0) and ``b`` (w = 1), normalised quaternion interpolation."""
    shape = a.shape
    qa = Rotation.from_matrix(a.reshape(-1, 3, 3)).as_quat().reshape(shape[:-2] + (4,))
    qb = Rotation.from_matrix(b.reshape(-1, 3, 3)).as_quat().reshape(shape[:-2] + (4,))
    qb = np.where((qa * qb).sum(-1, keepdims=True) < 0, -qb, qb)
    w = np.asarray(w, float).reshape(np.shape(w) + (1,) * (qa.ndim - np.ndim(w)))
    q = (1 - w) * qa + w * qb
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(shape)


@dataclass(frozen=True, eq=False)
class WalkCycle:
    """One captured stride in place: the root's forward progression removed, facing +x."""

    motion: Motion  # one period, frames 0..P-1
    stride_m: float  # distance covered by one period
    limp: float = 0.0  # gait.limp_phase

    def at(self, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (T, B, 3, 3) and root offsets (T, 3) at cycle phases in [0, 1)."""
        P = self.motion.frames
        x = (gait.limp_phase(np.asarray(phase) % 1.0, self.limp) % 1.0) * P
        i0 = np.floor(x).astype(int) % P
        i1 = (i0 + 1) % P
        w = x - np.floor(x)
        rot = mix(self.motion.rotations[i0], self.motion.rotations[i1], w[:, None])
        root = (1 - w)[:, None] * self.motion.root[i0] + w[:, None] * self.motion.root[i1]
        return rot, root


def walk_cycle(skeleton: Skeleton, fps: float) -> WalkCycle:
    m = retarget(load_clip(*WALK_CLIP), skeleton, fps)
    period = m.frames - 1  # the clip's last frame repeats its first
    travel = m.root[period] - m.root[0]
    heading = float(np.arctan2(travel[1], travel[0]))
    undo = yaw(-heading)
    t = np.arange(period) / period
    root = (m.root[:period] - m.root[0] - np.outer(t, travel)) @ undo.T
    rotations = undo @ m.rotations[:period]
    return WalkCycle(Motion(rotations, root, fps, m.sources), float(np.hypot(travel[0], travel[1])))


def styled_cycle(cycle: WalkCycle, skeleton: Skeleton, style: gait.GaitStyle, speed_ratio: float) -> WalkCycle:
    """The captured cycle walked in ``style`` at ``speed_ratio`` times the captured pace: the
    legs swing as far as the stride asks, and the phase advances by that stride."""
    stride = gait.stride_factor(style, speed_ratio)
    return WalkCycle(gait.style_cycle(skeleton, cycle.motion, style, stride), cycle.stride_m * stride, style.limp)


def captured_pace(cycle: WalkCycle) -> float:
    """Walking speed (m/s) of the captured cycle."""
    return cycle.stride_m * cycle.motion.fps / cycle.motion.frames


def walk_only(skeleton: Skeleton, style: gait.GaitStyle, pace: float, times: np.ndarray, fps: float,
              path: np.ndarray | None = None) -> Performance:
    """Walking ``path`` (K, 2, closed; by default a straight line along +x from the origin) in
    ``style`` at ``pace`` times the captured pace, without acts: a style on its own, for tests,
    benches and figures."""
    if path is None:  # out along y = 0 and back along y = 3 m, 60 m round: straight for any test's length
        corners = np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 3.0], [0.0, 3.0]])
        path = np.concatenate([np.linspace(a, b, 300, endpoint=False) for a, b in zip(corners, np.roll(corners, -1, 0))])
    captured = walk_cycle(skeleton, fps)
    cycle = styled_cycle(captured, skeleton, style, pace)
    return perform(skeleton, cycle, path, times, captured_pace(captured) * pace, 0.0, np.random.default_rng(0), fps,
                   acts=(), style=style)


def act_windows(motion: Motion, length: int, max_end_m: float, max_sideways_m: float) -> list[int]:
    """Start frames of windows that end within ``max_end_m`` of where they start, never stray
    more than ``max_sideways_m`` sideways of that line, and never rise ``ACT_MAX_RISE_M``
    above the clip's usual height (the CMU playground takes climb onto bars and platforms
    that a room does not have)."""
    skip = int(SKIP_START_S * motion.fps) if motion.frames > 3 * length else 0
    usual = np.median(motion.root[:, 2])
    starts = []
    for s in range(skip, motion.frames - length + 1, max(1, length // 4)):
        xy = motion.root[s:s + length, :2] - motion.root[s, :2]
        along = xy[-1] / max(np.linalg.norm(xy[-1]), 1e-9)
        sideways = np.abs(xy @ [-along[1], along[0]])
        if (np.linalg.norm(xy[-1]) <= max_end_m and sideways.max() <= max_sideways_m
                and motion.root[s:s + length, 2].max() <= usual + ACT_MAX_RISE_M):
            starts.append(s)
    return starts


@dataclass(frozen=True, eq=False)
class Act:
    """A window of a captured clip turned so that it advances along +x (or faces +x when it
    stays put): ``root[:, 0]`` is its progress, which the path absorbs."""

    motion: Motion
    name: str
    stays: bool = False  # the act goes where it goes (a visit to a seat): the path takes none of it


class ActLibrary:
    """The act clips retargeted onto one skeleton (once each), cut into acts on request."""

    def __init__(self, skeleton: Skeleton, fps: float, clips: tuple[tuple[str, str], ...] = ACT_CLIPS):
        self.skeleton, self.fps, self.clips, self._motions = skeleton, fps, clips, {}
        self._cycle: Motion | None = None

    def _motion(self, k: int) -> Motion:
        if k not in self._motions:
            kind, name = self.clips[k]
            if kind == "gesture":  # made on the skeleton's standing pose, from its walk cycle
                self._motions[k] = self._gesture(name)
            else:
                self._motions[k] = retarget(load_clip(kind, name), self.skeleton, self.fps)
        return self._motions[k]

    def choose(self, rng: np.random.Generator, longest: int, in_place: bool = False) -> Act | None:
        """A random clip cut to 2.5-5 s (shorter clips and gestures whole); ``in_place``: only windows that
        stay within ``ACT_IN_PLACE_M`` of where they start. None when no clip has such a window."""
        limits = (ACT_IN_PLACE_M, ACT_IN_PLACE_M) if in_place else (ACT_MAX_END_M, ACT_MAX_SIDEWAYS_M)
        for k in rng.permutation(len(self.clips)):
            m = self._motion(int(k))
            whole = self.clips[k][0] == "gesture"  # eased in and out: played whole
            lengths = (min(m.frames, longest),) if whole else (min(m.frames, int(rng.uniform(2.5, 5.0) * self.fps), longest),
                                                              int(1.5 * self.fps))
            for length in lengths:
                starts = act_windows(m, length, *limits) if length <= m.frames else []
                if starts:
                    act = self._cut(m, int(starts[rng.integers(len(starts))]), length, Path(self.clips[k][1]).stem)
                    if self.clips[k][0] != "bvh" and rng.random() < MIRRORED_SHARE:  # stock clips: the other hand
                        act = Act(act.motion.mirrored(self.skeleton), f"{act.name} (mirrored)")
                    return act
        return None

    def talking_to(self, bearing_rad: float) -> Act:
        """The talking gesture turned to someone at ``bearing_rad`` from where the body faces."""
        return Act(self._gesture("talk", towards_rad=bearing_rad), "talk (turned to the cast)")

    def _gesture(self, name: str, **kwargs) -> Motion:
        """A gesture on the skeleton's standing pose, from its walk cycle (retargeted once per library)."""
        if self._cycle is None:
            self._cycle = walk_cycle(self.skeleton, self.fps).motion
        cycle = self._cycle
        return gestures.gesture(name, self.skeleton, cycle.rotations, float(cycle.root[:, 2].mean()), self.fps, **kwargs)

    def _cut(self, m: Motion, start: int, length: int, name: str) -> Act:
        w = m.window(start, start + length)
        travel = w.root[-1, :2] - w.root[0, :2]
        heading = np.arctan2(travel[1], travel[0]) if np.linalg.norm(travel) > 0.1 else facing(w.rotations[0, 0])
        undo = yaw(-heading)
        root = (w.root - [w.root[0, 0], w.root[0, 1], 0.0]) @ undo.T
        return Act(Motion(undo @ w.rotations, root, self.fps, w.sources), name)


@dataclass(frozen=True, eq=False)
class Performance:
    rotations: np.ndarray  # (T, B, 3, 3) in the world
    root: np.ndarray  # (T, 3) root head in the world
    floor_xy: np.ndarray  # (T, 2) the point on the path the person is at
    acts: tuple[tuple[float, float, str], ...]  # (start s, end s, clip) of every stop
    sources: tuple[tuple[str, str], ...]


def closed_path(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A loop (K, 2) closed on itself, and the arc length at each of its points."""
    closed = np.vstack([path, path[:1]])
    return closed, np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])


def path_point(closed: np.ndarray, arc: np.ndarray, s: np.ndarray) -> np.ndarray:
    s = s % arc[-1]
    return np.stack([np.interp(s, arc, closed[:, 0]), np.interp(s, arc, closed[:, 1])], axis=-1)


def path_heading(closed: np.ndarray, arc: np.ndarray, s: np.ndarray, half_m: float) -> np.ndarray:
    """Heading (radians, unwrapped) of the chord from ``half_m`` behind to ``half_m`` ahead of
    each arc position: the path's direction, smoothed over the length a body spans."""
    ahead, behind = path_point(closed, arc, s + half_m), path_point(closed, arc, s - half_m)
    return np.unwrap(np.arctan2(ahead[:, 1] - behind[:, 1], ahead[:, 0] - behind[:, 0]))


def _curvature(closed: np.ndarray, arc: np.ndarray) -> np.ndarray:
    """|d heading / d arc length| (1/m) at the points of a closed path, smoothed over 0.3 m."""
    d = np.diff(closed, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    rate = np.abs(np.gradient(heading, arc[:-1]))
    step = np.mean(np.diff(arc))
    rate = gaussian_filter1d(rate, max(0.3 / step, 1.0), mode="wrap")
    return np.concatenate([rate, rate[:1]])


def blend_weight(times: np.ndarray, a: float, b: float) -> np.ndarray:
    """0 outside [a, b], 1 inside, smooth ramps of ``BLEND_S`` at both ends."""
    inside = np.clip(np.minimum((times - a) / BLEND_S, (b - times) / BLEND_S), 0.0, 1.0)
    return inside * inside * (3 - 2 * inside)


def perform(skeleton: Skeleton, cycle: WalkCycle, path: np.ndarray, times: np.ndarray, speed_mps: float,
            start_m: float, rng: np.random.Generator, fps: float,
            clearance: Callable[[np.ndarray], np.ndarray] | None = None,
            acts: tuple[tuple[str, str], ...] = ACT_CLIPS, style: gait.GaitStyle | None = None,
            towards: np.ndarray | None = None, visit: tuple[float, Act] | None = None) -> Performance:
    """Walk the closed ``path`` (K, 2) at ``speed_mps`` at ``times`` (seconds), stopping every
    3-8 s for an act; an act's own progress moves the person along the path. With
    ``clearance`` (free distance at floor points), an act that would bring the body within
    ``ACT_CLEARANCE_M`` of an obstacle is replaced by one that stays in place. With a
    ``style``, the head glances around while walking (towards the floor point ``towards``,
    another person, where it can). A ``visit`` (arc position, act that stays: sitting on a
    seat) is the first stop, 0.3-2 s in, and the walk starts where it reaches that point then
    (``start_m`` is not used)."""
    library = ActLibrary(skeleton, fps, acts)
    glances = None if style is None else (style, towards, int(rng.integers(2 ** 63)))
    plan: list[tuple[float, Act]] = []
    t = times[0] + rng.uniform(1.0, 6.0)
    if visit is not None:
        t = times[0] + rng.uniform(0.3, 2.0)
        plan.append((t, visit[1]))
        start_m = _start_for(path, times, speed_mps, fps, plan, visit[0], t + BLEND_S)
        t += (visit[1].motion.frames - 1) / fps + rng.uniform(3.0, 8.0)
    while t < times[-1]:
        chosen = library.choose(rng, longest=int(6 * fps))
        if chosen is None:
            break
        plan.append((t, chosen))
        t += (chosen.motion.frames - 1) / fps + rng.uniform(3.0, 8.0)
    show, act_id = _compose(skeleton, cycle, path, times, speed_mps, start_m, fps, plan, glances)
    if towards is not None and any(a.name.startswith("talk") for _, a in plan):
        plan = [(t, _turned_to(library, a, show, act_id == k, towards)) for k, (t, a) in enumerate(plan)]
        show, act_id = _compose(skeleton, cycle, path, times, speed_mps, start_m, fps, plan, glances)
    if clearance is not None:
        free = clearance(show.root[:, :2])
        crowded = {int(k) for k in np.unique(act_id[(act_id >= 0) & (free < ACT_CLEARANCE_M)]) if not plan[k][1].stays}
        if crowded:
            replaced = [(t, library.choose(rng, int(6 * fps), in_place=True)) if k in crowded else (t, a)
                        for k, (t, a) in enumerate(plan)]
            plan = [(t, a) for t, a in replaced if a is not None]
            show, _ = _compose(skeleton, cycle, path, times, speed_mps, start_m, fps, plan, glances)
    return show


def _turned_to(library: ActLibrary, act: Act, show: Performance, frames: np.ndarray, towards: np.ndarray) -> Act:
    """``act``, or, for talking where the one spoken to is within 110 degrees of where the body
    faces in the middle of it, the talk turned to them."""
    if not act.name.startswith("talk") or not frames.any():
        return act
    mid = np.flatnonzero(frames)[frames.sum() // 2]
    to = towards - show.floor_xy[mid]
    bearing = (np.arctan2(to[1], to[0]) - facing(show.rotations[mid, 0]) + np.pi) % (2 * np.pi) - np.pi
    return library.talking_to(float(bearing)) if abs(bearing) <= np.radians(110) else act


def _compose(skeleton: Skeleton, cycle: WalkCycle, path: np.ndarray, times: np.ndarray, speed_mps: float,
             start_m: float, fps: float, plan: list[tuple[float, Act]],
             glances: tuple | None = None) -> tuple[Performance, np.ndarray]:
    """The performance of walking with the planned acts, and the act index of every frame (-1: walking);
    ``glances``: (style, towards, seed) of the head's turns while walking."""
    closed, arc = closed_path(path)
    n = len(times)
    weight, act_rot, act_root, act_id, absorbed_step = _schedule(len(skeleton.names), times, fps, plan)
    stops, sources = [], list(cycle.motion.sources)
    for t, chosen in plan:
        stops.append((float(t), float(t + (chosen.motion.frames - 1) / fps), chosen.name))
        sources += [src for src in chosen.motion.sources if src not in sources]
    s = _arc_positions(closed, arc, times, speed_mps, start_m, weight, absorbed_step)
    absorbed = np.zeros(n)  # per act, how much of its advance the path has taken so far
    for k in range(len(stops)):
        inside = act_id == k
        absorbed[inside] = np.cumsum(absorbed_step[inside])
    xy, heading = path_point(closed, arc, s), path_heading(closed, arc, s, 0.3)
    rot, root = cycle.at(s / cycle.stride_m)
    residual = act_root.copy()
    residual[:, 0] -= absorbed
    rot = mix(rot, act_rot, weight)
    root = (1 - weight)[:, None] * root + weight[:, None] * residual
    turn = yaw(heading)
    world_rot = turn[:, None] @ rot
    if glances is not None:
        style, towards, seed = glances
        head_yaw = gait.glance_yaw(times, heading, towards, xy, style, np.random.default_rng(seed))
        world_rot = gait.turn_head(skeleton, world_rot, (1 - weight) * head_yaw)
    world_root = np.einsum("tij,tj->ti", turn, root) + np.column_stack([xy, np.zeros(n)])
    world_rot = plant_feet(skeleton, world_rot, world_root, fps)
    return Performance(world_rot, world_root, xy, tuple(stops), tuple(sources)), act_id


def _schedule(n_bones: int, times: np.ndarray, fps: float, plan: list[tuple[float, Act]]):
    """Per frame: how much of an act shows, its rotations and root, its index in ``plan`` (-1:
    walking) and the part of its advance the path takes over."""
    n = len(times)
    weight = np.zeros(n)
    act_rot = np.tile(np.eye(3), (n, n_bones, 1, 1))
    act_root = np.zeros((n, 3))
    act_id = np.full(n, -1)
    for index, (t, chosen) in enumerate(plan):
        frames = np.flatnonzero((times >= t) & (times < t + chosen.motion.frames / fps))
        k = np.minimum(np.round((times[frames] - t) * fps).astype(int), chosen.motion.frames - 1)
        weight[frames] = blend_weight(times[frames], t, t + (chosen.motion.frames - 1) / fps)
        act_rot[frames], act_root[frames] = chosen.motion.rotations[k], chosen.motion.root[k]
        act_id[frames] = index
    step = np.diff(act_root[:, 0], prepend=0.0)
    step[np.diff(act_id, prepend=-1) != 0] = 0.0  # no step into an act's first frame
    stays = np.array([a.stays for _, a in plan] + [False])[act_id]  # act_id -1 picks the False
    return weight, act_rot, act_root, act_id, np.where(stays, 0.0, weight * step)


def _arc_positions(closed: np.ndarray, arc: np.ndarray, times: np.ndarray, speed_mps: float, start_m: float,
                   weight: np.ndarray, absorbed_step: np.ndarray) -> np.ndarray:
    """Arc position along the path at each time: walking while no act shows, slower in tight
    turns, plus the acts' advance the path takes over."""
    bend = _curvature(closed, arc)
    dt = np.diff(times, prepend=times[0])
    s = np.empty(len(times))
    here = start_m
    for i in range(len(times)):  # people slow down in tight turns
        slow = 1.0 / (1.0 + TURN_SLOWDOWN_M * np.interp(here % arc[-1], arc, bend))
        here += speed_mps * slow * (1 - weight[i]) * dt[i] + absorbed_step[i]
        s[i] = here
    return s


def _start_for(path: np.ndarray, times: np.ndarray, speed_mps: float, fps: float, plan: list[tuple[float, Act]],
               target_m: float, at_s: float) -> float:
    """The arc position to start from so that the walk under ``plan`` is at ``target_m`` at time ``at_s``."""
    closed, arc = closed_path(path)
    weight, _, _, _, absorbed_step = _schedule(plan[0][1].motion.rotations.shape[1], times, fps, plan)
    i = min(int(np.searchsorted(times, at_s)), len(times) - 1)
    start = target_m
    for _ in range(6):  # the slowing in turns depends on where the walk is: a few rounds settle it
        s = _arc_positions(closed, arc, times, speed_mps, start, weight, absorbed_step)
        miss = (target_m - s[i] + arc[-1] / 2) % arc[-1] - arc[-1] / 2
        start += miss
        if abs(miss) < 1e-4:
            break
    return float(start)


def two_bone_ik(root: np.ndarray, target: np.ndarray, l1: np.ndarray | float, l2: np.ndarray | float,
                pole: np.ndarray, fallback: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Middle and end joints (T, 3) of a two-bone chain from ``root`` reaching for ``target``
    (as far as the bone lengths allow), bending towards ``pole`` (its part perpendicular to
    the reach; ``fallback`` where that part vanishes, e.g. a straight leg)."""
    l1, l2 = np.broadcast_to(l1, len(root)), np.broadcast_to(l2, len(root))
    reach = target - root
    d = np.clip(np.linalg.norm(reach, axis=1), np.abs(l1 - l2) + 1e-4, l1 + l2 - 1e-4)
    u = reach / np.maximum(np.linalg.norm(reach, axis=1, keepdims=True), 1e-12)
    side = pole - (pole * u).sum(1, keepdims=True) * u
    if fallback is not None:
        side = np.where(np.linalg.norm(side, axis=1, keepdims=True) > 1e-6, side, fallback)
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-12)
    cos = np.clip((l1 ** 2 + d ** 2 - l2 ** 2) / (2 * l1 * d), -1.0, 1.0)
    middle = root + l1[:, None] * (cos[:, None] * u + np.sqrt(1 - cos ** 2)[:, None] * side)
    return middle, root + d[:, None] * u


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _pins(points: np.ndarray, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weight (T,) and pinned xy (T, 2) for a point held where it is on the first frame of each
    contact run of 3+ frames, easing in and out over ``PLANT_RAMP`` frames."""
    n = len(points)
    weight, pin = np.zeros(n), points[:, :2].copy()
    for a, b in runs(contact):
        if b - a < 3:
            continue
        lo, hi = max(a - PLANT_RAMP, 0), min(b + PLANT_RAMP, n)
        idx = np.arange(lo, hi)
        ramp = np.clip(np.minimum(idx - (a - PLANT_RAMP - 1), (b + PLANT_RAMP) - idx) / (PLANT_RAMP + 1), 0.0, 1.0)
        take = ramp > weight[lo:hi]
        weight[lo:hi][take], pin[lo:hi][take] = ramp[take], points[a, :2]
    return weight, pin


def _on_floor(points: np.ndarray, lowest: np.ndarray, fps: float) -> np.ndarray:
    speed = np.linalg.norm(np.gradient(points[:, :2], axis=0), axis=1) * fps
    return (points[:, 2] <= lowest + CONTACT_HEIGHT_M) & (speed < CONTACT_SPEED_MPS)


def plant_feet(skeleton: Skeleton, rotations: np.ndarray, root: np.ndarray, fps: float) -> np.ndarray:
    """Rotations with each foot pinned while it stands. The ankle is pinned from heel strike
    while it is the lowest ankle (within ``CONTACT_HEIGHT_M``) and slower than
    ``CONTACT_SPEED_MPS``, the ball of the foot likewise until toe-off, each where it first
    touched; two-bone IK of the leg puts the ankle there (the knee stays in its bend plane) and
    the foot keeps the heading it landed with while the body turns above it. Turning on a
    curve and a retargeted stride that is not quite the captured one otherwise make feet skate."""
    rotations = rotations.copy()
    heads = joint_heads(skeleton, rotations, root)
    ankle_ids = [skeleton.index(chain[2]) for chain in LEGS]
    ball_ids = [skeleton.index(TOES[chain[2]]) for chain in LEGS]
    lowest_ankle, lowest_ball = heads[:, ankle_ids, 2].min(axis=1), heads[:, ball_ids, 2].min(axis=1)
    for (hip, knee, _), a_id, b_id in zip(LEGS, ankle_ids, ball_ids):
        A, ball = heads[:, a_id], heads[:, b_id]
        heel_down, ball_down = _on_floor(A, lowest_ankle, fps), _on_floor(ball, lowest_ball, fps)
        w_turn, _ = _pins(A, heel_down | ball_down)
        heading = np.unwrap(facing(rotations[:, a_id]))
        landed = heading.copy()
        for a, b in runs(heel_down | ball_down):
            landed[max(a - PLANT_RAMP, 0):b + PLANT_RAMP] = heading[a]
        frames = np.flatnonzero(w_turn > 0)
        if not len(frames):
            continue
        hold = yaw(w_turn[frames] * (landed[frames] - heading[frames]))
        for bone in (a_id, b_id):
            rotations[frames, bone] = hold @ rotations[frames, bone]
        ball = A + np.einsum("tij,j->ti", rotations[:, a_id], skeleton.heads[b_id] - skeleton.heads[a_id])
        w_heel, pin_heel = _pins(A, heel_down)
        w_ball, pin_ball = _pins(ball, ball_down)
        shift = (w_heel[:, None] * (pin_heel - A[:, :2]) + w_ball[:, None] * (pin_ball - ball[:, :2])) \
            / np.maximum(w_heel + w_ball, 1.0)[:, None]
        h_id, k_id = skeleton.index(hip), skeleton.index(knee)
        H, K, A = heads[frames, h_id], heads[frames, k_id], A[frames]
        target = A + np.column_stack([shift[frames], np.zeros(len(frames))])
        new_knee, new_ankle = two_bone_ik(H, target, np.linalg.norm(K - H, axis=1), np.linalg.norm(A - K, axis=1),
                                          pole=K - H, fallback=rotations[frames, h_id][:, :, 0])
        rotations[frames, h_id] = rotation_between(K - H, new_knee - H) @ rotations[frames, h_id]
        rotations[frames, k_id] = rotation_between(A - K, new_ankle - new_knee) @ rotations[frames, k_id]
    return rotations


def place_clip(motion: Motion, n_frames: int, clearance: Callable[[np.ndarray], np.ndarray],
               free_cells: np.ndarray, rng: np.random.Generator, attempts: int = 200) -> Motion:
    """A captured performance (AMASS) put down in the room as it is: turned and moved so that
    its root keeps ``ACT_CLEARANCE_M`` of free floor all along, held on its last pose when it
    ends before the sequence does."""
    pad = max(n_frames - motion.frames, 0)
    rotations = np.concatenate([motion.rotations[:n_frames], np.repeat(motion.rotations[-1:], pad, axis=0)])
    root = np.concatenate([motion.root[:n_frames], np.repeat(motion.root[-1:], pad, axis=0)])
    rel = root[:, :2] - root[0, :2]
    for _ in range(attempts):
        turn = yaw(rng.uniform(0.0, 2 * np.pi))
        centre = free_cells[rng.integers(len(free_cells))]
        xy = rel @ turn[:2, :2].T + centre
        if clearance(xy).min() >= ACT_CLEARANCE_M:
            placed = np.column_stack([xy, root[:, 2]])
            return Motion(turn @ rotations, placed, motion.fps, motion.sources)
    raise NoRoomError("the captured performance does not fit into the room's free floor space")


def floor_correction(lowest_sole_z: np.ndarray) -> np.ndarray:
    """Vertical shift per frame that puts the lowest sole point on the floor while the person
    stands on it; airborne frames (both feet above ``GROUNDED_M``) take the shift of the
    grounded frames around them, so a jump keeps its height."""
    grounded = lowest_sole_z < GROUNDED_M
    if not grounded.any():
        return -np.full_like(lowest_sole_z, lowest_sole_z.min())
    idx = np.arange(len(lowest_sole_z))
    return np.interp(idx, idx[grounded], -lowest_sole_z[grounded])


class NoRoomError(ValueError):
    """The free floor has no room for a path or a performance: a draw to try again, not a bug."""
