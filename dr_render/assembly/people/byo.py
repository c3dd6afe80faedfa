"""Bring your own people: rigged glTF / FBX characters (Mixamo bone names), BVH motion, and
SMPL-X bodies with AMASS motion. Nothing here is shipped or downloaded: the user names files.

Each source becomes what the stock people are made of: a ``DressedBody`` (rest mesh in the
actor frame, skin weights, a skeleton with CMU bone names) and ``Motion`` or act clips, so
locomotion, foot planting and the renderer treat them alike. FBX is turned into glTF by
Blender in a child process (``backends/blender/convert_character.py``), keeping bpy out of
assembly.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .clothing import SLOTS, DressedBody
from .human_body import Skeleton
from .motion_capture import USER_LICENCE, canonical_joint_names
from .retarget import Motion
from ..types import Material, Mesh
from ...errors import DrRenderError
from ...io.reading import checked_array, reading

Y_UP_TO_ACTOR = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # (left, up, forward) -> (fwd, left, up)


class SourceError(DrRenderError):
    """A user-supplied body or motion file that cannot be used, with the reason."""


def _skeleton(names: list[str], parents: np.ndarray, heads: np.ndarray) -> Skeleton:
    """Bones in parent-first order; a bone's tail is its first child's head, or half its
    parent bone's length beyond it for chain ends."""
    order: list[int] = []
    while len(order) < len(names):
        for j in range(len(names)):
            if j not in order and (parents[j] < 0 or parents[j] in order):
                order.append(j)
    new = {old: k for k, old in enumerate(order)}
    heads = heads[order]
    parents = np.array([new[parents[j]] if parents[j] >= 0 else -1 for j in order])
    tails = heads.copy()
    for b in range(len(order)):
        children = np.flatnonzero(parents == b)
        if len(children):
            tails[b] = heads[children[0]]
        elif parents[b] >= 0:
            tails[b] = heads[b] + 0.5 * (heads[b] - heads[parents[b]])
        else:
            tails[b] = heads[b] + [0.0, 0.0, 0.1]
    return Skeleton(tuple(names[j] for j in order), parents, heads, tails), np.array(order)


def _check_humanoid(skeleton: Skeleton, path: str) -> None:
    needed = ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot", "LeftArm", "RightArm")
    missing = [n for n in needed if n not in skeleton.names]
    if missing:
        raise SourceError(f"{path}: the rig lacks {', '.join(missing)}; rigs need Mixamo or CMU bone names")


