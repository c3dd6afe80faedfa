"""The feet of an artist-made animal: which vertices are its soles, when each touches the floor
in a clip, how fast a walk carries them, and keeping them still on the floor in the world.

Game clips do not plant their feet exactly: in 0 A.D.'s walks a foot on the ground drifts
against the body (the cow's hind feet travel back 1.8 times as fast as its front feet), and
the lowest point of a clip is usually a toe dipping at lift-off, not the sole at rest. So the
floor is where the soles rest, the walk's ground speed is how fast they travel back while they
rest, and what drift is left is taken out in the world: while a foot touches, its leg is
sheared (fully at the sole, fading to nothing at ``LEG_TOP`` of the height) so the sole keeps
still, the shear easing from one touch to the next while the foot swings. Ground truth is
unaffected: it is computed from the sheared vertices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import locomotion
from . import zeroad

LOW_SHARE = 0.08  # of the height: a vertex reaching this near the clip's lowest point is on a foot
REST_TOLERANCE = 0.015  # of the height: a sole this near its resting height, moving back, touches
STRIDE_SCALE = (0.8, 1.25)  # how far ``even_strides`` may shrink or stretch a stride
LEG_TOP = 0.3  # of the height: where a leg's shear fades out
MAX_SHEAR = 0.1  # of the height, across and up or down: a foot drifting further slides instead
EASE_FRAMES = 3  # a sole is taken down to the floor and let go over this many frames
LIFTED_WEIGHT = 0.3  # a leg's vertices that follow its foot at least this much are kept out of the floor


@dataclass(frozen=True, eq=False)
class Feet:
    """Per foot: the sole vertex (the foot's vertex resting lowest over the walk) and the weight
    (F, V) each vertex of the model follows that foot's shear with."""

    soles: np.ndarray
    weights: np.ndarray
    tolerance: float = REST_TOLERANCE  # of the height: how near its resting height a touching sole is


def find_feet(meshes: list[zeroad.SkinnedMesh], rest: np.ndarray, walk: np.ndarray, height: float) -> Feet:
    """The feet of a model made of ``meshes`` on one skeleton (the body first), standing at
    ``rest`` (V, 3), from its walk (T, V, 3), both facing +x or both -x: the body's vertices that
    come near the walk's lowest point, grouped by the bone they follow most and merged by side
    and end (a bear's toes and heel are one foot); a leg is the bones lying mostly below
    ``LEG_TOP`` on the same side and end as its foot."""
    body = len(meshes[0].positions)
    bones = np.concatenate([m.bones for m in meshes])
    weights = np.concatenate([m.weights for m in meshes])
    dominant = bones[np.arange(len(bones)), np.argmax(weights, axis=1)]
    z = walk[:, :body, 2]
    low = np.flatnonzero(z.min(axis=0) < z.min() + LOW_SHARE * height)
    standing = rest - [0, 0, rest[:body, 2].min()]
    centres = {int(b): standing[dominant == b].mean(axis=0) for b in np.unique(dominant)}
    foot_x = np.array([centres[int(b)][0] for b in np.unique(dominant[low])])
    middle, long = (foot_x.min() + foot_x.max()) / 2, np.ptp(foot_x) > 0.15 * height

    def side_and_end(b: int) -> tuple[bool, bool]:
        return bool(centres[b][1] > 0), bool(long and centres[b][0] > middle)

    feet: dict[tuple[bool, bool], list[int]] = {}
    for v in low:
        feet.setdefault(side_and_end(int(dominant[v])), []).append(int(v))
    keys = list(feet)
    soles = np.array([idx[int(np.argmin(np.percentile(z[:, idx], 10, axis=0)))] for idx in feet.values()])
    leg_of = np.full(zeroad.NO_BONE + 1, -1)
    for b in centres:
        if np.median(standing[dominant == b, 2]) < LEG_TOP * height and side_and_end(b) in keys:
            leg_of[b] = keys.index(side_and_end(b))
    member = np.where(bones == zeroad.NO_BONE, -1, leg_of[bones])
    fade = np.clip(1.0 - standing[:, 2] / (LEG_TOP * height), 0.0, 1.0)
    fade = fade * fade * (3 - 2 * fade)
    share = np.stack([(weights * (member == k)).sum(axis=1) for k in range(len(soles))])
    share /= np.maximum(weights.sum(axis=1), 1e-9)
    return Feet(soles, share * fade)


def resting_height(frames: np.ndarray, feet: Feet) -> float:
    """The height the soles rest at over a clip (the median foot's 10th percentile)."""
    return float(np.median(np.percentile(frames[:, feet.soles, 2], 10, axis=0)))


def _backwards(frames: np.ndarray, feet: Feet) -> np.ndarray:
    """(T, F) how far each sole travels towards -x to the next frame of a looping clip."""
    x = frames[:, feet.soles, 0]
    return x - np.roll(x, -1, axis=0)


def _resting(frames: np.ndarray, feet: Feet, height: float) -> np.ndarray:
    """(T, F) whether each sole is near its resting height (its 10th percentile over the clip)."""
    z = frames[:, feet.soles, 2]
    return z < np.percentile(z, 10, axis=0) + feet.tolerance * height


def touching(frames: np.ndarray, feet: Feet, height: float) -> np.ndarray:
    """(T, F) whether each sole touches in each frame of a looping clip facing +x: near its
    resting height and travelling backwards (the body goes forwards)."""
    return _resting(frames, feet, height) & (_backwards(frames, feet) > 0)


def ground_speed(frames: np.ndarray, frame_s: float, feet: Feet, height: float) -> float:
    """How fast a looping in-place clip carries its soles back while they touch: the speed the
    body must be carried at for them to keep still (the median over the feet; negative for a
    model facing -x)."""
    back, resting = _backwards(frames, feet) / frame_s, _resting(frames, feet, height)
    direction = 1.0 if np.median(back[resting]) >= 0 else -1.0
    touch = resting & (direction * back > 0)
    speeds = [np.median(back[touch[:, k], k]) for k in range(len(feet.soles)) if touch[:, k].any()]
    return float(np.median(speeds)) if speeds else 0.0


def surge(frames: np.ndarray, frame_s: float, feet: Feet, height: float) -> tuple[np.ndarray, float]:
    """For a gait whose body does not go at one speed through the cycle (a hop: it pushes off,
    flies, lands and slows), the body's speed in each frame of the looping clip as a share of its
    mean, and that mean (model units per second): while a foot touches, the body goes as fast as
    the touching soles travel back (their mean); in between (in flight) the speed is
    interpolated between the last push-off and the next landing."""
    back, touch = _backwards(frames, feet) / frame_s, touching(frames, feet, height)
    count = touch.sum(axis=1)
    known = np.flatnonzero(count > 0)
    if not len(known):
        return np.ones(len(frames)), 0.0
    speed = (back * touch).sum(axis=1)[known] / count[known]
    n = len(frames)
    profile = np.interp(np.arange(n), np.concatenate([known - n, known, known + n]), np.tile(speed, 3))
    mean = float(profile.mean())
    return profile / mean, mean


def even_strides(frames: np.ndarray, frame_s: float, feet: Feet, height: float) -> np.ndarray:
    """A looping clip facing +x with each foot's stride stretched or shrunk along x about its
    mean (its leg following, as in ``plant``, by at most ``STRIDE_SCALE``) so that every resting
    sole travels back at about the clip's ground speed: in 0 A.D.'s clips the feet of one animal
    travel at 0.4-2.3 times the median foot's speed (the cow's front left 1.65 times as slow),
    which no single body speed would hold; ``plant`` takes out what is left."""
    speed = ground_speed(frames, frame_s, feet, height)
    back, touch = _backwards(frames, feet) / frame_s, touching(frames, feet, height)
    out = frames.copy()
    for k, sole in enumerate(feet.soles):
        if not touch[:, k].any():
            continue
        ratio = float(np.clip(speed / np.median(back[touch[:, k], k]), *STRIDE_SCALE))
        x = frames[:, sole, 0]
        out[:, :, 0] += ((ratio - 1.0) * (x - x.mean()))[:, None] * feet.weights[k][None, :]
    return out


def plant(vertices: np.ndarray, feet: Feet, touch: np.ndarray, height: float,
          walking: np.ndarray | None = None) -> np.ndarray:
    """World vertex frames (T, V, 3) with each foot's leg sheared so that its sole keeps still on
    the floor through every run of frames in which ``touch`` (T, F) says it touches (held where it
    is in the run's middle frame, at z = 0; the shear interpolated between runs, at most
    ``MAX_SHEAR`` of ``height``), and lifted where the clip dips it below the floor (a toe at
    lift-off). ``walking`` (T,) in [0, 1] scales the shear: 0 where the clip stands on its own
    feet (an idle at a stop), easing through the cross-fades."""
    out = vertices.copy()
    frames = np.arange(len(vertices))
    walking = np.ones(len(vertices)) if walking is None else walking
    moving = touch & (walking > 0)[:, None]
    for k, sole in enumerate(feet.soles):
        at = vertices[:, sole]
        shear = np.full((len(vertices), 3), np.nan)
        down = np.zeros(len(vertices))  # how far the sole is taken down to the floor
        for a, b in locomotion.runs(moving[:, k]):
            shear[a:b, :2] = at[(a + b - 1) // 2, :2] - at[a:b, :2]
            down[a:b] = at[a:b, 2]
            for step in range(1, EASE_FRAMES + 1):  # in and out of the floor over a few frames
                ease = 1.0 - step / (EASE_FRAMES + 1)
                for t, edge in ((a - step, a), (b - 1 + step, b - 1)):
                    free = 0 <= t < len(vertices) and not moving[t, k]
                    if free and abs(ease * at[edge, 2]) > abs(down[t]):
                        down[t] = ease * at[edge, 2]
        known = ~np.isnan(shear[:, 0])
        if known.any():
            shear = np.stack([np.interp(frames, frames[known], shear[known, d]) for d in range(2)] + [-down], axis=1)
            length = np.linalg.norm(shear[:, :2], axis=1, keepdims=True)
            shear[:, :2] *= np.minimum(1.0, MAX_SHEAR * height / np.maximum(length, 1e-12))
            shear[:, 2] = np.clip(shear[:, 2], -MAX_SHEAR * height, MAX_SHEAR * height)
            out += (walking[:, None] * shear)[:, None, :] * feet.weights[k][None, :, None]
        leg = feet.weights[k] > LIFTED_WEIGHT
        if leg.any():
            lift = np.maximum(0.0, -out[:, leg, 2] / feet.weights[k][leg]).max(axis=1)
            out[:, :, 2] += lift[:, None] * feet.weights[k][None, :]
    out[:, :, 2] -= np.minimum(0.0, out[:, :, 2].min(axis=1))[:, None]  # anything else in the floor: the body
    return out
