"""Captured human motion as plain arrays: BVH files and the DeepMimic clips in ``pybullet_data``.

A ``Clip`` holds a source skeleton (joint offsets in its own axes and units) and per-frame
local joint rotations relative to that skeleton's rest pose, plus the root position in the
offsets' units. Both formats define rest frames aligned with the file's axes, so the world
rotation of a joint is the product of the local rotations down its chain.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ...errors import DrRenderError
from ...io.reading import checked_array, reading
from .human_body import package_folder

CMU_BVH_FOLDER = Path("/usr/share/assimp/models/BVH")
CMU_LICENCE = "CMU Graphics Lab Motion Capture Database terms (free for research and commercial use)"
USER_LICENCE = "supplied by the user (licence not recorded by dr-render)"
DEEPMIMIC_LICENCE = "zlib (pybullet_data; clips derived from CMU / SFU motion capture)"


# Mixamo's humanoid bone names (after its "mixamorig:" prefix) -> the CMU / cmu_mb names
# that retargeting and foot planting know.
MIXAMO_TO_CMU = {
    "Hips": "Hips", "Spine": "LowerBack", "Spine1": "Spine", "Spine2": "Spine1", "Neck": "Neck", "Head": "Head",
    **{f"{side}{part}": f"{side}{part}" for side in ("Left", "Right")
       for part in ("Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "ToeBase")},
}


def canonical_joint_names(names: list[str]) -> list[str]:
    """Joint names as the CMU skeleton spells them, where a file uses Mixamo's."""
    bare = [re.sub(r"^mixamorig\d*[:_]", "", n) for n in names]
    if "Spine2" in bare and "LeftUpLeg" in bare and "LowerBack" not in bare:
        return [MIXAMO_TO_CMU.get(n, n) for n in bare]
    return bare


class MotionError(DrRenderError, ValueError):
    """A motion file that cannot be read, with the reason."""


@dataclass(frozen=True, eq=False)
class Clip:
    name: str
    source: str
    licence: str
    joints: tuple[str, ...]  # parent-first order
    parents: np.ndarray  # (J,)
    offsets: np.ndarray  # (J, 3) rest offset from the parent joint
    ends: dict[str, np.ndarray]  # end-site offsets of chain ends
    local: Rotation  # (T * J) rotations, frame-major
    root_position: np.ndarray  # (T, 3)
    fps: float
    up: np.ndarray  # the file's up axis
    hips: tuple[str, str]  # left and right hip joints: they tell which way the rest pose faces

    @property
    def frames(self) -> int:
        return len(self.root_position)

    def world_rotations(self) -> Rotation:
        """(T * J) rotations of every joint relative to rest, in the file's axes."""
        T, J = self.frames, len(self.joints)
        local = self.local.as_matrix().reshape(T, J, 3, 3)
        world = np.empty_like(local)
        for j, p in enumerate(self.parents):
            world[:, j] = local[:, j] if p < 0 else world[:, p] @ local[:, j]
        return Rotation.from_matrix(world.reshape(-1, 3, 3))

    def rest_positions(self) -> np.ndarray:
        out = np.zeros((len(self.joints), 3))
        for j, p in enumerate(self.parents):
            out[j] = self.offsets[j] + (out[p] if p >= 0 else 0.0)
        return out

    def resampled(self, fps: float) -> "Clip":
        """The clip at another frame rate (slerp per joint, linear root)."""
        T, J = self.frames, len(self.joints)
        t_src = np.arange(T) / self.fps
        t_new = np.arange(0.0, t_src[-1] + 1e-9, 1.0 / fps)
        quats = self.local.as_quat().reshape(T, J, 4)
        out = np.empty((len(t_new), J, 4))
        for j in range(J):
            out[:, j] = Slerp(t_src, Rotation.from_quat(quats[:, j]))(t_new).as_quat()
        root = np.stack([np.interp(t_new, t_src, self.root_position[:, k]) for k in range(3)], axis=1)
        return Clip(self.name, self.source, self.licence, self.joints, self.parents, self.offsets, self.ends,
                    Rotation.from_quat(out.reshape(-1, 4)), root, fps, self.up, self.hips)


