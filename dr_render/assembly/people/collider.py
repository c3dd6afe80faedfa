"""The undressed body as its clothes' collider, in every posed frame.

Linear blend skinning moves a garment with weights smoothed over the garment, the skin with its
own, so where a joint bends the body swings through its cloth: the upper arm into a top's side
under the armpit, the back of the shoulder into a jacket, the inner thighs into the crotch of
jeans as the legs part. After the skinning and the folds (before the loose cloth swings about
the result), every garment point inside the posed skin, or nearer it than its floor, is pushed
out along the normal of the nearest skin point (of the trunk, or of the left or right limbs:
where an arm sinks into the torso, a point's nearest skin may be the torso's while it is inside
the arm). The pushes are spread over the garment's neighbouring points first (a thigh pushes out
a bulge of the hem, not a flap), then each point is held to its floor. A point's floor is a share
of how far it stood off the skin at rest, so a jacket pressed against a shirt stays outside the
shirt. Swinging cloth is kept out again after its step, each point on its own, looked for as deep
as a swing reaches (an open jacket's front edge swung up into the belly), the hands among what
keeps it out. Plain numpy and KD-trees in a fixed order: the same pose gives the same vertices,
bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from .cloth import MAX_SWING_M
from .garments import neighbour_average
from .human_body import summed_normals

FLOOR_SHARE = 0.5  # of a garment point's rest gap off the skin that it keeps where the body presses it
FLOOR_MIN_M, FLOOR_MAX_M = 0.003, 0.015  # a plane through skin points cuts a little into the skin between them
PASSES = 24  # a point pushed out of one skin point's plane may still be behind its new nearest's
# Deeper than this behind its nearest skin point's plane, a point is not inside that part of the body
# but beside another (a plane's reach is local): the skinning's overlaps are at most a few centimetres.
MAX_DEPTH_M = 0.08
# Inside a part, the nearest skin point lies about along its normal, within the spacing of the skin's
# points to one side; a point behind a skin point's plane but further to its side is beside that part
# (behind the far side of an arm), not in it.
PATCH_M = 0.02
SPREAD_STEPS = 6  # how far a push spreads over the garment (about one vertex ring a step)
SLACK_M = 1e-4  # a point pushed to its floor may measure a rounding short of it: it is there
# The hands keep only the swinging cloth out (a hem swings round a hand): fitted garments meet them
# where the skinning cannot tell a hand on a thigh from a hand in a pocket.
HANDS_PART = 3


@dataclass(frozen=True)
class Collider:
    rest: np.ndarray  # (S, 3) the whole skin, covered or not, in the dressed body's rest frame
    weights: np.ndarray  # (S, B)
    faces: np.ndarray  # (F, 3) its triangles
    part: np.ndarray  # (S,) body_parts: each point's trunk or side, or HANDS_PART
    garment_vertices: np.ndarray  # (G,) indices into the dressed mesh of the points it keeps out
    floor_m: np.ndarray  # (G,) the least gap each keeps off the posed skin
    average: sparse.csr_matrix  # (G, G) neighbour averaging over the garments' surfaces

    def skin_faces(self, hands: bool) -> np.ndarray:
        """Its triangles, with or without the hands'."""
        return self.faces if hands else self.faces[(self.part[self.faces] != HANDS_PART).all(axis=1)]


def body_parts(bone_names: list[str], weights: np.ndarray) -> np.ndarray:
    """(S,) 0 for the trunk (and head), 1 for the left limbs, 2 for the right ones, by each skin
    point's heaviest bone: where the skinning swings a limb into the trunk or one thigh into the
    other, the point is inside one part though its nearest skin point is on another."""
    side = [1 if n.startswith("Left") else 2 if n.startswith("Right") else 0 for n in bone_names]
    side = [0 if n.endswith("Shoulder") else k for n, k in zip(bone_names, side)]
    return np.asarray(side)[weights.argmax(axis=1)]


