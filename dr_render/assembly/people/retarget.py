"""Captured motion moved onto a MakeHuman skeleton, and the skinned body it poses.

Rotations are world-aligned deltas from the rest pose: a bone's rotation ``R_b`` moves
every rest point ``p`` it carries to ``R_b (p - head_b) + head_b(t)``, and a joint's new
head follows its parent (``head_b(t) = head_p(t) + R_p (head_b - head_p)``), so bone lengths
are the target's in every frame. Retargeting gives each target bone the world rotation of
its source joint composed with a rest alignment ``A_b`` that turns the target's rest bone
onto the source's rest bone: a splayed CMU rest pose or an A-pose body line up before any
motion is copied (the minimal rotation between the two bone directions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .human_body import Skeleton
from .motion_capture import Clip, MotionError

# Target bone -> (source joint, source joint whose rest offset points along the bone, or
# None for the end-site offset). Target bones left out follow their parent rigidly.
DEEPMIMIC_MAP = {
    "Hips": ("root", "chest"), "LowerBack": ("chest", "neck"), "Neck": ("neck", None),
    "LeftUpLeg": ("left_hip", "left_knee"), "LeftLeg": ("left_knee", "left_ankle"), "LeftFoot": ("left_ankle", None),
    "RightUpLeg": ("right_hip", "right_knee"), "RightLeg": ("right_knee", "right_ankle"),
    "RightFoot": ("right_ankle", None),
    "LeftArm": ("left_shoulder", "left_elbow"), "LeftForeArm": ("left_elbow", "left_wrist"),
    "RightArm": ("right_shoulder", "right_elbow"), "RightForeArm": ("right_elbow", "right_wrist"),
}
LEG_BONES = ("LeftUpLeg", "LeftLeg")


def same_name_map(clip: Clip, skeleton: Skeleton) -> dict[str, tuple[str, str | None]]:
    """For skeletons that share the target's joint names (CMU BVH and the ``cmu_mb`` rig):
    each bone's tip is the source child with the name of the target child that continues it."""
    out = {}
    for b, name in enumerate(skeleton.names):
        if name not in clip.joints:
            continue
        j = clip.joints.index(name)
        children = [skeleton.names[c] for c in np.flatnonzero(skeleton.parents == b)
                    if np.linalg.norm(skeleton.heads[c] - skeleton.tails[b]) < 1e-3]
        source_children = {clip.joints[c] for c in np.flatnonzero(clip.parents == j)}
        tip = next((c for c in children if c in source_children), None)
        if tip is None and name not in clip.ends:
            continue
        if np.linalg.norm(_tip(clip, name, tip)) > 1e-6:  # zero-length source bones give no direction
            out[name] = (name, tip)
    return out


def bone_map(clip: Clip, skeleton: Skeleton) -> dict[str, tuple[str, str | None]]:
    if "root" in clip.joints and "left_hip" in clip.joints:
        return DEEPMIMIC_MAP
    mapping = same_name_map(clip, skeleton)
    if "Hips" not in mapping or not all(b in mapping for b in LEG_BONES):
        raise MotionError(f"{clip.source}: joint names match neither the CMU skeleton (Hips, LeftUpLeg, LeftLeg, ...) "
                         "nor the DeepMimic humanoid; rename the joints or add a bone map")
    return mapping


@dataclass(frozen=True, eq=False)
class Motion:
    """Poses of one target skeleton: per frame a rotation per bone and the root head's position."""

    rotations: np.ndarray  # (T, B, 3, 3)
    root: np.ndarray  # (T, 3)
    fps: float
    sources: tuple[tuple[str, str], ...]  # (clip source, licence)

    @property
    def frames(self) -> int:
        return len(self.root)

    def window(self, start: int, stop: int) -> "Motion":
        return Motion(self.rotations[start:stop], self.root[start:stop], self.fps, self.sources)

    def mirrored(self, skeleton: Skeleton) -> "Motion":
        """The motion reflected left to right (the actor frame's y): each bone takes its
        partner's rotation, reflected. Rotations are deltas from a near-symmetric rest pose, so
        a right-handed punch becomes a left-handed one."""
        partner = [skeleton.index(mirror_name(n)) if mirror_name(n) in skeleton.names else b
                   for b, n in enumerate(skeleton.names)]
        flip = np.diag([1.0, -1.0, 1.0])
        return Motion(flip @ self.rotations[:, partner] @ flip, self.root * [1.0, -1.0, 1.0], self.fps, self.sources)


def mirror_name(name: str) -> str:
    """The bone on the other side: LeftArm <-> RightArm, LHipJoint <-> RHipJoint."""
    for a, b in (("Left", "Right"), ("Right", "Left")):
        if name.startswith(a):
            return b + name[len(a):]
    if len(name) > 1 and name[0] in "LR" and name[1].isupper():
        return {"L": "R", "R": "L"}[name[0]] + name[1:]
    return name