BVH_FIX = "export the clip as BVH again"


def read_bvh(path: Path, licence: str, name: str | None = None) -> Clip:
    """A BVH file (any joint names; the root must carry three position channels); a damaged or
    malformed one is named with what is wrong."""
    with reading(path, "BVH file", BVH_FIX):
        tokens = Path(path).read_text(encoding="utf-8").split()
        if not tokens or tokens[0] != "HIERARCHY":
            raise MotionError(f"{path}: not a BVH file (no HIERARCHY header)")
        clip = _parse_bvh(tokens, path, licence, name)
    if clip.fps <= 0 or not np.isfinite(clip.fps) or len(clip.root_position) == 0:
        raise MotionError(f"{path}: no frames, or a frame time that is not positive; {BVH_FIX}")
    if not (np.all(np.isfinite(clip.root_position)) and np.all(np.isfinite(clip.local.as_quat()))):
        raise MotionError(f"{path}: the motion holds NaN or infinite values; {BVH_FIX}")
    return clip


def _parse_bvh(tokens: list[str], path: Path, licence: str, name: str | None) -> Clip:
    joints, parents, offsets, channels, ends = [], [], [], [], {}
    stack: list[int] = []
    i, pending, in_end = 1, None, False
    while tokens[i] != "MOTION":
        tok = tokens[i]
        if tok in ("ROOT", "JOINT"):
            pending = tokens[i + 1]
            i += 2
        elif tok == "End":
            in_end, i = True, i + 2
        elif tok == "{":
            if not in_end:
                joints.append(pending)
                parents.append(stack[-1] if stack else -1)
                stack.append(len(joints) - 1)
            i += 1
        elif tok == "}":
            if in_end:
                in_end = False
            else:
                stack.pop()
            i += 1
        elif tok == "OFFSET":
            vec = np.array(tokens[i + 1:i + 4], float)
            if in_end:
                ends[joints[stack[-1]]] = vec
            else:
                offsets.append(vec)
            i += 4
        elif tok == "CHANNELS":
            n = int(tokens[i + 1])
            channels.append(tokens[i + 2:i + 2 + n])
            i += 2 + n
        else:
            raise MotionError(f"{path}: unexpected token {tok!r} in the hierarchy")
    n_frames = int(tokens[tokens.index("Frames:", i) + 1])
    frame_time = float(tokens[tokens.index("Time:", i) + 1])
    start = tokens.index("Time:", i) + 2
    width = sum(len(c) for c in channels)
    data = np.array(tokens[start:start + n_frames * width], float).reshape(n_frames, width)
    rot_order, root_pos = [], np.zeros((n_frames, 3))
    col = 0
    eulers = np.zeros((n_frames, len(joints), 3))
    for j, chans in enumerate(channels):
        rot = [c[0].upper() for c in chans if c.endswith("rotation")]
        rot_order.append("".join(rot))
        k = 0
        for c in chans:
            if c.endswith("position"):
                root_pos[:, "XYZ".index(c[0].upper())] = data[:, col]
            else:
                eulers[:, j, k] = data[:, col]
                k += 1
            col += 1
    if len(set(rot_order)) != 1:
        raise MotionError(f"{path}: joints use different rotation orders; only one order per file is supported")
    local = Rotation.from_euler(rot_order[0], eulers.reshape(-1, 3), degrees=True)
    renamed = dict(zip(joints, canonical_joint_names(joints)))
    joints = [renamed[j] for j in joints]
    hips = tuple(next((j for j in joints if re.match(rf"(?i)^({side}).*(upleg|thigh|hip)$", j)), None)
                 for side in ("l|left", "r|right"))
    if None in hips:
        raise MotionError(f"{path}: no left and right hip joints (names like LeftUpLeg, RightUpLeg) "
                          "to orient the skeleton")
    return Clip(name or Path(path).stem, str(path), licence, tuple(joints), np.array(parents), np.array(offsets),
                {renamed[j]: v for j, v in ends.items()}, local, root_pos, 1.0 / frame_time,
                np.array([0.0, 1.0, 0.0]), hips)


