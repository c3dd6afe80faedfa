"""Clothes, shoes, hair and eyes for a MakeHuman body, as skinned meshes that move with it.

Garments are shells: the body faces a garment covers, copied and pushed out along the
vertex normals by the fabric's thickness, skinned with the weights of the body vertices
they came from (so they deform with the body and keep constant topology). The skin under
a garment is dropped. Skirts and hair use the base mesh's own skirt and hair-cap helpers.
Which bones a face follows (its dominant bone) and its rest height decide what covers it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import human_body as hb
from ..types import Material, Mesh

SLOTS = ("skin", "top", "bottom", "shoes", "hair", "sclera", "iris")
TORSO = {"Hips", "LowerBack", "Spine", "Spine1", "LeftShoulder", "RightShoulder", "LHipJoint", "RHipJoint"}
UPPER_ARMS = {"LeftArm", "RightArm"}
FOREARMS = {"LeftForeArm", "RightForeArm"}
THIGHS = {"LeftUpLeg", "RightUpLeg"}
SHINS = {"LeftLeg", "RightLeg"}
FEET = {"LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"}


@dataclass(frozen=True)
class Outfit:
    sleeves: str  # "short" | "long"
    bottom: str  # "trousers" | "shorts" | "skirt"
    head: str  # "long hair" | "short hair" | "cap"


@dataclass(frozen=True, eq=False)
class DressedBody:
    mesh: Mesh  # rest pose in the actor frame; face_material indexes SLOTS
    weights: np.ndarray  # (V, B)
    skeleton: hb.Skeleton
    outfit: Outfit | None  # None: a body that brings its own clothes (user characters)
    sole_vertices: np.ndarray  # indices of the vertices at the bottom of the shoes (foot contact)


def sample_outfit(rng: np.random.Generator, params: dict[str, float]) -> Outfit:
    female = params["gender"] < 0.5
    bottoms = ("trousers", "shorts", "skirt") if female else ("trousers", "shorts")
    weights = (0.55, 0.15, 0.3) if female else (0.8, 0.2)
    heads = ("long hair", "short hair", "cap")
    return Outfit(str(rng.choice(["short", "long"], p=[0.45, 0.55])), str(rng.choice(bottoms, p=weights)),
                  str(rng.choice(heads, p=[0.6, 0.3, 0.1] if female else [0.1, 0.75, 0.15])))


def _shell(vertices: np.ndarray, normals: np.ndarray, faces: np.ndarray, thickness: float):
    """New vertices (copies of the faces' vertices pushed out), their source indices, new faces."""
    used, local = hb.compact(vertices, faces)
    return vertices[used] + thickness * normals[used], used, local


def dress(shape: hb.BodyShape, outfit: Outfit) -> DressedBody:
    """The body with the outfit on; one mesh, face materials in ``SLOTS`` order. Coverage is
    decided per quad of the base mesh, whose edge loops ring the limbs and the waist, so hems
    run straight round the body."""
    verts, weights, sk = shape.vertices, shape.weights, shape.skeleton
    quads = hb.load_base_mesh().groups["body"]
    normals = hb.vertex_normals(verts, hb.triangulate(quads))
    owner = np.array(sk.names)[weights[quads].mean(axis=1).argmax(axis=1)]
    z = verts[quads].mean(axis=1)[:, 2]
    joint_z = {n: sk.heads[sk.index(n), 2] for n in ("LeftLeg", "LeftFoot", "LowerBack", "LeftForeArm", "LeftHand", "Head")}
    waist = joint_z["LowerBack"]

    def owned_by(names: set[str]) -> np.ndarray:
        return np.isin(owner, list(names))

    arms = UPPER_ARMS | (FOREARMS if outfit.sleeves == "long" else set())
    sleeve_end = joint_z["LeftHand"] + 0.03 if outfit.sleeves == "long" else joint_z["LeftForeArm"] + 0.06
    top = (owned_by(TORSO) & (z > waist - 0.06)) | (owned_by(arms) & (z > sleeve_end))
    legs = THIGHS | (SHINS if outfit.bottom == "trousers" else set())
    hem = {"trousers": joint_z["LeftFoot"] + 0.04, "shorts": joint_z["LeftLeg"] + 0.12,
           "skirt": joint_z["LeftLeg"] + 0.35}[outfit.bottom]  # under a skirt: briefs
    bottom = owned_by(TORSO | legs) & (z <= waist) & (z > hem) & ~top
    shoes = owned_by(FEET) | (z < joint_z["LeftFoot"] + 0.03)
    skin = ~(top | bottom | shoes)

    parts_v, parts_src, parts_f, parts_m = [], [], [], []
    count = 0

    def add(new_vertices: np.ndarray, source: np.ndarray, faces: np.ndarray, slot: np.ndarray | int) -> None:
        nonlocal count
        parts_v.append(new_vertices)
        parts_src.append(source)
        parts_f.append(faces + count)
        parts_m.append(np.broadcast_to(np.asarray(slot), (len(faces),)))
        count += len(new_vertices)

    used, local = hb.compact(verts, hb.triangulate(quads[skin]))
    add(verts[used], used, local, SLOTS.index("skin"))
    for mask, slot, thickness in ((top, "top", 0.012), (bottom, "bottom", 0.009), (shoes, "shoes", 0.012)):
        add(*_shell(verts, normals, hb.triangulate(quads[mask]), thickness), SLOTS.index(slot))
    if outfit.bottom == "skirt":
        add(*_helper("helper-skirt", verts, 0.0), SLOTS.index("bottom"))
    hair = hb.load_base_mesh().groups["helper-hair"]
    if outfit.head != "long hair":  # short hair and caps keep the crown of the hair helper
        hair = hair[verts[hair].mean(axis=1)[:, 2] > joint_z["Head"] + 0.06]
    head_slot = SLOTS.index("top") if outfit.head == "cap" else SLOTS.index("hair")
    add(*_shell(verts, hb.vertex_normals(verts, hb.triangulate(hair)), hb.triangulate(hair),
                0.01 if outfit.head == "cap" else 0.003), head_slot)
    for eye in ("helper-l-eye", "helper-r-eye"):
        v, src, f = _helper(eye, verts, 0.0)
        facing = hb.vertex_normals(v, f)[f].mean(axis=1)
        add(v, src, f, np.where(facing[:, 0] > 0.8, SLOTS.index("iris"), SLOTS.index("sclera")))
    vertices = np.concatenate(parts_v)
    mesh = Mesh(vertices, np.concatenate(parts_f), np.concatenate(parts_m).astype(np.int64), smooth=True)
    soles = np.flatnonzero(vertices[:, 2] < 0.02)
    return DressedBody(mesh, weights[np.concatenate(parts_src)], sk, outfit, soles)


def _helper(group: str, vertices: np.ndarray, thickness: float):
    faces = hb.group_triangles(group)
    normals = hb.vertex_normals(vertices, faces)
    return _shell(vertices, normals, faces, thickness)


SKIN_TONES = np.array([  # linear RGB, light to dark (spread of human skin albedo)
    [0.63, 0.42, 0.33], [0.55, 0.34, 0.24], [0.42, 0.25, 0.16], [0.26, 0.14, 0.08], [0.12, 0.06, 0.035]])
HAIR_COLOURS = np.array([[0.01, 0.008, 0.006], [0.05, 0.025, 0.012], [0.16, 0.08, 0.03], [0.45, 0.3, 0.14],
                         [0.35, 0.33, 0.31]])


def outfit_materials(rng: np.random.Generator, prefix: str, params: dict[str, float]) -> tuple[Material, ...]:
    """Materials in ``SLOTS`` order: skin tone follows the sampled ancestry, hair greys with age."""
    darkness = params.get("african", 0.33) * 0.85 + params.get("asian", 0.33) * 0.3 + rng.uniform(-0.1, 0.15)
    tone = np.array([np.interp(np.clip(darkness, 0, 1) * 4, np.arange(5), SKIN_TONES[:, c]) for c in range(3)])
    skin = tuple(float(c) for c in tone)
    hair_pick = HAIR_COLOURS[4] if params["age"] > 0.72 and rng.random() < 0.7 else HAIR_COLOURS[rng.integers(4)]
    hair = tuple(float(c) for c in hair_pick * rng.uniform(0.8, 1.1))

    def fabric(lo: float, hi: float) -> tuple[float, float, float]:
        return tuple(float(c) for c in rng.uniform(lo, hi, 3) * rng.uniform(0.3, 1.0))

    top, bottom = fabric(0.04, 0.75), fabric(0.02, 0.4)
    for _ in range(10):  # a top of the wearer's skin colour reads as a bare chest
        if np.linalg.norm(np.subtract(top, skin)) > 0.15:
            break
        top = fabric(0.04, 0.75)
    shoes = tuple(float(c) for c in np.full(3, rng.uniform(0.01, 0.5)) * [1.0, 0.9, 0.8])
    iris = tuple(float(c) for c in rng.choice([[0.05, 0.025, 0.01], [0.1, 0.07, 0.03], [0.08, 0.12, 0.16]]))
    scale = lambda c, k: tuple(float(x * k) for x in c)  # noqa: E731
    return (
        Material(f"{prefix}_skin", "skin", skin, scale(skin, 0.8), 0.45, 0.01),
        Material(f"{prefix}_top", "fabric", top, scale(top, 0.6), 0.85, float(rng.uniform(0.003, 0.02))),
        Material(f"{prefix}_bottom", "fabric", bottom, scale(bottom, 0.6), 0.8, float(rng.uniform(0.003, 0.01))),
        Material(f"{prefix}_shoes", "plastic", shoes, scale(shoes, 0.7), 0.5, 0.02),
        Material(f"{prefix}_hair", "hair", hair, scale(hair, 0.5), 0.4, 0.004),
        Material(f"{prefix}_sclera", "plain", (0.75, 0.72, 0.68), (0.75, 0.72, 0.68), 0.2),
        Material(f"{prefix}_iris", "plain", iris, iris, 0.2),
    )
