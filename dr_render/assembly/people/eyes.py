"""Eyes that look about: fixations held for a second or so and quick saccades between them.

People's eyes are never still: they fix on something for a fraction of a second to a few seconds
and jump to the next thing in a few hundredths of a second (a saccade). A walker looks ahead and a
little down, a talker holds the eyes near the one spoken to, whom the head already turns to
(``gestures``); the upper lids follow the eyes down. MakeHuman's eyes are spheres skinned wholly
to the head, so a gaze is each eyeball turned about its own centre in the rest pose, then turned
with the head as the skinning turns it: plain vertex data, so depth, flow and tracks on the eyes
stay exact. Looking at the camera is not planned: the camera's path is made after the people
(docs/ARCHITECTURE.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FIXATION_S = (0.25, 3.0)  # shortest and longest fixation
MEAN_FIXATION_S = 1.0
SACCADE_S, SACCADE_S_PER_DEG = 0.03, 0.0022  # a saccade's duration grows with its size (the main sequence)
LOOK_DEG = {"about": ((0.0, 9.0), (-4.0, 4.0)), "talk": ((0.0, 4.0), (0.0, 3.0))}  # (mean, sd) yaw, pitch
YAW_LIMIT_DEG, PITCH_LIMIT_DEG = 20.0, (-12.0, 8.0)  # beyond these people turn the head rather than the eyes
LID_TRAVEL_DEG = 60.0  # the upper lid's turn from open to shut, which it follows the eye down by


@dataclass(frozen=True, eq=False)
class EyeRig:
    """Which dressed-mesh vertices are eyeballs, and the centre each turns about."""

    vertices: np.ndarray  # (E,) indices into the dressed mesh
    centres: np.ndarray  # (E, 3) rest-pose actor-frame centre of each vertex's eyeball


@dataclass(frozen=True)
class Gaze:
    """The eyes' direction per frame in the head's rest frame, and the fixations that make it."""

    angles: np.ndarray  # (T, 2) radians: yaw (to the person's left, about +z), pitch (up)
    fixations: tuple[tuple[int, int, float, float], ...]  # (first frame, last frame, yaw deg, pitch deg)

    def record(self, first_frame: int = 0) -> list[dict]:
        """The fixations with frame numbers counted from ``first_frame`` (the first time's)."""
        return [{"frames": [first_frame + a, first_frame + b], "yaw_deg": y, "pitch_deg": p}
                for a, b, y, p in self.fixations]


def eye_rig(vertices: np.ndarray, eyeballs: list[np.ndarray]) -> EyeRig:
    """The rig of the eyeballs whose dressed-mesh indices ``eyeballs`` lists (one array per
    eye): each turns about the mean of its vertices, the centre of a sphere."""
    centres = np.concatenate([np.broadcast_to(vertices[e].mean(axis=0), (len(e), 3)) for e in eyeballs])
    return EyeRig(np.concatenate(eyeballs), centres)


def look(rng: np.random.Generator, times: np.ndarray, acts: list[dict]) -> Gaze:
    """Fixations over ``times`` for a person whose ``acts`` (start_s, end_s, clip) are planned:
    about the way ahead, and near the one spoken to while talking."""
    talks = [(a["start_s"], a["end_s"]) for a in acts if a["clip"].startswith("talk")]
    starts, targets = [float(times[0])], []
    while True:
        t = starts[-1]
        (yaw_mean, yaw_sd), (pitch_mean, pitch_sd) = LOOK_DEG["talk" if any(a <= t < b for a, b in talks) else "about"]
        targets.append((float(np.clip(rng.normal(yaw_mean, yaw_sd), -YAW_LIMIT_DEG, YAW_LIMIT_DEG)),
                        float(np.clip(rng.normal(pitch_mean, pitch_sd), *PITCH_LIMIT_DEG))))
        held = float(np.clip(rng.gamma(2.0, MEAN_FIXATION_S / 2.0), *FIXATION_S))
        if t + held > times[-1]:
            break
        starts.append(t + held)
    return Gaze(_angles(times, starts, targets), _fixations(times, starts, targets))


def _angles(times: np.ndarray, starts: list[float], targets: list[tuple[float, float]]) -> np.ndarray:
    """(T, 2) radians: each fixation's direction, reached from the one before by a saccade
    (smoothstep over its main-sequence duration) that begins as the fixation does."""
    angles = np.broadcast_to(np.radians(targets[0]), (len(times), 2)).copy()
    for start, before, after in zip(starts[1:], targets, targets[1:]):
        jump = np.radians(after) - np.radians(before)
        span = SACCADE_S + SACCADE_S_PER_DEG * float(np.degrees(np.hypot(*jump)))
        s = ((times - start) / span).clip(0.0, 1.0)
        angles += (s * s * (3 - 2 * s))[:, None] * jump
    return angles


def _fixations(times: np.ndarray, starts: list[float], targets: list[tuple[float, float]]):
    ends = [*starts[1:], float(times[-1]) + 1.0]
    out = []
    for start, end, (yaw, pitch) in zip(starts, ends, targets):
        frames = np.flatnonzero((times >= start) & (times < end))
        if len(frames):
            out.append((int(frames[0]), int(frames[-1]), round(yaw, 2), round(pitch, 2)))
    return tuple(out)


def lids_lowered(angles: np.ndarray) -> np.ndarray:
    """(T,) the share of their travel the upper lids come down by as the eyes look down (the
    lid follows the eye, so no white shows above the iris)."""
    return np.clip(-np.degrees(angles[:, 1]) / LID_TRAVEL_DEG, 0.0, 1.0)


def turned(angles: np.ndarray) -> np.ndarray:
    """(T, 3, 3) the rotations of the eyes for gaze ``angles`` (T, 2): yaw about +z after pitch
    about the person's right-hand axis (-y), so +x (ahead) turns to (cos p cos y, cos p sin y, sin p)."""
    yaw, pitch = angles[:, 0], angles[:, 1]
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    zero = np.zeros_like(yaw)
    return np.stack([np.stack([cy * cp, -sy, -cy * sp], -1),
                     np.stack([sy * cp, cy, -sy * sp], -1),
                     np.stack([sp, zero, cp], -1)], -2)


def rest_offsets(rig: EyeRig, rest_vertices: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(T, E, 3) how far each eyeball vertex moves in the rest pose to look along ``angles``."""
    arm = rest_vertices[rig.vertices] - rig.centres
    return np.einsum("tij,ej->tei", turned(angles), arm) - arm
