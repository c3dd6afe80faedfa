"""Animals: procedural skinned bodies for the paper's categories, with footfall-driven gaits.

A body is a skeleton (spine, neck, head, tail, legs of three segments) sized by the category's
proportions and varied by seed, wrapped in tubes and ellipsoids weighted to the bones along
each chain (constant topology, linear blend skinning). Gaits are built from footfalls: each
leg has a phase offset and a duty factor (walk: lateral sequence, 65% stance; trot: diagonal
pairs, 45%; bird: alternating); a stance foot is planted where its shoulder or hip will be at
mid-stance and does not move until lift-off, a swing foot arcs to its next plant, and
two-bone IK bends each leg to reach its foot. The body bobs with the gait, the head nods,
the tail wags; at stops the animal stands and looks around.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import meshes
from ..people.human_body import Skeleton
from ..locomotion import blend_weight, closed_path, path_heading, path_point, two_bone_ik, yaw
from ..people.retarget import rotation_between, skin
from ..types import Actor, Material, Mesh


@dataclass(frozen=True)
class Category:
    name: str
    length_m: tuple[float, float]  # shoulder-to-hip distance
    height_m: tuple[float, float]  # height of the back
    girth: float  # body half-height / back height
    neck: float  # neck length / body length
    neck_up_deg: float
    head: float  # head length / body length
    tail: float  # tail length / body length
    ears: str  # "pointy" | "floppy" | "long" | "round" | "none"
    coats: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...]  # (base, secondary)
    pattern_m: float  # coat pattern size: fine fur .. patches
    speeds: tuple[float, float]  # walking, trotting (m/s)
    biped: bool = False
    front_legs: float = 1.0  # front / hind leg length (chimps walk on long arms)
    face: str = "snout"  # "snout": a tapering muzzle; "round": a round skull, a short muzzle (a cat's);
    # "ape": a round skull over a bare, jutting face, a brow ridge (a chimp's)
    tail_angles: tuple[float, float, float] = (0.5, 0.8, 1.1)  # each tail bone's slope below the horizontal (rad)
    chest: float = 1.0  # the trunk's girth at the shoulders, as a share of its middle's
    limbs: float = 1.0  # how thick the legs are, as a share of a dog's
    bare: tuple[float, float, float] = (0.55, 0.38, 0.33)  # bare skin: a round or ape face's nose, an ape's face


BROWN, TAN, BLACK, WHITE, GREY = (0.2, 0.1, 0.04), (0.5, 0.32, 0.15), (0.02, 0.02, 0.02), (0.8, 0.78, 0.72), \
    (0.35, 0.33, 0.3)
CATEGORIES = {c.name: c for c in (
    Category("dog", (0.35, 0.6), (0.4, 0.65), 0.22, 0.45, 40, 0.42, 0.6, "floppy",
             ((TAN, BROWN), (BLACK, GREY), (WHITE, TAN), (BROWN, BLACK)), 0.03, (0.9, 1.8)),
    Category("cat", (0.25, 0.32), (0.22, 0.27), 0.3, 0.3, 35, 0.35, 0.9, "pointy",
             ((GREY, BLACK), (TAN, (0.6, 0.4, 0.2)), (BLACK, GREY), (WHITE, GREY)), 0.02, (0.5, 1.1),
             face="round", tail_angles=(-1.0, -1.35, -1.9), limbs=1.3, bare=(0.7, 0.42, 0.42)),
    Category("horse", (0.9, 1.1), (1.4, 1.65), 0.2, 0.7, 50, 0.45, 0.55, "pointy",
             ((BROWN, BLACK), ((0.35, 0.2, 0.1), (0.15, 0.08, 0.04)), (WHITE, GREY), (BLACK, BROWN)), 0.08, (1.3, 2.6)),
    Category("sheep", (0.5, 0.65), (0.6, 0.75), 0.32, 0.3, 30, 0.4, 0.2, "floppy",
             ((WHITE, (0.65, 0.62, 0.55)), ((0.85, 0.82, 0.75), WHITE)), 0.015, (0.8, 1.4)),
    Category("cow", (0.9, 1.1), (1.2, 1.45), 0.28, 0.35, 20, 0.42, 0.5, "floppy",
             ((WHITE, BLACK), (BROWN, WHITE), (BLACK, WHITE)), 0.25, (0.9, 1.6)),
    Category("pig", (0.6, 0.85), (0.55, 0.8), 0.33, 0.15, 10, 0.4, 0.15, "floppy",
             (((0.75, 0.5, 0.45), (0.65, 0.42, 0.38)), (BLACK, GREY)), 0.05, (0.7, 1.2)),
    Category("goat", (0.5, 0.7), (0.6, 0.8), 0.24, 0.4, 45, 0.4, 0.15, "pointy",
             ((WHITE, GREY), (BROWN, BLACK), (GREY, WHITE)), 0.05, (0.8, 1.5)),
    Category("deer", (0.7, 0.9), (0.8, 1.05), 0.2, 0.6, 55, 0.4, 0.15, "pointy",
             ((TAN, BROWN), ((0.45, 0.28, 0.14), WHITE)), 0.06, (1.0, 2.0)),
    Category("chimp", (0.42, 0.5), (0.5, 0.62), 0.26, 0.12, 15, 0.45, 0.0, "round",
             ((BLACK, (0.08, 0.06, 0.05)), ((0.1, 0.07, 0.05), BLACK)), 0.01, (0.7, 1.3), front_legs=1.45,
             face="ape", chest=1.25, limbs=1.7, bare=(0.42, 0.3, 0.23)),
    Category("bear", (0.9, 1.2), (0.9, 1.15), 0.32, 0.25, 15, 0.4, 0.08, "pointy",
             ((BROWN, BLACK), (BLACK, BROWN), (WHITE, (0.75, 0.72, 0.65))), 0.03, (0.8, 1.5)),
    Category("fox", (0.35, 0.45), (0.35, 0.45), 0.2, 0.35, 35, 0.45, 0.8, "pointy",
             (((0.6, 0.25, 0.06), WHITE), ((0.45, 0.2, 0.06), (0.1, 0.06, 0.03))), 0.04, (0.8, 1.6)),
    Category("rabbit", (0.16, 0.22), (0.18, 0.25), 0.42, 0.15, 30, 0.5, 0.15, "long",
             ((GREY, WHITE), (TAN, WHITE), (WHITE, GREY)), 0.02, (0.4, 0.9), face="round", chest=0.8),
    Category("bird", (0.2, 0.3), (0.35, 0.5), 0.4, 0.45, 70, 0.4, 0.3, "none",
             ((WHITE, (0.85, 0.6, 0.3)), (BROWN, TAN), (BLACK, (0.1, 0.15, 0.1))), 0.02, (0.5, 0.9), biped=True),
)}
LEG_NAMES = ("front_left", "front_right", "hind_left", "hind_right")
GAITS = {  # phase offset per leg (front_left, front_right, hind_left, hind_right), duty factor
    "walk": ((0.25, 0.75, 0.0, 0.5), 0.65),
    "trot": ((0.0, 0.5, 0.5, 0.0), 0.45),
    "biped": ((0.0, 0.5, 0.0, 0.5), 0.6),
}


@dataclass(frozen=True, eq=False)
class AnimalBody:
    category: Category
    mesh: Mesh  # face materials: 0 coat, 1 dark (nose, eyes, hooves), 2 bare skin
    weights: np.ndarray
    skeleton: Skeleton
    legs: tuple[tuple[int, int, int], ...]  # (upper, lower, foot) bone indices per leg
    leg_length_m: float
    foot_vertices: tuple[np.ndarray, ...]  # per leg, the vertices of its foot (contact checks)


class _Builder:
    """Collects bones and skinned tube parts."""

    def __init__(self):
        self.names, self.parents, self.heads, self.tails = [], [], [], []
        self.parts: list[tuple[Mesh, np.ndarray]] = []

    def bone(self, name: str, parent: int, head, tail) -> int:
        self.names.append(name)
        self.parents.append(parent)
        self.heads.append(np.asarray(head, float))
        self.tails.append(np.asarray(tail, float))
        return len(self.names) - 1

    def chain_tube(self, points: np.ndarray, radii: np.ndarray, bones: list[int], before: int | None = None,
                   material: int = 0, rings_per_segment: int = 4, n_sides: int = 12) -> None:
        """A tube along a polyline with one bone per segment, blended across each joint
        (and into ``before`` at its start, so limbs do not tear from the trunk)."""
        centres, ring_radii, ring_weights = [], [], []
        n_seg = len(points) - 1
        for i in range(n_seg):
            for k in range(rings_per_segment + (1 if i == n_seg - 1 else 0)):
                t = k / rings_per_segment
                centres.append(points[i] + t * (points[i + 1] - points[i]))
                ring_radii.append(radii[i] + t * (radii[i + 1] - radii[i]))
                w = np.zeros(len(self.names))
                near_start, near_end = max(0.0, 0.5 - t / 0.4), max(0.0, 0.5 - (1 - t) / 0.4)
                prev = bones[i - 1] if i > 0 else before
                nxt = bones[i + 1] if i + 1 < n_seg else None
                w[bones[i]] = 1.0
                if prev is not None and near_start > 0:
                    w[prev], w[bones[i]] = near_start, 1.0 - near_start
                if nxt is not None and near_end > 0:
                    w[nxt], w[bones[i]] = near_end, 1.0 - near_end
                ring_weights.append(w)
        mesh = meshes.tube(np.array(centres), np.array(ring_radii), n_sides=n_sides, material=material)
        rings = np.repeat(np.array(ring_weights), n_sides, axis=0)
        self.parts.append((mesh, np.concatenate([rings, ring_weights[:1], ring_weights[-1:]])))

    def rigid(self, mesh: Mesh, bone: int) -> None:
        """A part that follows one bone."""
        w = np.zeros((len(mesh.vertices), len(self.names)))
        w[:, bone] = 1.0
        self.parts.append((mesh, w))

    def blob(self, centre, radii, bone: int, material: int = 0) -> None:
        self.rigid(meshes.uv_sphere(centre, radii, n_rings=6, n_sides=10, material=material), bone)

    def finish(self) -> tuple[Mesh, np.ndarray, Skeleton]:
        mesh = meshes.merge([m for m, _ in self.parts])
        n_bones = len(self.names)
        weights = np.concatenate([np.pad(w, ((0, 0), (0, n_bones - w.shape[1]))) for _, w in self.parts])
        skeleton = Skeleton(tuple(self.names), np.array(self.parents), np.array(self.heads), np.array(self.tails))
        return Mesh(mesh.vertices, mesh.faces, mesh.face_material, smooth=True), weights, skeleton


def build_animal(category: Category, rng: np.random.Generator) -> AnimalBody:
    """One animal of the category, its size and proportions varied by ``rng``."""
    L = rng.uniform(*category.length_m)
    H = rng.uniform(*category.height_m)
    t = category.girth * H * rng.uniform(0.9, 1.1)  # body half-height
    z_body = H - t
    leg = z_body
    toe_r = max(0.012, 0.06 * leg)
    b = _Builder()
    hip, shoulder = np.array([-L / 2, 0.0, z_body]), np.array([L / 2, 0.0, z_body * category.front_legs])
    if category.biped:  # a bird's body sits over its legs, tilted up at the front
        hip, shoulder = np.array([-L / 2, 0.0, z_body]), np.array([L / 2, 0.0, z_body + 0.35 * L])
    mid = (hip + shoulder) / 2
    root = b.bone("root", -1, hip, mid)
    spine = b.bone("spine", root, mid, shoulder)
    up = np.radians(category.neck_up_deg)
    neck_len = category.neck * L + 0.05 * H
    head_base = shoulder + neck_len * np.array([np.cos(up), 0.0, np.sin(up)])
    neck = b.bone("neck", spine, shoulder, head_base)
    head_len = category.head * L
    nose = head_base + head_len * np.array([0.95, 0.0, -0.3])
    head = b.bone("head", neck, head_base, nose)
    tail_bones = []
    if category.tail > 0:
        tail_len = category.tail * L
        tail_pts = [hip - [0.1 * L, 0, -0.2 * t]]
        for a in category.tail_angles:
            tail_pts.append(tail_pts[-1] + tail_len / 3 * np.array([-np.cos(a), 0.0, -np.sin(a)]))
        for k in range(3):
            tail_bones.append(b.bone(f"tail_{k}", tail_bones[-1] if tail_bones else root, tail_pts[k], tail_pts[k + 1]))
    legs = []
    half_width = 0.55 * t
    for name in (LEG_NAMES[2:] if category.biped else LEG_NAMES):
        front = name.startswith("front")
        side = 1.0 if name.endswith("left") else -1.0
        attach = (shoulder if front else hip) + [0.0, side * half_width, 0.0]
        if category.biped:
            attach = mid + [0.0, side * half_width, -0.3 * t]
        length = attach[2] - toe_r
        bend = -1.0 if front else 1.0  # elbows point back, stifles forward
        # Bent at rest, so that the legs reach their plants at lift-off and touch-down.
        knee = attach + [bend * 0.15 * length, 0.0, -0.47 * length]
        ankle = attach + [-bend * 0.05 * length, 0.0, -0.8 * length]
        toe = np.array([attach[0] + 0.06 * length, attach[1], toe_r])
        parent = spine if front else root
        upper = b.bone(f"{name}_upper", parent, attach, knee)
        lower = b.bone(f"{name}_lower", upper, knee, ankle)
        foot = b.bone(f"{name}_foot", lower, ankle, toe)
        legs.append((upper, lower, foot))
    # Skin: trunk, neck, head, ears, tail, legs.
    axis = (shoulder - hip) / np.linalg.norm(shoulder - hip)  # a chimp's back slopes up to its shoulders
    rump, brisket = hip - 0.18 * L * axis, shoulder + 0.12 * L * axis
    trunk = np.array([rump, hip, mid, shoulder, brisket])
    profile = t * np.array([0.55, 0.95, (1 + category.chest) / 2, 0.95 * category.chest, 0.55 * category.chest])
    b.chain_tube(trunk, np.stack([profile * 0.85, profile], axis=1), [root, root, spine, spine], n_sides=16)
    neck_r = 0.45 * t if category.neck > 0.2 else 0.7 * t
    b.chain_tube(np.array([shoulder, head_base]), np.array([[neck_r, neck_r * 1.1], [neck_r * 0.7, neck_r * 0.8]]),
                 [neck], before=spine)
    if category.face == "snout":
        head_r = max(0.25 * head_len, 0.6 * neck_r)
        b.chain_tube(np.array([head_base - (nose - head_base) * 0.15, head_base + (nose - head_base) * 0.45, nose]),
                     np.array([[head_r, head_r], [head_r * 0.95, head_r * 0.9], [head_r * 0.45, head_r * 0.4]]),
                     [head, head], before=neck)
        b.blob(nose, [head_r * 0.22] * 3, head, material=1)
        eyes = head_base + (nose - head_base) * 0.35 + [0.0, head_r * 0.75, head_r * 0.45]
        ears_at = head_base + [-0.1 * head_r, head_r * 0.7, head_r * 0.6]
    else:
        head_r, skull = _round_head(b, category.face, head_base, head_len, head, neck, neck_r)
        eyes = skull + head_r * np.array([0.82, 0.42, 0.18 if category.face == "round" else 0.02])
        ears_at = skull + head_r * np.array([-0.05, 0.55 if category.ears == "pointy" else 0.92,
                                             0.55 if category.ears == "pointy" else 0.1])
    for side in (1.0, -1.0):
        mirror = np.array([1.0, side, 1.0])
        b.blob(eyes * mirror, [head_r * 0.14] * 3, head, material=1)
        if category.ears != "none":
            b.rigid(_ear(category.ears, ears_at * mirror, head_r, side), head)
    if category.biped:  # folded wings along the body, and a beak
        for side in (1.0, -1.0):
            b.blob(mid + [-0.1 * L, side * 0.9 * half_width, 0.15 * t], [0.55 * L, 0.18 * t, 0.55 * t], spine)
        b.blob(nose + (nose - head_base) * 0.2, [0.35 * head_len, 0.12 * head_len, 0.1 * head_len], head, material=1)
    if tail_bones:
        b.chain_tube(np.array(tail_pts), np.array([[0.25 * t, 0.25 * t], [0.18 * t, 0.18 * t],
                                                   [0.12 * t, 0.12 * t], [0.05 * t, 0.05 * t]]), tail_bones, before=root,
                     rings_per_segment=3, n_sides=8)
    foot_parts = []
    for upper, lower, foot in legs:
        pts = np.array([b.heads[upper], b.heads[lower], b.heads[foot], b.tails[foot]])
        r0 = (0.32 * t if not category.biped else 0.12 * t) * category.limbs
        radii = np.array([[r0, r0 * 1.1], [r0 * 0.55, r0 * 0.6], [toe_r, toe_r * 1.1], [toe_r, toe_r]])
        b.chain_tube(pts, radii, [upper, lower, foot], before=b.parents[upper], n_sides=10, rings_per_segment=3)
        start = sum(len(m.vertices) for m, _ in b.parts[:-1])
        foot_parts.append(start + np.flatnonzero(b.parts[-1][0].vertices[:, 2] < 2.5 * toe_r))
    mesh, weights, skeleton = b.finish()
    hooves = np.zeros(len(mesh.faces), bool)
    for ids in foot_parts:
        hooves |= np.isin(mesh.faces, ids).all(axis=1)
    face_material = np.where(hooves & (category.name in ("horse", "cow", "goat", "deer", "pig", "sheep")), 1,
                             mesh.face_material)
    sole = min(mesh.vertices[ids, 2].min() for ids in foot_parts)  # stand the rest pose on the floor
    mesh = Mesh(mesh.vertices - [0, 0, sole], mesh.faces, face_material, smooth=True)
    skeleton = Skeleton(skeleton.names, skeleton.parents, skeleton.heads - [0, 0, sole], skeleton.tails - [0, 0, sole])
    return AnimalBody(category, mesh, weights / weights.sum(axis=1, keepdims=True), skeleton, tuple(legs), leg,
                      tuple(foot_parts))


def _round_head(b: _Builder, face: str, base: np.ndarray, length: float, head: int, neck: int,
                neck_r: float) -> tuple[float, np.ndarray]:
    """A round skull in front of the neck (its radius and centre) and its face: a cat's short
    muzzle and nose, or an ape's bare face jutting under a brow ridge (bare skin: material 2)."""
    r = max(0.42 * length, 0.75 * neck_r)
    skull = base + r * np.array([0.55, 0.0, 0.15])
    b.chain_tube(np.array([base - [0.3 * r, 0, 0], skull - [0.55 * r, 0, 0]]),
                 np.array([[neck_r * 0.8, neck_r * 0.8], [r * 0.8, r * 0.8]]), [head], before=neck)
    b.blob(skull, [r, 0.92 * r, 0.9 * r], head)
    if face == "round":
        b.blob(skull + r * np.array([0.72, 0.0, -0.32]), r * np.array([0.42, 0.5, 0.34]), head)
        b.blob(skull + r * np.array([1.08, 0.0, -0.18]), r * np.array([0.1, 0.13, 0.08]), head, material=2)
    else:
        b.blob(skull + r * np.array([0.52, 0.0, -0.12]), r * np.array([0.52, 0.72, 0.78]), head, material=2)
        b.blob(skull + r * np.array([0.88, 0.0, -0.5]), r * np.array([0.45, 0.5, 0.36]), head, material=2)
        b.blob(skull + r * np.array([0.9, 0.0, 0.2]), r * np.array([0.2, 0.75, 0.14]), head)
    return r, skull