def _slot_by_bone(skeleton: Skeleton, weights: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Clothing by region for bodies without garments of their own (SMPL-X)."""
    owner = np.array(skeleton.names)[weights[faces].mean(axis=1).argmax(axis=1)]
    slot = np.full(len(faces), SLOTS.index("skin"))
    top = ["LowerBack", "Spine", "Spine1", "LeftShoulder", "RightShoulder", "LeftArm", "RightArm"]
    slot[np.isin(owner, top)] = SLOTS.index("top")
    slot[np.isin(owner, ["Hips", "LeftUpLeg", "RightUpLeg", "LeftLeg", "RightLeg"])] = SLOTS.index("bottom")
    slot[np.isin(owner, ["LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"])] = SLOTS.index("shoes")
    return slot


def _dressed(vertices: np.ndarray, faces: np.ndarray, slots: np.ndarray, weights: np.ndarray,
             skeleton: Skeleton) -> DressedBody:
    """Soles on z = 0, and the vertices within 2 cm of the floor as the soles."""
    floor = vertices[:, 2].min()
    vertices = vertices - [0.0, 0.0, floor]
    skeleton = Skeleton(skeleton.names, skeleton.parents, skeleton.heads - [0, 0, floor], skeleton.tails - [0, 0, floor])
    mesh = Mesh(vertices, faces.astype(np.int64), slots.astype(np.int64), smooth=True)
    return DressedBody(mesh, weights / np.maximum(weights.sum(axis=1, keepdims=True), 1e-12), skeleton, None,
                       np.flatnonzero(vertices[:, 2] < 0.02))


# ---- glTF / FBX characters -----------------------------------------------------------------

def _accessor(gltf, blob: bytes, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    dtype = np.dtype({5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
                      5126: np.float32}[acc.componentType])
    stride = view.byteStride or width * dtype.itemsize
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    out = np.ndarray((acc.count, width), dtype, buffer=blob, offset=start, strides=(stride, dtype.itemsize))
    out = out.astype(np.float64)
    if acc.normalized and dtype.kind in "ui":
        out /= np.iinfo(dtype).max
    return out


def read_gltf_character(path: str | Path, name: str) -> tuple[DressedBody, tuple[Material, ...]]:
    """A skinned glTF character in its bind pose, with one plain material per glTF material."""
    import pygltflib

    path = Path(path)
    if path.suffix.lower() == ".fbx":  # pipeline.prepare_people converts FBX to glTF before assembly
        raise SourceError(f"{path}: an FBX character must be converted to glTF before assembly "
                          "(dr_render.pipeline.prepare_people)")
    with reading(path, "glTF file", "export the character as .glb or .gltf again"):  # struct, JSON, key errors
        gltf = pygltflib.GLTF2().load(str(path))
        gltf.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
        blob = gltf.binary_blob()
    if gltf is None or blob is None:
        raise SourceError(f"{path}: not a readable glTF file; export the character as .glb or .gltf again")
    if not gltf.skins:
        raise SourceError(f"{path}: no skin (a rigged character with an armature is needed)")
    skin = gltf.skins[0]
    joints = list(skin.joints)
    ibm = _accessor(gltf, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    heads = np.linalg.inv(ibm)[:, :3, 3] @ Y_UP_TO_ACTOR.T
    node_parent = {c: i for i, node in enumerate(gltf.nodes) for c in (node.children or [])}
    parents = np.array([joints.index(node_parent[j]) if node_parent.get(j) in joints else -1 for j in joints])
    names = canonical_joint_names([gltf.nodes[j].name or f"joint_{k}" for k, j in enumerate(joints)])
    skeleton, order = _skeleton(names, parents, heads)
    _check_humanoid(skeleton, str(path))
    remap = np.empty(len(order), np.int64)
    remap[order] = np.arange(len(order))
    verts, faces, slots, weights, colours = [], [], [], [], []
    for node in gltf.nodes:  # a skinned mesh's own node transform does not apply (glTF 2.0)
        if node.mesh is None or node.skin is None:
            continue
        for prim in gltf.meshes[node.mesh].primitives:
            if prim.attributes.JOINTS_0 is None or (prim.mode not in (None, 4)):
                continue
            pos = _accessor(gltf, blob, prim.attributes.POSITION)
            idx = _accessor(gltf, blob, prim.indices).astype(np.int64).reshape(-1, 3) if prim.indices is not None \
                else np.arange(len(pos)).reshape(-1, 3)
            j4 = _accessor(gltf, blob, prim.attributes.JOINTS_0).astype(np.int64)
            w4 = _accessor(gltf, blob, prim.attributes.WEIGHTS_0)
            dense = np.zeros((len(pos), len(joints)))
            np.add.at(dense, (np.repeat(np.arange(len(pos)), 4), remap[j4.ravel()]), w4.ravel())
            material = gltf.materials[prim.material] if prim.material is not None else None
            factor = (material.pbrMetallicRoughness.baseColorFactor if material and material.pbrMetallicRoughness
                      else None) or [0.6, 0.6, 0.6, 1.0]
            faces.append(idx + sum(len(v) for v in verts))
            slots.append(np.full(len(idx), len(colours)))
            colours.append(tuple(float(np.clip(c, 0, 1)) for c in factor[:3]))
            verts.append(pos @ Y_UP_TO_ACTOR.T)
            weights.append(dense)
    if not verts:
        raise SourceError(f"{path}: no skinned triangle mesh")
    body = _dressed(np.concatenate(verts), np.concatenate(faces), np.concatenate(slots), np.concatenate(weights),
                    skeleton)
    materials = tuple(Material(f"{name}_{k}", "plain", c, c, 0.6) for k, c in enumerate(colours))
    return body, materials


# ---- SMPL-X bodies with AMASS motion ------------------------------------------------------

SMPLX_BODY_JOINTS = (  # SMPL-X joint order (the first 25), in CMU names where they have one
    "Hips", "LeftUpLeg", "RightUpLeg", "LowerBack", "LeftLeg", "RightLeg", "Spine", "LeftFoot", "RightFoot",
    "Spine1", "LeftToeBase", "RightToeBase", "Neck", "LeftShoulder", "RightShoulder", "Head", "LeftArm", "RightArm",
    "LeftForeArm", "RightForeArm", "LeftHand", "RightHand", "jaw", "left_eye", "right_eye")


@dataclass(frozen=True, eq=False)
class SmplxModel:
    v_template: np.ndarray  # (V, 3) model space: Y up, facing +Z
    shapedirs: np.ndarray  # (V, 3, K)
    j_regressor: np.ndarray  # (J, V)
    weights: np.ndarray  # (V, J)
    parents: np.ndarray  # (J,)
    faces: np.ndarray  # (F, 3)


SMPLX_FIX = "use the npz release of SMPLX_NEUTRAL/MALE/FEMALE"


def read_smplx_model(path: str | Path) -> SmplxModel:
    """A SMPL-X model .npz, every array checked for shape and finite values."""
    with reading(path, "SMPL-X model .npz", SMPLX_FIX):
        data = np.load(path, allow_pickle=False)
        v_template = checked_array(path, "v_template", data["v_template"], (None, 3))
        n = len(v_template)
        kintree = checked_array(path, "kintree_table", data["kintree_table"], (2, None), np.int64)
        j = kintree.shape[1]
        j_regressor = data["J_regressor"]
        model = SmplxModel(v_template, checked_array(path, "shapedirs", data["shapedirs"], (n, 3, None)),
                           checked_array(path, "J_regressor", j_regressor, (j, n)),
                           checked_array(path, "weights", data["weights"], (n, j)), kintree[0].copy(),
                           checked_array(path, "f", data["f"], (None, 3), np.int64))
    model.parents[0] = -1
    if model.faces.size and (model.faces.min() < 0 or model.faces.max() >= n):
        raise SourceError(f"{path}: faces index vertices that do not exist; {SMPLX_FIX}")
    if np.any(model.parents[1:] < 0) or np.any(model.parents[1:] >= j):
        raise SourceError(f"{path}: kintree_table names parents that do not exist; {SMPLX_FIX}")
    return model


@dataclass(frozen=True, eq=False)
class AmassClip:
    poses: np.ndarray  # (T, J, 3) axis-angle per joint, model space, root orientation first
    trans: np.ndarray  # (T, 3) Z-up world
    betas: np.ndarray
    fps: float
    source: str


def read_amass(path: str | Path) -> AmassClip:
    """An AMASS motion .npz (no pickled objects are loaded), checked for shape and finite values."""
    with reading(path, "AMASS motion .npz", "use the SMPL-X-G or SMPL+H npz of the AMASS release"):
        data = np.load(path, allow_pickle=False)
        poses = checked_array(path, "poses", data["poses"], (None, None))
        if poses.shape[1] % 3 or poses.shape[1] < 66 or len(poses) == 0:
            raise SourceError(f"{path}: 'poses' is {poses.shape}: expected frames x (3 x 22 or more joints)")
        rate = data["mocap_frame_rate"] if "mocap_frame_rate" in data else data["mocap_framerate"]
        fps = float(checked_array(path, "mocap_frame_rate", rate, ()))
        if fps <= 0:
            raise SourceError(f"{path}: the frame rate is {fps}: expected a positive number")
        return AmassClip(poses.reshape(len(poses), -1, 3),
                         checked_array(path, "trans", data["trans"], (len(poses), 3)),
                         checked_array(path, "betas", data["betas"], (None,)), fps, str(path))


def smplx_body(model: SmplxModel, betas: np.ndarray) -> tuple[DressedBody, np.ndarray]:
    """The shaped SMPL-X body in the actor frame, and its rest joints in model space."""
    k = min(len(betas), model.shapedirs.shape[2])
    shaped = model.v_template + model.shapedirs[:, :, :k] @ betas[:k]
    joints = model.j_regressor @ shaped
    names = [SMPLX_BODY_JOINTS[j] if j < len(SMPLX_BODY_JOINTS) else f"smplx_{j}" for j in range(len(joints))]
    skeleton, order = _skeleton(names, model.parents, joints @ Y_UP_TO_ACTOR.T)
    if not np.array_equal(order, np.arange(len(order))):
        raise SourceError("SMPL-X joints are expected parent-first, as the released models list them")
    _check_humanoid(skeleton, "SMPL-X model")
    verts = shaped @ Y_UP_TO_ACTOR.T
    return _dressed(verts, model.faces, _slot_by_bone(skeleton, model.weights, model.faces), model.weights,
                    skeleton), joints


def amass_motion(clip: AmassClip, model: SmplxModel, rest_joints: np.ndarray, fps: float) -> Motion:
    """The clip as world rotations of the actor-frame skeleton (Z-up AMASS world), resampled to ``fps``."""
    T, J = len(clip.poses), len(model.parents)
    t_src = np.arange(T) / clip.fps
    t_new = np.arange(0.0, t_src[-1] + 1e-9, 1.0 / fps)
    pick = np.clip(np.round(t_new * clip.fps).astype(int), 0, T - 1)
    local = Rotation.from_rotvec(clip.poses[pick, :J].reshape(-1, 3)).as_matrix().reshape(len(pick), J, 3, 3)
    world = np.empty_like(local)
    for j, p in enumerate(model.parents):
        world[:, j] = local[:, j] if p < 0 else world[:, p] @ local[:, j]
    rotations = world @ Y_UP_TO_ACTOR.T  # actor-frame rest vectors -> AMASS world
    root = rest_joints[0] + clip.trans[pick]  # SMPL: the pelvis goes to its rest place plus trans
    return Motion(rotations, root, fps, ((clip.source, USER_LICENCE),))
