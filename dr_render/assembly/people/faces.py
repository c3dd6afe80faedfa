"""Faces that move: blinks, a talking mouth, smiles, raised brows and a rest expression of each
person's own.

The motion is MakeHuman's expression units (anny's ``mpfb2/targets/expression/units``, one set per
ancestry, mixed as the body's ancestry is), weighted per frame: vertex offsets in the rest pose,
turned with the bones as the skinning turns the skin, so faces are plain vertex data like the rest
of the body and their flow, depth and tracks stay exact. The performance is drawn from the
person's own generator, after the body's motion is planned (talking follows the ``talk`` acts),
and recorded: blink frames and expression episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import human_body as hb
from .retarget import skinned_offsets

UNITS = ("eye-left-closure", "eye-right-closure", "eye-left-slit", "eye-right-slit", "mouth-open",
         "mouth-parling", "mouth-corner-puller", "mouth-depression", "eyebrows-left-up", "eyebrows-right-up",
         "eyebrows-left-inner-up", "eyebrows-right-inner-up")
RACES = ("african", "asian", "caucasian")
BLINKS_PER_MINUTE = (10.0, 20.0)  # people at rest and in conversation
MAX_BLINK_GAP_S = 5.5  # nobody keeps the eyes open longer here: a blink in any 6 seconds
MIN_BLINK_GAP_S = 0.8
BLINK_CLOSING_S, BLINK_OPENING_S = 0.08, 0.15  # a lid falls faster than it rises
SYLLABLE_S = (0.14, 0.3)  # how long a mouth shape of speech lasts
SPEECH_PAUSE_SHARE = 0.15  # of syllables that are a pause
SMILES_PER_MINUTE = (0.0, 6.0)
SMILE_S = (1.5, 4.0)
EASE_S = 0.3  # into and out of a smile or a raised brow


@dataclass(frozen=True, eq=False)
class FaceRig:
    """What the expression units move: dressed-mesh vertices and each unit's offsets at weight 1."""

    vertices: np.ndarray  # (F,) indices into the dressed mesh
    offsets: np.ndarray  # (U, F, 3) actor-frame metres, in UNITS order


@dataclass(frozen=True)
class FacePerformance:
    """Unit weights per frame and what they show."""

    weights: np.ndarray  # (T, U)
    blinks: tuple[int, ...]  # the frame of every blink with its lids closed
    episodes: tuple[tuple[str, int, int], ...]  # (smile | talk | brows raised, first frame, last frame)
    rest: dict[str, float]  # the unit weights of the person's resting face

    def record(self, first_frame: int = 0) -> dict:
        """The performance with frame numbers counted from ``first_frame`` (the first time's)."""
        return {"blinks": [first_frame + k for k in self.blinks],
                "expressions": [{"name": "rest", "units": self.rest}]
                + [{"name": n, "frames": [first_frame + a, first_frame + b]} for n, a, b in self.episodes]}


def face_rig(shape: hb.BodyShape, origin: np.ndarray) -> FaceRig:
    """The units of ``shape``'s ancestry on the dressed mesh whose vertex ``origin`` names each
    vertex's base-mesh index (-1: not from the base mesh, as garments are)."""
    race = hb.label_weights(shape.params)
    folder = hb.mpfb_folder() / "targets" / "expression" / "units"
    base_offsets = np.zeros((len(UNITS), len(hb.load_base_mesh().positions), 3))
    for u, unit in enumerate(UNITS):
        for name in RACES:
            idx, delta = hb.target(str(folder / name / f"{unit}.target.gz"))
            base_offsets[u, idx] += race[name] * delta
    touched = np.abs(base_offsets).sum(axis=(0, 2)) > 0
    moved = np.flatnonzero((origin >= 0) & touched[np.maximum(origin, 0)])
    offsets = base_offsets[:, origin[moved]]
    return FaceRig(moved, hb.to_actor_frame(offsets.reshape(-1, 3)).reshape(offsets.shape) * shape.scale)


def perform(rng: np.random.Generator, times: np.ndarray, acts: list[dict]) -> FacePerformance:
    """A face's performance over ``times`` for a person whose ``acts`` (start_s, end_s, clip) are
    planned: blinks all along, speech while talking, smiles and raised brows now and then."""
    weights = np.zeros((len(times), len(UNITS)))
    rest = {"eye-left-slit": rng.uniform(0.0, 0.35), "mouth-depression": rng.uniform(0.0, 0.25),
            "eyebrows-left-inner-up": rng.uniform(0.0, 0.3), "mouth-corner-puller": rng.uniform(0.0, 0.15)}
    rest["eye-right-slit"], rest["eyebrows-right-inner-up"] = rest["eye-left-slit"], rest["eyebrows-left-inner-up"]
    rest = {k: round(float(v), 3) for k, v in rest.items()}
    for name, w in rest.items():
        weights[:, UNITS.index(name)] = w
    blinks, closure = _blinks(rng, times)
    for eye in ("eye-left-closure", "eye-right-closure"):
        weights[:, UNITS.index(eye)] = closure
    episodes = []
    talks = [(a["start_s"], a["end_s"]) for a in acts if a["clip"].startswith("talk")]
    for start, end in talks:
        opening, lips = _speech(rng, times, start, end)
        weights[:, UNITS.index("mouth-open")] += opening
        weights[:, UNITS.index("mouth-parling")] += lips
        episodes.append(("talk", *_frames(times, start, end)))
    smile_rate = rng.uniform(*SMILES_PER_MINUTE)
    for start in _events(rng, times, smile_rate, talks):
        end = start + rng.uniform(*SMILE_S)
        weights[:, UNITS.index("mouth-corner-puller")] += rng.uniform(0.35, 0.8) * _eased(times, start, end)
        episodes.append(("smile", *_frames(times, start, end)))
    for start, end in talks:  # brows go up on a stressed word or two
        for beat in _events(rng, times, 8.0, [(start, end)], only_within=True):
            span = rng.uniform(0.6, 1.2)
            raised = rng.uniform(0.3, 0.7) * _eased(times, beat, beat + span)
            for brow in ("eyebrows-left-up", "eyebrows-right-up"):
                weights[:, UNITS.index(brow)] += raised
            episodes.append(("brows raised", *_frames(times, beat, beat + span)))
    np.clip(weights, 0.0, 1.0, out=weights)
    weights = with_lids_lowered(weights, np.zeros(len(times)))  # a narrowed eye closes only the rest of the way
    return FacePerformance(weights, blinks, tuple(sorted(episodes, key=lambda e: (e[1], e[0]))), rest)