def _ear(kind: str, at: np.ndarray, head_r: float, side: float) -> Mesh:
    """One ear on the ``side`` (+1 left) of a head facing +x: a pointed cone, a hanging or long
    ellipsoid, or an ape's round, outstanding disc of bare skin."""
    if kind == "pointy":
        tip = at + head_r * np.array([-0.05, side * 0.3, 0.85])
        ring = np.array([at, at + 0.5 * (tip - at), tip])
        radii = head_r * np.array([[0.09, 0.34], [0.06, 0.2], [0.01, 0.02]])
        return meshes.tube(ring, radii, n_sides=8)
    if kind == "round":
        return meshes.uv_sphere(at, head_r * np.array([0.3, 0.07, 0.36]), n_rings=6, n_sides=10, material=2)
    size = {"floppy": (0.3, 0.12, 0.6), "long": (0.25, 0.12, 1.6)}[kind]
    drop = -1.0 if kind == "floppy" else 1.0
    centre = at + [0.0, 0.0, (drop * (0.6 + size[2] * 0.8) - 0.6) * head_r]
    return meshes.uv_sphere(centre, np.array(size) * head_r * 1.3, n_rings=6, n_sides=10)


def coat_materials(category: Category, rng: np.random.Generator, prefix: str) -> tuple[Material, Material, Material]:
    """The coat (material 0), the dark nose, eyes and hooves (1) and bare skin (2)."""
    base, secondary = category.coats[rng.integers(len(category.coats))]
    jitter = rng.uniform(0.85, 1.15)
    base = tuple(float(np.clip(c * jitter, 0, 1)) for c in base)
    return (Material(f"{prefix}_coat", "fabric", base, tuple(float(c) for c in secondary), 0.8,
                     category.pattern_m * rng.uniform(0.8, 1.25)),
            Material(f"{prefix}_dark", "plain", (0.02, 0.018, 0.016), (0.02, 0.018, 0.016), 0.35),
            Material(f"{prefix}_bare", "skin", category.bare, tuple(0.8 * c for c in category.bare), 0.55, 0.01))


