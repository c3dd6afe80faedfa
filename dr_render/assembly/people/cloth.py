"""Secondary motion of loose cloth: skirts, dresses, open jackets and long tops' hems.

Each loose vertex is a damped point pulled towards where its skinned garment puts it, with a
stiffness that falls with its ``freedom`` (a hem swings, a waistband does not), stepped a few
times a frame (position-based: after each step the constraints move it, and its velocity is
what it moved). Constraints: it strays no more than ``MAX_SWING_M`` times its freedom from the
skinned garment, never inside that garment's surface (which has its ease over the skin, so it
never passes into the body or a seat the body rests on), and never inside the capsules round the
legs (a stride kicks the skirt forward instead of passing through it), and not into furniture
that rises above it (where a swing would take it nearer such a piece than its skinned place, it
stays there; where it is inside a piece all the same, the piece pushes it back towards the hips).
Only what rises above the cloth counts: a sitter's hair over the sofa's back, a sleeve over the
counter reached onto, a skirt over the seat swing as over free floor.

Why this solver (docs/PEOPLE.md): a mass-spring net or Blender's cloth simulate folds the
garments do not need at this size, cost seconds a frame and need a collider mesh; warp-lang
gives the same bits only per thread count. This is plain numpy in a fixed order, so the same
seed gives the same vertices bit for bit, at about a millisecond a step.
"""

from __future__ import annotations

import numpy as np

from .human_body import summed_normals

SUBSTEPS = 4
STIFFNESS = 55.0  # 1/s^2 at freedom 1: a swing of about 0.85 s
DAMPING_RATIO = 0.22
MAX_SWING_M = 0.14
LEG_CAPSULES = (("LeftUpLeg", "LeftLeg"), ("LeftLeg", "LeftFoot"), ("RightUpLeg", "RightLeg"),
                ("RightLeg", "RightFoot"))
CAPSULE_MARGIN_M = 0.006
FURNITURE_MARGIN_M = 0.1  # cloth this near furniture swings no nearer to it than its skinned place
FURNITURE_PUSH_M = 0.2  # the furthest a piece pushes cloth back


def capsule_ends(joints: np.ndarray, skeleton) -> np.ndarray:
    """(..., C, 2, 3) the capsules' axis ends from joint positions (..., B, 3): a thigh's starts a
    quarter down the bone, clear of the hip, where a top's hem hangs over the joint."""
    ends = np.array([[skeleton.index(a), skeleton.index(b)] for a, b in LEG_CAPSULES])
    out = joints[..., ends, :].copy()
    thigh = np.array([a.endswith("UpLeg") for a, _ in LEG_CAPSULES])
    out[..., thigh, 0, :] += 0.25 * (out[..., thigh, 1, :] - out[..., thigh, 0, :])
    return out


