"""Gait measured from a person's skinned vertices, the output a renderer sees (not the style
parameters that made it): steps, stride length, cadence, arm swing and foot sliding. Used by
the people tests and ``bench/people_motion.py`` as an oracle independent of the animation code.

A person's rest mesh is in the actor frame (+x forward, +y left, +z up, soles on z = 0), so
the soles are the rest vertices just above the floor and each side's are told apart by the
sign of y; the hands are the vertices furthest out to each side (the rest pose is an A-pose).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_closing

from .assembly.locomotion import runs

SOLE_REST_Z_M = 0.02
ON_FLOOR_M = 0.005  # a sole vertex this close to the floor touches it
MIN_STANCE_FRAMES = 5
MAX_LIFT_FRAMES = 3  # a foot rolling from heel to toe may leave the floor this long within one stance
HAND_SHARE = 0.005  # the outermost half percent of the vertices on each side


@dataclass(frozen=True)
class Gait:
    stride_m: np.ndarray  # distance between successive heel strikes of the same foot
    cadence_spm: np.ndarray  # steps per minute over the same strides
    slide_m: np.ndarray  # horizontal travel of a foot's touching sole vertices over one stance
    arm_swing_m: float  # fore-aft range (5th to 95th percentile) of the hands relative to the body


def walking_frames(times: np.ndarray, acts: list[dict], margin_s: float = 1.0) -> np.ndarray:
    """Frames away (by ``margin_s``) from every act or seated spell a person's record lists."""
    walking = np.ones(len(times), bool)
    for act in acts:
        walking &= ~((times > act["start_s"] - margin_s) & (times < act["end_s"] + margin_s))
    return walking


def measure_gait(rest: np.ndarray, frames: np.ndarray, walking: np.ndarray, fps: float) -> Gait:
    """Gait of one person from rest vertices (V, 3) and posed vertices (T, V, 3) over the
    ``walking`` frames (T,)."""
    strides, cadences, slides = [], [], []
    for side in (1, -1):
        soles = np.flatnonzero((rest[:, 2] < SOLE_REST_Z_M) & (np.sign(rest[:, 1]) == side))
        down = frames[:, soles, 2] < ON_FLOOR_M
        both = down[1:] & down[:-1]
        moved = np.linalg.norm(frames[1:, soles, :2] - frames[:-1, soles, :2], axis=2)
        per_frame = (moved * both).sum(axis=1) / np.maximum(both.sum(axis=1), 1)
        touching = binary_closing(both.any(axis=1), np.ones(MAX_LIFT_FRAMES + 2, bool), border_value=1)
        stances = [(a, b) for a, b in runs(touching & walking[1:]) if b - a >= MIN_STANCE_FRAMES]
        slides += [per_frame[a:b].sum() for a, b in stances]
        strikes = [(a, frames[a + 1, soles[down[a + 1]], :2].mean(axis=0)) for a, _ in stances if down[a + 1].any()]
        for (a0, p0), (a1, p1) in zip(strikes, strikes[1:]):
            if walking[a0:a1 + 1].all() and (a1 - a0) / fps < 2.5:
                strides.append(float(np.linalg.norm(p1 - p0)))
                cadences.append(120.0 * fps / (a1 - a0))  # two steps per stride
    return Gait(np.array(strides), np.array(cadences), np.array(slides), arm_swing(rest, frames, walking))


def arm_swing(rest: np.ndarray, frames: np.ndarray, walking: np.ndarray) -> float:
    """Mean over both hands of the fore-aft range of the hand relative to the body's centre,
    fore-aft being the direction the body moves in (walking frames only)."""
    centre = frames.mean(axis=1)
    velocity = np.gradient(centre[:, :2], axis=0)
    speed = np.linalg.norm(velocity, axis=1)
    keep = walking & (speed > 1e-4)
    if keep.sum() < 10:
        return float("nan")
    forward = velocity[keep] / speed[keep, None]
    ranges = []
    for side in (1, -1):
        y = rest[:, 1] * side
        hand = np.flatnonzero(y >= np.quantile(y, 1.0 - HAND_SHARE))
        rel = frames[keep][:, hand, :2].mean(axis=1) - centre[keep, :2]
        along = (rel * forward).sum(axis=1)
        ranges.append(np.percentile(along, 95) - np.percentile(along, 5))
    return float(np.mean(ranges))