def source_axes(clip: Clip) -> np.ndarray:
    """Rows: the source's forward, left and up directions (the actor frame's x, y, z)."""
    rest = clip.rest_positions()
    up = clip.up / np.linalg.norm(clip.up)
    left = rest[clip.joints.index(clip.hips[0])] - rest[clip.joints.index(clip.hips[1])]
    left = left - up * (left @ up)
    left /= np.linalg.norm(left)
    return np.stack([np.cross(left, up), left, up])


def _tip(clip: Clip, joint: str, tip: str | None) -> np.ndarray:
    """Rest vector along the bone a source joint drives; a zero-length child (CMU's LowerBack
    sits on the Hips) is extended by its own first child."""
    if tip is None:
        return clip.ends[joint]
    j = clip.joints.index(tip)
    vec = clip.offsets[j].copy()
    while np.linalg.norm(vec) < 1e-6:
        children = np.flatnonzero(clip.parents == j)
        if not len(children):
            break
        j = children[0]
        vec += clip.offsets[j]
    return vec


def retarget(clip: Clip, skeleton: Skeleton, fps: float) -> Motion:
    """The clip played by the skeleton at ``fps``, root travel scaled by leg length."""
    clip = clip.resampled(fps) if abs(clip.fps - fps) > 1e-6 else clip
    mapping = bone_map(clip, skeleton)
    C = source_axes(clip)
    T, J = clip.frames, len(clip.joints)
    world = clip.world_rotations().as_matrix().reshape(T, J, 3, 3)
    world = C @ world @ C.T
    rotations = np.empty((T, len(skeleton.names), 3, 3))
    for b, name in enumerate(skeleton.names):
        if name in mapping:
            joint, tip = mapping[name]
            d_source = C @ _tip(clip, joint, tip)
            d_target = skeleton.tails[b] - skeleton.heads[b]
            align = Rotation.align_vectors(d_source[None], d_target[None])[0].as_matrix()
            rotations[:, b] = world[:, clip.joints.index(joint)] @ align
        else:
            rotations[:, b] = rotations[:, skeleton.parents[b]] if skeleton.parents[b] >= 0 else np.eye(3)
    source_leg = sum(np.linalg.norm(C @ _tip(clip, *mapping[b])) for b in LEG_BONES)
    target_leg = sum(np.linalg.norm(skeleton.tails[skeleton.index(b)] - skeleton.heads[skeleton.index(b)])
                     for b in LEG_BONES)
    root = (clip.root_position @ C.T) * (target_leg / source_leg)
    return Motion(rotations, root, fps, ((clip.source, clip.licence),))


def joint_heads(skeleton: Skeleton, rotations: np.ndarray, root: np.ndarray) -> np.ndarray:
    """(T, B, 3) posed head of every bone."""
    heads = np.empty(rotations.shape[:2] + (3,))
    for b, p in enumerate(skeleton.parents):
        if p < 0:
            heads[:, b] = root
        else:
            heads[:, b] = heads[:, p] + rotations[:, p] @ (skeleton.heads[b] - skeleton.heads[p])
    return heads


def skin(rest: np.ndarray, weights: np.ndarray, skeleton: Skeleton, rotations: np.ndarray,
         root: np.ndarray) -> np.ndarray:
    """(T, V, 3) vertex positions by linear blend skinning."""
    heads = joint_heads(skeleton, rotations, root)
    translation = heads - np.einsum("tbij,bj->tbi", rotations, skeleton.heads)
    transforms = np.concatenate([rotations, translation[..., None]], axis=-1).reshape(len(root), -1, 12)
    homogeneous = np.concatenate([rest, np.ones((len(rest), 1))], axis=1)
    out = np.empty((len(root), len(rest), 3))
    for t in range(len(root)):
        blended = (weights @ transforms[t]).reshape(-1, 3, 4)
        out[t] = np.einsum("vij,vj->vi", blended, homogeneous)
    return out


def skinned_offsets(offsets: np.ndarray, weights: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """(T, V, 3) rest-pose vertex ``offsets`` (T, V, 3) turned as linear blend skinning turns
    those vertices (their skin ``weights`` (V, B), the bones' ``rotations`` (T, B, 3, 3)):
    skinning is linear, so skinned rest + these = the skinned moved vertices."""
    blended = np.einsum("vb,tbij->tvij", weights, rotations)
    return np.einsum("tvij,tvj->tvi", blended, offsets)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T, 3, 3) minimal rotations turning directions ``a`` onto ``b`` (T, 3)."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    axis = np.cross(a, b)
    sin = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.arctan2(sin, (a * b).sum(-1, keepdims=True))
    return Rotation.from_rotvec(np.where(sin > 1e-12, axis / np.maximum(sin, 1e-12), 0.0) * angle).as_matrix()
