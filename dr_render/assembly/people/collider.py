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
keeps it out. A plane through a skin point cuts into the skin where it folds (the armpit's crease
as the arm hangs, the toes' bend), so last, every point near the skin is measured against its
triangles (the nearest of those round its nearest skin points; swinging cloth as far as a swing
goes) and moved to a millimetre outside it (straight away from the nearest point, or through it
from inside: inside or not is told by the angle-weighted pseudonormal of the face, edge or corner
it lies on, exact for a closed surface, in a crease too). Plain numpy and
KD-trees in a fixed order: the same pose gives the same vertices, bit for bit.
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
# Last, fitted cloth this near the skin is measured against its triangles (the vertex planes cut into the
# skin where it folds: the armpit's crease, the toes' bend) and kept this far outside it.
EXACT_REACH_M = 0.02
EXACT_MARGIN_M = 0.001
EXACT_NEAREST = 6  # skin points whose triangles are searched for the nearest
EXACT_PASSES = 4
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
    reach, exact_reach, hands = MAX_DEPTH_M, EXACT_REACH_M, False
    # Swung from outside the skin, as far as a swing goes: measured against the triangles that far too
    # (a hem swung deep into the body is centimetres off to the side of every skin point's patch).
    if only is not None:
        chosen, floor, average, hands = chosen[only], floor[only], None, True
        reach = exact_reach = MAX_SWING_M
    faces = collider.skin_faces(hands)
    around, neighbours = _triangles_around(faces, len(collider.rest)), edge_neighbours(faces)
    for t in range(len(verts)):
        planes = _planes(posed_skin[t], collider.faces, collider.part, hands)
        points = out[t, chosen]
        gap, normal = _deepest(points, planes, reach)
        if (gap < floor - SLACK_M).any():
            _push_to_floors(points, gap, normal, floor, average, planes, reach)
        out[t, chosen] = _off_triangles(points, posed_skin[t], faces, around, neighbours, exact_reach)
    return out


def _push_to_floors(points: np.ndarray, gap: np.ndarray, normal: np.ndarray, floor: np.ndarray,
                    average: sparse.csr_matrix | None, planes: list, reach: float) -> None:
    """Move ``points`` (in place) out to their floors off the skin's ``planes``: the pushes their
    ``gap`` and ``normal`` call for, spread over the garment where ``average`` is given, then the
    points still short pushed again, each on its own."""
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


def _triangles_around(faces: np.ndarray, count: int) -> np.ndarray:
    """(count, K) the triangles each of ``count`` skin points is a corner of, -1 padded."""
    corner = faces.ravel()
    order = np.argsort(corner, kind="stable")
    per_point = np.bincount(corner, minlength=count)
    start = np.concatenate([[0], np.cumsum(per_point)[:-1]])
    rank = np.arange(len(corner)) - np.repeat(start, per_point)
    around = np.full((count, max(int(per_point.max()), 1)), -1)
    around[corner[order], rank] = order // 3
    return around


def _off_triangles(points: np.ndarray, skin: np.ndarray, faces: np.ndarray, around: np.ndarray,
                   neighbours: np.ndarray, reach_m: float) -> np.ndarray:
    """``points`` within ``reach_m`` of the skin each kept ``EXACT_MARGIN_M`` off it, outside it (its
    nearest point among the triangles round its nearest skin points; ``neighbours``: the faces'
    ``edge_neighbours``), moved straight away from that nearest point where it is too near, and
    through it where it is inside."""
    points = points.copy()
    tree, normals = cKDTree(skin), Pseudonormals.of(skin, faces, neighbours)
    todo = np.arange(len(points))
    for _ in range(EXACT_PASSES):
        if not len(todo):
            break
        distance, nearest = tree.query(points[todo], k=EXACT_NEAREST, distance_upper_bound=reach_m)
        near = np.isfinite(distance[:, 0])
        if not near.any():
            break
        todo, nearest = todo[near], nearest[near]
        candidates = around[np.minimum(nearest, len(skin) - 1)].reshape(len(todo), -1)
        candidates[np.repeat(nearest >= len(skin), around.shape[1], axis=1)] = -1  # fewer than k in reach
        out, outward = _signed_off(points[todo], skin, faces, normals, candidates)
        short = out < EXACT_MARGIN_M - SLACK_M
        if not short.any():
            break
        todo = todo[short]
        points[todo] += (EXACT_MARGIN_M - out[short])[:, None] * outward[short]
    return points


def _signed_off(points: np.ndarray, skin: np.ndarray, faces: np.ndarray, normals: Pseudonormals,
                candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per point, its signed distance to the nearest of its ``candidates`` triangles (m; negative
    inside, infinite with none; ``signed_distance`` with the skin's ``Pseudonormals``) and the way
    out from there. Neighbouring skin points share triangles: each (point, triangle) pair is
    measured once."""
    pairs = np.repeat(np.arange(len(points)), candidates.shape[1]) * len(faces) + candidates.ravel()
    pairs = np.unique(pairs[candidates.ravel() >= 0])  # by point, then triangle
    row, tri = pairs // len(faces), pairs % len(faces)
    a, b, c = (skin[faces[tri, k]] for k in range(3))
    closest = closest_on_triangles(points[row], a, b, c)
    distance = np.linalg.norm(points[row] - closest, axis=1)
    order = np.lexsort((distance, row))  # each point's nearest first
    first = order[np.r_[True, row[order][1:] != row[order][:-1]]]
    off, outward = np.full(len(points), np.inf), np.zeros((len(points), 3))  # no triangle round it: a hand's
    weights = _barycentric(closest[first], a[first], b[first], c[first])
    off[row[first]], outward[row[first]] = signed_distance(points[row[first]], closest[first], tri[first], weights,
                                                           faces, normals)
    return off, outward


def edge_neighbours(faces: np.ndarray) -> np.ndarray:
    """(F, 3) the triangle across each triangle's edge k (from its corner k to corner k + 1), -1
    where the edge is on a rim (the skin cut at the wrists)."""
    edges = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    key = edges[:, 0] * (int(faces.max()) + 1) + edges[:, 1]
    order = np.argsort(key, kind="stable")
    shared = np.flatnonzero(key[order][1:] == key[order][:-1])
    out = np.full(len(key), -1)
    out[order[shared]], out[order[shared + 1]] = order[shared + 1] // 3, order[shared] // 3
    return out.reshape(-1, 3)


@dataclass(frozen=True)
class Pseudonormals:
    """A surface's angle-weighted pseudonormals (Baerentzen and Aanaes, IEEE TVCG 2005): each face's
    own normal, each edge's (its two faces' normals summed) and each vertex's (its faces' normals
    weighted by their angles there). Which of them the nearest point lies on, face, edge or corner,
    signs a point's distance to a closed surface exactly, in a crease too, where a blend of vertex
    normals can point the wrong way."""

    face: np.ndarray  # (F, 3) unit
    vertex: np.ndarray  # (S, 3) unit
    neighbours: np.ndarray  # (F, 3) edge_neighbours

    @classmethod
    def of(cls, skin: np.ndarray, faces: np.ndarray, neighbours: np.ndarray) -> Pseudonormals:
        corner = [skin[faces[:, k]] for k in range(3)]
        face = np.cross(corner[1] - corner[0], corner[2] - corner[0])
        twice_area = np.linalg.norm(face, axis=1)  # |u x v| at every corner of a triangle
        face /= np.maximum(twice_area, 1e-30)[:, None]
        angles = np.stack([np.arctan2(twice_area, np.einsum("ij,ij->i", corner[(k + 1) % 3] - corner[k],
                                                            corner[(k + 2) % 3] - corner[k])) for k in range(3)], 1)
        weighted = (angles[:, :, None] * face[:, None]).reshape(-1, 3)
        vertex = np.stack([np.bincount(faces.ravel(), weighted[:, c], minlength=len(skin)) for c in range(3)], axis=1)
        vertex /= np.maximum(np.linalg.norm(vertex, axis=1, keepdims=True), 1e-30)
        return cls(face, vertex, neighbours)

    def edge(self, triangle: np.ndarray, k: np.ndarray) -> np.ndarray:
        """(N, 3) the normals of edges ``k`` of triangles ``triangle`` (a rim's: its one face's)."""
        across = self.neighbours[triangle, k]
        summed = self.face[triangle] + self.face[np.where(across >= 0, across, triangle)]
        return summed / np.maximum(np.linalg.norm(summed, axis=1, keepdims=True), 1e-30)


def signed_distance(points: np.ndarray, closest: np.ndarray, triangle: np.ndarray, weights: np.ndarray,
                    faces: np.ndarray, normals: Pseudonormals) -> tuple[np.ndarray, np.ndarray]:
    """How far ``points`` lie outside a surface (m; negative inside) whose nearest points to them
    are ``closest``, at barycentric ``weights`` of its triangles ``triangle`` (of ``faces``), and
    the way out from there (away from the nearest point outside, through it inside): signed by
    the pseudonormal of the face, edge or corner the nearest point lies on."""
    edge = np.abs(weights) < 1e-6
    sign_normal = normals.face[triangle]
    on_edge, at_corner = edge.sum(axis=1) == 1, edge.sum(axis=1) == 2
    # Weight zero at corner j: the edge opposite it, from corner j + 1 to j + 2, is edge (j + 1) % 3.
    sign_normal[on_edge] = normals.edge(triangle[on_edge], (np.argmax(edge[on_edge], axis=1) + 1) % 3)
    sign_normal[at_corner] = normals.vertex[faces[triangle[at_corner], np.argmin(edge[at_corner], axis=1)]]
    gap = points - closest
    distance = np.linalg.norm(gap, axis=1)
    sign = np.where(np.einsum("ij,ij->i", gap, sign_normal) < 0, -1.0, 1.0)
    away = sign[:, None] * gap / np.maximum(distance, 1e-12)[:, None]
    return sign * distance, np.where((distance > 1e-12)[:, None], away, sign_normal)


def _barycentric(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(N, 3) weights of the corners ``a``, ``b``, ``c`` at points ``p`` of their triangles."""
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((v0, v0), (v0, v1), (v1, v1)))
    d20, d21 = np.einsum("ij,ij->i", v2, v0), np.einsum("ij,ij->i", v2, v1)
    denom = np.maximum(d00 * d11 - d01 * d01, 1e-30)
    v, w = (d11 * d20 - d01 * d21) / denom, (d00 * d21 - d01 * d20) / denom
    return np.column_stack([1.0 - v - w, v, w])


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(..., 3) the point of each triangle ``a``, ``b``, ``c`` nearest ``p`` (all (..., 3)), by the
    Voronoi regions of its corners, edges and face (Ericson, Real-Time Collision Detection 5.1.5)."""
    def dot(x, y):
        return np.einsum("...i,...i->...", x, y)

    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    d1, d2, d3, d4, d5, d6 = dot(ab, ap), dot(ac, ap), dot(ab, bp), dot(ac, bp), dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        on_ab, on_ac = d1 / (d1 - d3), d2 / (d2 - d6)
        on_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        total = va + vb + vc
        v, w = vb / total, vc / total
    regions = [(d1 <= 0) & (d2 <= 0), (d3 >= 0) & (d4 <= d3), (vc <= 0) & (d1 >= 0) & (d3 <= 0),
               (d6 >= 0) & (d5 <= d6), (vb <= 0) & (d2 >= 0) & (d6 <= 0), (va <= 0) & (d4 >= d3) & (d5 >= d6)]
    choices = [a, b, a + on_ab[..., None] * ab, c, a + on_ac[..., None] * ac, b + on_bc[..., None] * (c - b)]
    face = a + v[..., None] * ab + w[..., None] * ac
    return np.select([r[..., None] for r in regions], choices, face)


def depth_inside(points: np.ndarray, skin: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """How far each point lies behind the skin ``skin``/``faces`` (m; negative outside): the distance
    to the nearest point on its triangles (trimesh's query), signed by the skin's pseudonormal
    there (``signed_distance``): the exact measure that the bench and the
    tests check ``keep_outside`` against. NaN where that nearest point is on the rim of an
    open surface (the skin without its hands, cut at the wrists): behind a rim is not inside."""
    import trimesh

    mesh = trimesh.Trimesh(skin, faces, process=False)
    closest, _, triangle = trimesh.proximity.closest_point(mesh, points)
    weights = trimesh.triangles.points_to_barycentric(mesh.triangles[triangle], closest)
    normals = Pseudonormals.of(skin, faces, edge_neighbours(faces))
    depth = -signed_distance(points, closest, triangle, weights, faces, normals)[0]
    rim = mesh.edges_sorted[trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)]
    if not len(rim):
        return depth
    rim_corner = np.zeros(len(skin), bool)
    rim_corner[rim.ravel()] = True
    # On an edge or a corner of its triangle (a weight of none), every corner it lies between on the rim.
    edge = np.abs(weights) < 1e-6
    on_rim = edge.any(axis=1) & (rim_corner[faces[triangle]] | edge).all(axis=1)
    return np.where(on_rim, np.nan, depth)