DEEPMIMIC_LAYOUT = (("chest", 4), ("neck", 4), ("right_hip", 4), ("right_knee", 1), ("right_ankle", 4),
                    ("right_shoulder", 4), ("right_elbow", 1), ("left_hip", 4), ("left_knee", 1),
                    ("left_ankle", 4), ("left_shoulder", 4), ("left_elbow", 1))
DEEPMIMIC_URDF_SCALE = 0.25  # humanoid.urdf is drawn four times life size; the clips are in metres


def _deepmimic_skeleton() -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    urdf = package_folder("pybullet_data") / "humanoid" / "humanoid.urdf"
    root = ET.fromstring(urdf.read_bytes().rstrip(b"\x00\r\n "))  # the file ends in a NUL byte
    parent_of, offset_of = {}, {}
    for joint in root.iter("joint"):
        child = joint.find("child").get("link")
        parent_of[child] = joint.find("parent").get("link")
        offset_of[child] = np.array(joint.find("origin").get("xyz").split(), float) * DEEPMIMIC_URDF_SCALE
    names = ("root",) + tuple(n for n, _ in DEEPMIMIC_LAYOUT) + ("left_wrist", "right_wrist")
    parents = np.array([-1] + [names.index(parent_of[n]) for n in names[1:]])
    offsets = np.array([np.zeros(3)] + [offset_of[n] for n in names[1:]])
    return names, parents, offsets


def read_deepmimic(path: Path, licence: str = DEEPMIMIC_LICENCE) -> Clip:
    """A DeepMimic humanoid clip: per frame a duration, root position, root quaternion (w x y z)
    and the joint rotations (quaternions, or an angle about z for knees and elbows)."""
    with reading(path, "DeepMimic motion file (JSON with a 'Frames' list)"):
        frames = checked_array(path, "Frames", json.loads(Path(path).read_text(encoding="utf-8"))["Frames"], (None, 44))
    names, parents, offsets = _deepmimic_skeleton()
    T = len(frames)
    quats = np.tile([0.0, 0.0, 0.0, 1.0], (T, len(names), 1))  # x y z w

    def wxyz(cols: np.ndarray) -> np.ndarray:
        return cols[:, [1, 2, 3, 0]]

    quats[:, 0] = wxyz(frames[:, 4:8])
    col = 8
    for name, width in DEEPMIMIC_LAYOUT:
        j = names.index(name)
        if width == 4:
            quats[:, j] = wxyz(frames[:, col:col + 4])
        else:
            quats[:, j] = Rotation.from_rotvec(np.outer(frames[:, col], [0.0, 0.0, 1.0])).as_quat()
        col += width
    foot = np.array([0.18, -0.09, 0.0]) * DEEPMIMIC_URDF_SCALE  # the foot box's centre, from the urdf
    ends = {"neck": np.array([0.0, 0.2, 0.0]), "left_ankle": foot, "right_ankle": foot}
    fps = 1.0 / float(np.median(frames[:, 0]))
    return Clip(Path(path).stem.removeprefix("humanoid3d_"), str(path), licence, names, parents, offsets, ends,
                Rotation.from_quat(quats.reshape(-1, 4)), frames[:, 1:4].copy(), fps,
                np.array([0.0, 1.0, 0.0]), ("left_hip", "right_hip"))


def deepmimic_clip(name: str) -> Clip:
    path = package_folder("pybullet_data") / "data" / "motions" / f"humanoid3d_{name}.txt"
    if not path.exists():
        known = sorted(p.stem.removeprefix("humanoid3d_") for p in path.parent.glob("humanoid3d_*.txt"))
        raise MotionError(f"no pybullet clip {name!r}; known: {', '.join(known)}")
    return read_deepmimic(path)


def cmu_clip(name: str) -> Clip:
    path = CMU_BVH_FOLDER / f"{name}.bvh"
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: install Debian's assimp-testmodels (bash install.sh does)")
    return read_bvh(path, CMU_LICENCE)
