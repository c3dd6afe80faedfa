"""Placeholder people: a skinned tube-and-ellipsoid body walking a loop through free space.

The body is one mesh with constant topology, deformed by linear blend skinning of a small
skeleton (pelvis, spine, legs with knees, arms with elbows), so the renderer's flow must
include deformation, not only rigid motion. Real bodies and motion capture replace the
body and the gait later; the interface (an ``Actor`` with per-frame vertices) stays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import meshes
from .types import Actor, Material, Mesh, OccupancyGrid

BONES = ("root", "spine", "thigh_l", "shin_l", "thigh_r", "shin_r", "upperarm_l", "forearm_l", "upperarm_r", "forearm_r")
PARENT = {"spine": "root", "thigh_l": "root", "shin_l": "thigh_l", "thigh_r": "root", "shin_r": "thigh_r",
          "upperarm_l": "spine", "forearm_l": "upperarm_l", "upperarm_r": "spine", "forearm_r": "upperarm_r"}
PATH_CLEARANCE_M = 0.4
MIN_ACTOR_GAP_M = 0.7
CAST_SPREAD_M = 2.0  # loop centres of a cast stay this close to the first actor's


@dataclass(frozen=True, eq=False)
class Body:
    mesh: Mesh  # rest pose in the body frame: +x forward, +y left, +z up, feet on z = 0
    weights: np.ndarray  # (V, len(BONES)), rows sum to 1
    joints: dict[str, np.ndarray]  # rest-pose pivot of each bone
    leg_length_m: float


def _smoothstep(edge0: float, edge1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - edge0) / (edge1 - edge0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _limb(top: np.ndarray, bottom: np.ndarray, r_top: float, r_bottom: float, n_rings: int) -> Mesh:
    s = np.linspace(0.0, 1.0, n_rings)
    centres = top + s[:, None] * (bottom - top)
    radii = np.repeat((r_top + s * (r_bottom - r_top))[:, None], 2, axis=1)
    return meshes.tube(centres, radii, n_sides=10)


def build_body(rng: np.random.Generator) -> Body:
    """A body of sampled height and build. Materials: 0 skin, 1 top, 2 trousers."""
    h = rng.uniform(1.55, 1.9) / 1.75  # stature relative to 1.75 m
    girth = rng.uniform(0.85, 1.2)
    j = {
        "root": np.array([0.0, 0.0, 0.95 * h]),
        "spine": np.array([0.0, 0.0, 1.0 * h]),
        "thigh_l": np.array([0.0, 0.09 * girth, 0.92 * h]), "thigh_r": np.array([0.0, -0.09 * girth, 0.92 * h]),
        "shin_l": np.array([0.0, 0.09 * girth, 0.5 * h]), "shin_r": np.array([0.0, -0.09 * girth, 0.5 * h]),
        "upperarm_l": np.array([0.0, 0.2 * girth, 1.42 * h]), "upperarm_r": np.array([0.0, -0.2 * girth, 1.42 * h]),
        "forearm_l": np.array([0.0, 0.22 * girth, 1.13 * h]), "forearm_r": np.array([0.0, -0.22 * girth, 1.13 * h]),
    }
    ankle_z, wrist_z = 0.08 * h, 0.85 * h
    parts: list[tuple[Mesh, np.ndarray]] = []  # mesh and a function of its vertices giving weights
    bone = {b: i for i, b in enumerate(BONES)}

    def one_hot(mesh: Mesh, name: str) -> np.ndarray:
        w = np.zeros((len(mesh.vertices), len(BONES)))
        w[:, bone[name]] = 1.0
        return w

    torso_z = np.linspace(0.86 * h, 1.48 * h, 9)
    torso_r = np.stack([0.11 * girth * (1 + 0.15 * np.sin(np.linspace(0, np.pi, 9))),
                        0.17 * girth * (1 + 0.1 * np.sin(np.linspace(0, np.pi, 9)))], axis=1)
    torso = meshes.tube(np.stack([np.zeros(9), np.zeros(9), torso_z], axis=1), torso_r, n_sides=14, material=1)
    w = np.zeros((len(torso.vertices), len(BONES)))
    up = _smoothstep(0.95 * h, 1.1 * h, torso.vertices[:, 2])
    w[:, bone["spine"]], w[:, bone["root"]] = up, 1 - up
    parts.append((torso, w))
    neck = _limb(np.array([0, 0, 1.46 * h]), np.array([0, 0, 1.56 * h]), 0.05, 0.05, 3)
    head = meshes.uv_sphere([0.01, 0.0, 1.64 * h], [0.1, 0.085, 0.115], material=0)
    parts += [(neck, one_hot(neck, "spine")), (head, one_hot(head, "spine"))]
    for side in ("l", "r"):
        y = j[f"thigh_{side}"][1]
        leg = _limb(np.array([0, y, 0.96 * h]), np.array([0, y, ankle_z]), 0.08 * girth, 0.045, 14)
        leg = Mesh(leg.vertices, leg.faces, np.full(len(leg.faces), 2), True)
        w = np.zeros((len(leg.vertices), len(BONES)))
        below_knee = _smoothstep(j[f"shin_{side}"][2] + 0.05, j[f"shin_{side}"][2] - 0.05, leg.vertices[:, 2])
        w[:, bone[f"shin_{side}"]], w[:, bone[f"thigh_{side}"]] = below_knee, 1 - below_knee
        parts.append((leg, w))
        foot = meshes.box([-0.05, y - 0.045, 0.0], [0.2, y + 0.045, ankle_z + 0.01], material=0)
        parts.append((foot, one_hot(foot, f"shin_{side}")))
        ys = j[f"upperarm_{side}"][1]
        arm = _limb(np.array([0, ys, 1.45 * h]), np.array([0, ys * 1.12, wrist_z]), 0.05 * girth, 0.035, 12)
        elbow_z = j[f"forearm_{side}"][2]
        sleeve = (arm.vertices[arm.faces].mean(axis=1)[:, 2] > elbow_z).astype(int)  # short sleeves
        arm = Mesh(arm.vertices, arm.faces, sleeve, True)
        w = np.zeros((len(arm.vertices), len(BONES)))
        below_elbow = _smoothstep(elbow_z + 0.04, elbow_z - 0.04, arm.vertices[:, 2])
        w[:, bone[f"forearm_{side}"]], w[:, bone[f"upperarm_{side}"]] = below_elbow, 1 - below_elbow
        parts.append((arm, w))
        hand = meshes.uv_sphere([0.0, ys * 1.12, wrist_z - 0.06], [0.035, 0.025, 0.07], n_rings=5, n_sides=8)
        parts.append((hand, one_hot(hand, f"forearm_{side}")))
    mesh = meshes.merge([m for m, _ in parts])
    mesh = Mesh(mesh.vertices, mesh.faces, mesh.face_material, smooth=True)
    return Body(mesh, np.concatenate([w for _, w in parts]), j, leg_length_m=0.92 * h)


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _about(pivot: np.ndarray, rot: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = pivot - rot @ pivot
    return out


def pose_body(body: Body, phase: float, world_xy: np.ndarray, heading: float, speed_ratio: float) -> np.ndarray:
    """Skinned vertex positions (V, 3) in the world for one instant of the walk cycle.

    ``phase`` is the gait phase in radians (one stride per 2*pi), ``heading`` the walking
    direction (radians from +x), ``speed_ratio`` 0 (standing) .. 1 (full stride)."""
    a = speed_ratio
    swing = {"l": np.sin(phase), "r": np.sin(phase + np.pi)}
    local: dict[str, np.ndarray] = {}
    bob = 0.02 * a * abs(np.cos(phase))
    root = np.eye(4)
    root[2, 3] = bob
    local["root"] = root
    local["spine"] = _about(body.joints["spine"], _rot_y(0.05 * a))  # slight forward lean
    for side in ("l", "r"):
        s = swing[side]
        local[f"thigh_{side}"] = _about(body.joints[f"thigh_{side}"], _rot_y(-0.45 * a * s))
        knee = 0.1 + 0.6 * a * max(0.0, np.sin(phase + (0.0 if side == "l" else np.pi) + 1.2))
        local[f"shin_{side}"] = _about(body.joints[f"shin_{side}"], _rot_y(knee))
        local[f"upperarm_{side}"] = _about(body.joints[f"upperarm_{side}"], _rot_y(0.35 * a * s))
        local[f"forearm_{side}"] = _about(body.joints[f"forearm_{side}"], _rot_y(-0.25 - 0.2 * a))
    glob: dict[str, np.ndarray] = {}
    for name in BONES:  # parents come before children in BONES
        glob[name] = local[name] if name == "root" else glob[PARENT[name]] @ local[name]
    c, s = np.cos(heading), np.sin(heading)
    place = np.array([[c, -s, 0, world_xy[0]], [s, c, 0, world_xy[1]], [0, 0, 1, 0], [0, 0, 0, 1]])
    stacked = np.stack([place @ glob[b] for b in BONES])  # (B, 4, 4)
    blended = np.einsum("vb,bij->vij", body.weights, stacked)  # linear blend skinning
    return np.einsum("vij,vj->vi", blended[:, :3, :3], body.mesh.vertices) + blended[:, :3, 3]


def _loop(centre: np.ndarray, radii: np.ndarray, tilt: float, n: int = 400) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    pts = np.stack([radii[0] * np.cos(t), radii[1] * np.sin(t)], axis=1)
    c, s = np.cos(tilt), np.sin(tilt)
    return pts @ np.array([[c, s], [-s, c]]) + centre


def sample_walk_loop(occupancy: OccupancyGrid, rng: np.random.Generator, near: np.ndarray | None = None,
                     clearance_m: float = PATH_CLEARANCE_M, attempts: int = 200) -> np.ndarray:
    """A closed elliptical walking path (K, 2) whose every point has walking clearance,
    centred within ``CAST_SPREAD_M`` of ``near`` where possible (so one camera can film the cast)."""
    candidates = occupancy.free_cells_xy(clearance_m)
    if len(candidates) == 0:
        raise ValueError("no free floor space for a walking path")
    if near is not None:
        close = np.linalg.norm(candidates - near, axis=1) <= CAST_SPREAD_M
        candidates = candidates[close] if close.any() else candidates
    for attempt in range(attempts):
        shrink = 1.0 - 0.7 * attempt / attempts
        centre = candidates[rng.integers(len(candidates))]
        radii = rng.uniform(0.5, 1.6, 2) * shrink
        loop = _loop(centre, radii, rng.uniform(0, np.pi))
        if np.all(occupancy.clearance_at(loop) >= clearance_m):
            return loop if rng.random() < 0.5 else loop[::-1]
    raise ValueError("could not fit a walking loop into the free floor space")


def walk_along(body: Body, loop: np.ndarray, times: np.ndarray, speed: float, start: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex positions (T, V, 3) and floor positions (T, 3) walking ``loop`` at ``speed`` m/s."""
    closed = np.vstack([loop, loop[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    length = arc[-1]
    stride = 1.35 * body.leg_length_m  # distance covered by one gait cycle
    frames, roots = [], []
    for t in times:
        s = (start + speed * t) % length
        xy = np.array([np.interp(s, arc, closed[:, 0]), np.interp(s, arc, closed[:, 1])])
        ahead = (s + 0.05) % length
        tangent = np.array([np.interp(ahead, arc, closed[:, 0]), np.interp(ahead, arc, closed[:, 1])]) - xy
        heading = float(np.arctan2(tangent[1], tangent[0]))
        phase = 2 * np.pi * (start + speed * t) / stride
        frames.append(pose_body(body, phase, xy, heading, 1.0))
        roots.append([xy[0], xy[1], 0.0])
    return np.stack(frames), np.array(roots)


def skin_materials(rng: np.random.Generator, index: int) -> dict[str, Material]:
    """Skin, top and trousers for one person (keys are the material names)."""
    tone = rng.uniform(0.0, 1.0)
    skin = tuple(float(c) for c in np.array([0.6, 0.38, 0.28]) * (1.0 - 0.75 * tone) + np.array([0.05, 0.03, 0.02]))
    top = tuple(float(c) for c in rng.uniform(0.03, 0.6, 3))
    trousers = tuple(float(c) for c in rng.uniform(0.02, 0.3, 3))
    return {
        f"person_{index}_skin": Material(f"person_{index}_skin", "skin", skin, tuple(c * 0.85 for c in skin), 0.5, 0.02),
        f"person_{index}_top": Material(f"person_{index}_top", "fabric", top, tuple(c * 0.7 for c in top), 0.85, 0.01),
        f"person_{index}_trousers": Material(f"person_{index}_trousers", "fabric", trousers,
                                             tuple(c * 0.7 for c in trousers), 0.85, 0.006),
    }


def place_people(occupancy: OccupancyGrid, count: int, times: np.ndarray, first_id: int,
                 rng: np.random.Generator) -> tuple[list[Actor], dict[str, Material], list[dict]]:
    """``count`` walking people that keep their distance from each other."""
    for _attempt in range(50):
        actors, materials, params = [], {}, []
        for i in range(count):
            body = build_body(rng)
            loop = sample_walk_loop(occupancy, rng, near=actors[0].root_path[:, :2].mean(axis=0) if actors else None)
            speed = float(rng.uniform(0.5, 1.1))
            start = float(rng.uniform(0.0, 10.0))
            verts, roots = walk_along(body, loop, times, speed, start)
            mats = skin_materials(rng, i + 1)
            materials.update(mats)
            actors.append(Actor(f"person_{i + 1}", "person", first_id + i, body.mesh, tuple(mats), verts, roots,
                                focus_height_m=float(1.3 * body.leg_length_m / 0.92)))
            params.append({"name": f"person_{i + 1}", "speed_mps": speed, "loop_centre": loop.mean(axis=0).tolist()})
        if count < 2 or all(
            np.min(np.linalg.norm(a.root_path - b.root_path, axis=1)) >= MIN_ACTOR_GAP_M
            for k, a in enumerate(actors) for b in actors[k + 1:]
        ):
            return actors, materials, params
    raise ValueError(f"could not place {count} people without them walking into each other")