def collider_for(rest: np.ndarray, weights: np.ndarray, faces: np.ndarray, part: np.ndarray, vertices: np.ndarray,
                 mesh_faces: np.ndarray, garment_vertices: np.ndarray) -> Collider:
    """A collider of the skin ``rest`` (with its skinning ``weights``, ``faces`` and ``body_parts``)
    for the ``garment_vertices`` of the dressed mesh (``vertices``, ``mesh_faces``), their floors
    measured at rest."""
    gap, _ = _deepest(vertices[garment_vertices], _planes(rest, faces, part, hands=False))
    floor = np.clip(FLOOR_SHARE * gap, FLOOR_MIN_M, FLOOR_MAX_M)
    local = np.full(len(vertices), -1)
    local[garment_vertices] = np.arange(len(garment_vertices))
    garment_faces = local[mesh_faces[(local[mesh_faces] >= 0).all(axis=1)]]
    return Collider(rest, weights, faces, part, garment_vertices, floor,
                    neighbour_average(len(garment_vertices), garment_faces))


def _planes(skin: np.ndarray, faces: np.ndarray, part: np.ndarray, hands: bool):
    """Per body part (the ``hands`` among them or not): its skin points, their normals and a KD-tree
    over them."""
    normals = summed_normals(skin, faces)
    parts = [k for k in np.unique(part) if hands or k != HANDS_PART]
    return [(skin[part == k], normals[part == k], cKDTree(skin[part == k])) for k in parts]


def _deepest(points: np.ndarray, planes: list, reach_m: float = MAX_DEPTH_M) -> tuple[np.ndarray, np.ndarray]:
    """Per point, its gap off the skin (m, along the normal of the nearest skin point of each body
    part's ``_planes``, the least of them, leaving out what is not inside that part or deeper than
    ``reach_m``) and that normal."""
    best_gap, best_normal = np.full(len(points), np.inf), np.zeros((len(points), 3))
    for skin, normals, tree in planes:
        distance, nearest = tree.query(points, distance_upper_bound=reach_m)  # further: outside or beside it
        near = np.flatnonzero(distance < reach_m)
        points_near, distance, nearest = points[near], distance[near], nearest[near]
        gap = np.einsum("ij,ij->i", points_near - skin[nearest], normals[nearest])
        beside = np.sqrt(np.maximum(distance ** 2 - gap ** 2, 0.0))
        inside = (gap > -reach_m) & (beside < PATCH_M)  # behind the skin point, not off to one side of it
        better = (gap < best_gap[near]) & ((gap >= 0) | inside)
        best_gap[near[better]], best_normal[near[better]] = gap[better], normals[nearest[better]]
    return best_gap, best_normal


def keep_outside(collider: Collider, verts: np.ndarray, posed_skin: np.ndarray,
                 only: np.ndarray | None = None) -> np.ndarray:
    """(T, V, 3) ``verts`` with the collider's garment points pushed out of ``posed_skin`` (T, S, 3)
    to their floors; ``only`` (a mask over them): just those, each on its own (the swinging cloth,
    after its step, which keeps it outside the fitted garment but not off a wrist it swings into)."""
    out = verts.copy()
    chosen, floor, average = collider.garment_vertices, collider.floor_m, collider.average
    reach, hands = MAX_DEPTH_M, False
    if only is not None:  # swung from outside the skin, as far as a swing goes
        chosen, floor, average, reach, hands = chosen[only], floor[only], None, MAX_SWING_M, True
    for t in range(len(verts)):
        planes = _planes(posed_skin[t], collider.faces, collider.part, hands)
        points = out[t, chosen]
        gap, normal = _deepest(points, planes, reach)
        short = gap < floor - SLACK_M
        if not short.any():
            continue
        push = (floor - np.minimum(gap, floor))[:, None] * normal
        for _ in range(SPREAD_STEPS if average is not None else 0):
            push = 0.5 * push + 0.5 * (average @ push)
        points += push
        todo = np.flatnonzero(push.any(axis=1))  # the points that did not move were not short
        for _ in range(PASSES):
            gap, normal = _deepest(points[todo], planes, reach)
            short = gap < floor[todo] - SLACK_M
            if not short.any():
                break
            todo, gap, normal = todo[short], gap[short], normal[short]
            points[todo] += (floor[todo] - gap)[:, None] * normal
        out[t, chosen] = points
    return out


def depth_inside(points: np.ndarray, skin: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """How far each point lies behind the skin ``skin``/``faces`` (m; negative outside), signed by
    the normal of the nearest point on its triangles (trimesh): the exact measure that the bench
    and the tests check ``keep_outside``'s vertex planes against."""
    import trimesh

    mesh = trimesh.Trimesh(skin, faces, process=False)
    closest, _, triangle = trimesh.proximity.closest_point(mesh, points)
    return -np.einsum("ij,ij->i", points - closest, mesh.face_normals[triangle])
