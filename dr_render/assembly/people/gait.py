"""A walking style per person: layered edits of the one captured walk cycle, so that people of
one sequence (and of a dataset) do not all walk alike.

Edits act on each bone's rotation relative to its parent over the cycle: the legs' and arms'
swing about their mean pose is scaled (a longer stride swings the legs further, and the phase
then advances by the longer stride, so cadence falls for the same speed), a lean pitches the
trunk, a bend flexes the elbows, a limp hurries one half of the cycle. Stride length follows
speed as human gait does (stride ~ speed^0.5, so cadence ~ speed^0.5 too). Feet are planted
afterwards (``locomotion.plant_feet``) on the edited motion, as for the captured one.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from .human_body import Skeleton
from .retarget import Motion

LEG_SWING = ("LeftUpLeg", "RightUpLeg")  # the hips; the knees keep their bend (the swinging foot its clearance)
ARM_SWING = {"LeftArm": 1, "LeftForeArm": 1, "RightArm": -1, "RightForeArm": -1}  # side: +1 left
FOREARMS = ("LeftForeArm", "RightForeArm")
UPPER_ARMS = ("LeftArm", "RightArm")
POCKETS_ARM_BACK_DEG = 18.0
TRUNK = ("LowerBack", "Spine")  # the first a rig has (CMU, Mixamo)
NECK = ("Neck", "Head")
STRIDE_SPEED_EXPONENT = 0.5
POCKETS_SHARE = 0.12
LIMP_SHARE = 0.1


@dataclass(frozen=True)
class GaitStyle:
    stride_scale: float  # stride at the captured pace, relative to the captured stride
    arm_swing: float  # the arms' swing about their mean pose, relative to the captured swing
    arm_balance: float  # the right arm's swing relative to the left's
    lean_deg: float  # trunk pitched forward (negative: upright, leaning back)
    elbow_deg: float  # elbows bent beyond the captured pose
    limp: float  # 0 even; up to 0.3, one half of the cycle hurried
    hands: str  # "swing" or "pockets" (little swing, elbows bent)
    glances_per_10s: float  # head turns towards the other people or around the room

    def record(self) -> dict:
        return {k: round(v, 3) if isinstance(v, float) else v for k, v in asdict(self).items()}


def sample_gait_style(rng: np.random.Generator, others: list[GaitStyle] = ()) -> GaitStyle:
    """A style unlike every one in ``others`` (the people already cast in the sequence): arm
    swing or stride at least clearly apart."""
    for _ in range(100):
        pockets = rng.random() < POCKETS_SHARE
        style = GaitStyle(
            stride_scale=float(rng.uniform(0.86, 1.14)),
            arm_swing=float(rng.uniform(0.05, 0.25) if pockets else rng.uniform(0.45, 1.6)),
            arm_balance=float(rng.uniform(0.8, 1.2)),
            lean_deg=float(rng.uniform(-3.0, 9.0)),
            elbow_deg=float(rng.uniform(35.0, 60.0) if pockets else rng.uniform(0.0, 25.0)),
            limp=float(rng.uniform(0.12, 0.28)) if rng.random() < LIMP_SHARE else 0.0,
            hands="pockets" if pockets else "swing",
            glances_per_10s=float(rng.uniform(0.0, 2.5)),
        )
        if all(abs(style.arm_swing - o.arm_swing) >= 0.2 or abs(style.stride_scale - o.stride_scale) >= 0.08
               for o in others):
            return style
    return style


def stride_factor(style: GaitStyle, speed_ratio: float) -> float:
    """Stride length relative to the captured stride at ``speed_ratio`` times the captured pace."""
    return style.stride_scale * speed_ratio ** STRIDE_SPEED_EXPONENT


def to_local(skeleton: Skeleton, rotations: np.ndarray) -> np.ndarray:
    """Each bone's rotation relative to its parent's (the root's is its own)."""
    local = rotations.copy()
    for b, p in enumerate(skeleton.parents):
        if p >= 0:
            local[:, b] = np.swapaxes(rotations[:, p], -1, -2) @ rotations[:, b]
    return local


def to_global(skeleton: Skeleton, local: np.ndarray) -> np.ndarray:
    out = local.copy()
    for b, p in enumerate(skeleton.parents):  # parent-first order
        if p >= 0:
            out[:, b] = out[:, p] @ local[:, b]
    return out


def scale_swing(local: np.ndarray, factor: float) -> np.ndarray:
    """(T, 3, 3) rotations with their deviation from the mean rotation scaled by ``factor``."""
    r = Rotation.from_matrix(local)
    mean = r.mean()
    deviation = (r * mean.inv()).as_rotvec()
    return (Rotation.from_rotvec(factor * deviation) * mean).as_matrix()


def flexed(skeleton: Skeleton, bone: int, degrees: float) -> np.ndarray:
    """Rotation (rest frame) that swings a bone forward (+x) about its head by ``degrees``."""
    d = skeleton.tails[bone] - skeleton.heads[bone]
    axis = np.cross(d, [1.0, 0.0, 0.0])
    return Rotation.from_rotvec(np.radians(degrees) * axis / np.linalg.norm(axis)).as_matrix()


def _bones(skeleton: Skeleton, names) -> list[int]:
    """The bones of ``names`` that the rig has (a user's rig may lack forearms or a neck)."""
    return [skeleton.index(n) for n in names if n in skeleton.names]


def style_cycle(skeleton: Skeleton, motion: Motion, style: GaitStyle, stride: float) -> Motion:
    """The cycle's rotations with the style's edits; ``stride`` is the stride factor
    (``stride_factor``) the legs' swing is scaled by."""
    local = to_local(skeleton, motion.rotations)
    for b in _bones(skeleton, LEG_SWING):
        local[:, b] = scale_swing(local[:, b], stride)
    for name, side in ARM_SWING.items():
        for b in _bones(skeleton, (name,)):
            local[:, b] = scale_swing(local[:, b], style.arm_swing * (style.arm_balance if side < 0 else 1.0))
    for b in _bones(skeleton, FOREARMS):
        local[:, b] = flexed(skeleton, b, style.elbow_deg) @ local[:, b]
    if style.hands == "pockets":  # upper arms drawn back, so that the bent forearms bring the hands to the hips
        for b in _bones(skeleton, UPPER_ARMS):
            local[:, b] = flexed(skeleton, b, -POCKETS_ARM_BACK_DEG) @ local[:, b]
    lean = np.radians(style.lean_deg)
    for bones, amount in ((_bones(skeleton, TRUNK)[:1], 1.0), (_bones(skeleton, NECK)[:1], -0.7)):  # eyes stay ahead
        for b in bones:
            local[:, b] = Rotation.from_rotvec([0.0, amount * lean, 0.0]).as_matrix() @ local[:, b]
    return replace(motion, rotations=to_global(skeleton, local))


def limp_phase(phase: np.ndarray, limp: float) -> np.ndarray:
    """Cycle phase warped so that one half of the cycle (one leg's stance) passes faster."""
    return phase + limp / (2 * np.pi) * np.sin(2 * np.pi * phase)


def glance_yaw(times: np.ndarray, heading: np.ndarray, towards: np.ndarray | None, xy: np.ndarray,
               style: GaitStyle, rng: np.random.Generator) -> np.ndarray:
    """Head yaw (radians, relative to the body) per frame: smooth turns of 1-2.5 s, towards
    ``towards`` (a point on the floor: another person) when it is within 80 degrees of the
    heading, else to a random side (looking around)."""
    yaw = np.zeros(len(times))
    duration = times[-1] - times[0]
    count = rng.poisson(style.glances_per_10s * duration / 10.0)
    for _ in range(count):
        start, length = rng.uniform(times[0], times[-1]), rng.uniform(1.0, 2.5)
        u = np.clip((times - start) / length, 0.0, 1.0)
        bump = np.sin(np.pi * u) ** 2
        if towards is not None and rng.random() < 0.7:
            bearing = np.arctan2(towards[1] - xy[:, 1], towards[0] - xy[:, 0]) - heading
            bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
            target = np.where(np.abs(bearing) < np.radians(80), bearing, 0.0)
        else:
            target = np.full(len(times), np.radians(rng.uniform(25, 55)) * rng.choice([-1, 1]))
        yaw += bump * target
    return np.clip(yaw, -np.radians(70), np.radians(70))


def rotate_subtree(skeleton: Skeleton, rotations: np.ndarray, bone: int, turn: np.ndarray) -> np.ndarray:
    """World rotations (T, B, 3, 3) with ``bone`` and all it carries turned by ``turn`` (T, 3, 3)
    about the bone's head."""
    carried = {bone}
    for b, p in enumerate(skeleton.parents):  # parent-first order: a bone follows its parent
        if p in carried:
            carried.add(b)
    turned = rotations.copy()
    for b in sorted(carried):
        turned[:, b] = turn @ rotations[:, b]
    return turned


def turn_head(skeleton: Skeleton, rotations: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """World rotations (T, B, 3, 3) with the neck and all it carries turned about the vertical
    by ``yaw`` (T,) radians, pivoting at the neck's base."""
    neck = _bones(skeleton, NECK)[:1]
    if not neck:
        return rotations
    return rotate_subtree(skeleton, rotations, neck[0], Rotation.from_rotvec(np.outer(yaw, [0.0, 0.0, 1.0])).as_matrix())