@dataclass(frozen=True, eq=False)
class Gaited:
    rotations: np.ndarray  # (T, B, 3, 3)
    root: np.ndarray  # (T, 3)
    floor_xy: np.ndarray  # (T, 2)
    stance: np.ndarray  # (T, legs) bool: the foot is planted
    gait: str
    stops: tuple[tuple[float, float], ...]


def animate(body: AnimalBody, path: np.ndarray, times: np.ndarray, rng: np.random.Generator) -> Gaited:
    """The animal walking (or trotting) round the closed ``path`` with stops to stand and look around."""
    cat, sk = body.category, body.skeleton
    gait = "biped" if cat.biped else str(rng.choice(["walk", "trot"], p=[0.6, 0.4]))
    speed = cat.speeds[1 if gait == "trot" else 0] * rng.uniform(0.8, 1.1) * np.clip(body.leg_length_m / 0.5, 0.4, 1.6)
    speed = min(speed, cat.speeds[1])
    stride = body.leg_length_m * (1.0 if gait == "trot" else 0.75)
    offsets, duty = GAITS[gait]
    closed, arc = closed_path(path)
    n = len(times)
    idle = np.zeros(n)
    stops, t = [], times[0] + rng.uniform(2.0, 6.0)
    while t < times[-1]:
        length = rng.uniform(2.0, 4.0)
        idle = np.maximum(idle, blend_weight(times, t, t + length))
        stops.append((float(t), float(t + length)))
        t += length + rng.uniform(3.0, 7.0)
    dt = np.diff(times, prepend=times[0])
    s = float(rng.uniform(0, arc[-1])) + np.cumsum(speed * (1 - idle) * dt)
    phase = s / stride + 1e-9 * np.arange(n)  # strictly increasing, for interpolation
    xy, heading = path_point(closed, arc, s), path_heading(closed, arc, s, 0.25 * body.leg_length_m + 0.1)
    bob = (0.025 if gait == "trot" else 0.012) * body.leg_length_m * np.cos(4 * np.pi * phase) * (1 - idle)
    turn = yaw(heading)
    mid_rest = sk.heads[sk.index("spine")]
    root_rest = sk.heads[0]
    # The trunk stays level and turns with the path (its middle on the path); the gait lifts it.
    root = np.column_stack([xy, np.zeros(n)]) + np.einsum("tij,j->ti", turn, root_rest - [mid_rest[0], 0, 0])
    root[:, 2] = root_rest[2] + bob
    rotations = np.repeat(turn[:, None], len(sk.names), axis=1).copy()
    look = yaw(0.5 * np.sin(0.9 * times + rng.uniform(0, 6)) * idle)  # standing: looks around
    rotations[:, sk.index("neck")] = turn @ look
    rotations[:, sk.index("head")] = turn @ look @ _pitch(np.radians(4.0) * np.sin(2 * np.pi * phase) * (1 - idle))
    wag = 0.35 * np.sin(2 * np.pi * rng.uniform(0.8, 1.6) * times)
    for k in range(3):
        if f"tail_{k}" in sk.names:
            rotations[:, sk.index(f"tail_{k}")] = turn @ yaw(wag * (k + 1) / 3)
    stance = np.zeros((n, len(body.legs)), bool)
    leg_offsets = offsets[2:] if cat.biped else offsets
    for leg_index, ((upper, lower, foot), offset) in enumerate(zip(body.legs, leg_offsets)):
        attach_rest, toe_rest = sk.heads[upper], sk.tails[foot]
        neutral = root + np.einsum("tij,j->ti", turn, toe_rest - root_rest)  # where the foot stands under the body
        neutral[:, 2] = toe_rest[2] - body.mesh.vertices[body.foot_vertices[leg_index], 2].min()  # sole on the floor
        u = phase + offset
        cycle, q = np.floor(u), u - np.floor(u)
        plant_of = {}
        for k in np.unique(cycle):
            for c in (k - 1, k, k + 1):
                if c not in plant_of:
                    when = np.interp(c + duty / 2, u, np.arange(n))
                    plant_of[c] = np.array([np.interp(when, np.arange(n), neutral[:, j]) for j in range(3)])
        on = q < duty
        target = np.empty((n, 3))
        for i in range(n):
            if on[i]:
                target[i] = plant_of[cycle[i]]
            else:
                f = (q[i] - duty) / (1 - duty)
                f = f * f * (3 - 2 * f)
                target[i] = (1 - f) * plant_of[cycle[i]] + f * plant_of[cycle[i] + 1]
                target[i, 2] += 0.18 * body.leg_length_m * np.sin(np.pi * f)
        target = (1 - idle)[:, None] * target + idle[:, None] * neutral  # standing: feet under the body
        stance[:, leg_index] = on & (idle < 0.01) | (idle > 0.99)
        parent_rot = rotations[:, sk.parents[upper]]
        attach = root + np.einsum("tij,j->ti", parent_rot, attach_rest - root_rest)
        foot_vec = np.einsum("tij,j->ti", turn, toe_rest - sk.heads[foot])
        ankle_target = target - foot_vec
        l1 = np.linalg.norm(sk.heads[lower] - attach_rest)
        l2 = np.linalg.norm(sk.heads[foot] - sk.heads[lower])
        bend_rest = (sk.heads[lower] - attach_rest) - (sk.heads[foot] - attach_rest) * 0.5  # the knee's rest side
        knee, ankle = two_bone_ik(attach, ankle_target, l1, l2, np.einsum("tij,j->ti", turn, bend_rest))
        rest_upper = np.einsum("tij,j->ti", parent_rot, sk.heads[lower] - attach_rest)
        rotations[:, upper] = rotation_between(rest_upper, knee - attach) @ parent_rot
        rest_lower = np.einsum("tij,j->ti", rotations[:, upper], sk.heads[foot] - sk.heads[lower])
        rotations[:, lower] = rotation_between(rest_lower, ankle - knee) @ rotations[:, upper]
        rotations[:, foot] = turn
    return Gaited(rotations, root, xy, stance, gait, tuple(stops))