def capsule_radii(body) -> np.ndarray:
    """Per capsule, the 80th percentile distance of the skin it carries from its bone's axis."""
    sk, verts = body.skeleton, body.mesh.vertices
    skin = body.garment < 0 if body.garment is not None else np.ones(len(verts), bool)
    out = []
    for (a, _), (head, tail) in zip(LEG_CAPSULES, capsule_ends(sk.heads, sk)):
        mine = skin & (body.weights[:, sk.index(a)] > 0.5)
        pts = verts[mine] if mine.sum() > 10 else verts[body.weights[:, sk.index(a)] > 0.5]
        out.append(np.percentile(_segment_distance(pts, head, tail)[0], 80))
    return np.array(out)


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances of ``points`` (N, 3) to the segments ``a`` -> ``b`` (each (3,) or (N, 3)), and the
    closest points."""
    ab = b - a
    t = np.clip(np.einsum("...i,...i->...", points - a, ab) / np.maximum(np.einsum("...i,...i->...", ab, ab),
                                                                          1e-12), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(points - closest, axis=-1), closest


def simulate(body, skinned: np.ndarray, joints: np.ndarray, fps: float, clearance=None) -> np.ndarray:
    """(T, V, 3) ``skinned`` with the loose vertices (``body.freedom`` > 0) swinging about it;
    ``joints`` (T, B, 3): the posed heads of the bones, as lifted as the skinned frames;
    ``clearance`` (points (..., 3) -> metres to the nearest furniture rising above them, or wall;
    ``OccupancyGrid.clearance_above``): cloth does not swing into a piece of furniture the person
    walks by, reaches onto or sits on."""
    loose = np.flatnonzero(body.freedom > 0)
    faces = body.mesh.faces[np.isin(body.mesh.faces, loose).any(axis=1)]
    local = np.full(len(body.freedom), -1)
    keep = np.unique(faces)
    local[keep] = np.arange(len(keep))
    faces, loose_local = local[faces], local[loose]
    freedom = body.freedom[loose]
    stiffness = STIFFNESS / np.maximum(freedom, 0.05) ** 2
    damping = 2.0 * DAMPING_RATIO * np.sqrt(stiffness)
    capsules = capsule_ends(joints, body.skeleton)
    hips = joints[:, body.skeleton.index("Hips"), :2]
    radii = capsule_radii(body) + CAPSULE_MARGIN_M
    dt = 1.0 / (fps * SUBSTEPS)
    out = skinned.copy()
    first_normals = summed_normals(skinned[0][keep], faces)[loose_local]
    x = _constrained(skinned[0, loose].copy(), skinned[0, loose], first_normals, freedom, capsules[0], radii,
                     clearance, hips[0])
    v = np.zeros_like(x)
    out[0, loose] = x
    for t in range(1, len(skinned)):
        start, end = skinned[t - 1, loose], skinned[t, loose]
        normals = summed_normals(skinned[t][keep], faces)[loose_local]
        target_v = (end - start) * fps
        for s in range(1, SUBSTEPS + 1):
            w = s / SUBSTEPS
            target = (1 - w) * start + w * end
            previous = x
            v = v + dt * (stiffness[:, None] * (target - x) - damping[:, None] * (v - target_v))
            x = x + dt * v
            x = _constrained(x, target, normals, freedom, (1 - w) * capsules[t - 1] + w * capsules[t], radii,
                             clearance, (1 - w) * hips[t - 1] + w * hips[t])
            v = (x - previous) / dt
        out[t, loose] = x
    return out


def _constrained(x, target, normals, freedom, capsule_ends, radii, clearance=None, centre_xy=None) -> np.ndarray:
    """``x`` moved to meet the constraints (module docstring)."""
    offset = x - target
    outward = np.einsum("ij,ij->i", offset, normals)
    offset -= normals * np.minimum(outward, 0.0)[:, None]  # not inside the skinned garment
    length = np.linalg.norm(offset, axis=1)
    cap = MAX_SWING_M * freedom
    offset *= (np.minimum(length, cap) / np.maximum(length, 1e-12))[:, None]
    x = target + offset
    for (a, b), r in zip(capsule_ends, radii):
        dist, closest = _segment_distance(x, a, b)
        inside = dist < r
        if inside.any():
            away = (x[inside] - closest[inside]) / np.maximum(dist[inside], 1e-9)[:, None]
            x[inside] = closest[inside] + away * r
    if clearance is not None:  # near furniture, no nearer to it than the skinned garment is
        room = clearance(x)
        held = room < np.minimum(clearance(target), FURNITURE_MARGIN_M)
        x[held] = target[held]
        x = _out_of_furniture(x, clearance, centre_xy)
    return x


def _out_of_furniture(x: np.ndarray, clearance, centre_xy: np.ndarray) -> np.ndarray:
    """Cloth inside a piece (a skirt's flare against a cabinet's front) pushed back level towards
    the wearer's hips, to the first place free at its height within ``FURNITURE_PUSH_M``."""
    blocked = np.flatnonzero(clearance(x) <= 0.0)
    if not len(blocked):
        return x
    back = centre_xy - x[blocked, :2]
    back /= np.maximum(np.linalg.norm(back, axis=1, keepdims=True), 1e-9)
    steps = np.linspace(0.01, FURNITURE_PUSH_M, 15)
    tried = np.repeat(x[blocked, None, :], len(steps), axis=1)
    tried[:, :, :2] += steps[None, :, None] * back[:, None, :]
    free = clearance(tried) > 0.0
    first = np.where(free.any(axis=1), free.argmax(axis=1), len(steps) - 1)
    x[blocked] = tried[np.arange(len(blocked)), first]
    return x