def with_lids_lowered(weights: np.ndarray, lowered: np.ndarray) -> np.ndarray:
    """Unit ``weights`` (T, U) with both upper lids lowered by the share ``lowered`` (T,) of
    the rest of their travel (the lids follow the eyes down), never closing a narrowed eye
    past its slit."""
    out = weights.copy()
    for side in ("left", "right"):
        closure, slit = UNITS.index(f"eye-{side}-closure"), UNITS.index(f"eye-{side}-slit")
        out[:, closure] = np.minimum(out[:, closure] + lowered * (1.0 - out[:, closure]), 1.0 - out[:, slit])
    return out


def posed_offsets(rig: FaceRig, weights: np.ndarray, rotations: np.ndarray, face: np.ndarray) -> np.ndarray:
    """(T, F, 3) the rig's vertices' offsets for unit ``weights`` (T, U), turned with the skin
    (their skin ``weights`` (F, B), the bones' ``rotations`` (T, B, 3, 3))."""
    return skinned_offsets(np.einsum("tu,ufc->tfc", face, rig.offsets), weights, rotations)


def _blinks(rng: np.random.Generator, times: np.ndarray) -> tuple[tuple[int, ...], np.ndarray]:
    """Blink frames and the lids' closure per frame: gaps drawn about the person's rate, a lid
    closed for at least one frame whatever the frame rate."""
    dt = float(times[1] - times[0]) if len(times) > 1 else 1.0 / 30.0
    mean_gap = 60.0 / rng.uniform(*BLINKS_PER_MINUTE)
    closure, frames = np.zeros(len(times)), []
    t = float(times[0]) + rng.uniform(0.2, min(mean_gap, MAX_BLINK_GAP_S))
    while t <= times[-1]:
        k = int(np.argmin(np.abs(times - t)))
        frames.append(k)
        closing, opening = max(BLINK_CLOSING_S, dt), max(BLINK_OPENING_S, 1.5 * dt)
        s = times - times[k]
        closure = np.maximum(closure, np.where(s < 0, 1 + s / closing, 1 - s / opening).clip(0.0, 1.0))
        t = times[k] + float(np.clip(rng.gamma(4.0, mean_gap / 4.0), MIN_BLINK_GAP_S, MAX_BLINK_GAP_S))
    return tuple(frames), closure


def _speech(rng: np.random.Generator, times: np.ndarray, start: float, end: float) -> tuple[np.ndarray, np.ndarray]:
    """The jaw's opening and the lips' parting per frame while talking from ``start`` to ``end``:
    a syllable at a time, each opening the mouth by its own amount and closing it again."""
    opening, lips = np.zeros(len(times)), np.zeros(len(times))
    t = start + 0.2
    while t < end - 0.2:
        length = rng.uniform(*SYLLABLE_S)
        if rng.random() >= SPEECH_PAUSE_SHARE:
            phase = ((times - t) / length).clip(0.0, 1.0)
            shape = np.sin(np.pi * phase) ** 2
            opening += rng.uniform(0.12, 0.45) * shape
            lips += rng.uniform(0.3, 1.0) * shape
        t += length
    return opening, lips


def _events(rng: np.random.Generator, times: np.ndarray, per_minute: float, near: list[tuple[float, float]],
            only_within: bool = False) -> list[float]:
    """Start times of events at ``per_minute`` (three times as often within the ``near`` spans;
    only there if ``only_within``)."""
    out, t = [], float(times[0])
    while per_minute > 0:
        t += rng.exponential(60.0 / (3.0 * per_minute))
        if t > times[-1]:
            return out
        within = any(a <= t <= b for a, b in near)
        if (within or not only_within) and rng.random() < (1.0 if within else 1.0 / 3.0):
            out.append(t)
            t += EASE_S * 2
    return out


def _eased(times: np.ndarray, start: float, end: float) -> np.ndarray:
    """0 -> 1 -> 0 over ``start`` .. ``end``, eased in and out over ``EASE_S``."""
    rise = ((times - start) / EASE_S).clip(0.0, 1.0)
    fall = ((end - times) / EASE_S).clip(0.0, 1.0)
    return np.minimum(rise, fall) ** 2 * (3 - 2 * np.minimum(rise, fall))


def _frames(times: np.ndarray, start: float, end: float) -> tuple[int, int]:
    return int(np.searchsorted(times, start)), int(min(np.searchsorted(times, end), len(times) - 1))