def _pitch(angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations about +y (positive: nose down)."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    out[..., 0, 0], out[..., 0, 2], out[..., 1, 1], out[..., 2, 0], out[..., 2, 2] = c, s, 1.0, -s, c
    return out


def build_animal_actor(category: str, rng: np.random.Generator, name: str, instance_id: int, times: np.ndarray,
                       loop: np.ndarray) -> tuple[Actor, tuple[Material, ...], dict]:
    """One animal of the category walking ``loop`` (a closed path through free floor)."""
    body = build_animal(CATEGORIES[category], rng)
    materials = coat_materials(body.category, rng, name)
    show = animate(body, loop, times, rng)
    verts = skin(body.mesh.vertices, body.weights, body.skeleton, show.rotations, show.root)
    roots = np.column_stack([show.floor_xy, np.zeros(len(times))])
    actor = Actor(name, category, instance_id, body.mesh, tuple(m.name for m in materials), verts, roots,
                  focus_height_m=float(body.mesh.vertices[:, 2].max() * 0.7))
    record = {"name": name, "category": category, "gait": show.gait, "leg_length_m": round(body.leg_length_m, 3),
              "stops_s": [list(s) for s in show.stops], "loop_centre": loop.mean(axis=0).tolist()}
    return actor, materials, record
