"""Small mesh generators (numpy only). Every generator returns a closed triangle mesh
with outward-facing triangles, so shading and bump mapping see consistent normals."""

from __future__ import annotations

import numpy as np

from .types import Mesh

_BOX_FACES = np.array(
    [
        [0, 2, 1], [0, 3, 2],  # bottom (z-)
        [4, 5, 6], [4, 6, 7],  # top (z+)
        [0, 1, 5], [0, 5, 4],  # y-
        [2, 3, 7], [2, 7, 6],  # y+
        [1, 2, 6], [1, 6, 5],  # x+
        [3, 0, 4], [3, 4, 7],  # x-
    ]
)


def box(min_corner, max_corner, material: int = 0) -> Mesh:
    """Axis-aligned box between two corners."""
    lo, hi = np.asarray(min_corner, float), np.asarray(max_corner, float)
    if np.any(hi <= lo):
        raise ValueError(f"box corners must satisfy min < max, got {lo} and {hi}")
    xs, ys, zs = (lo[0], hi[0]), (lo[1], hi[1]), (lo[2], hi[2])
    vertices = np.array(
        [[xs[0], ys[0], zs[0]], [xs[1], ys[0], zs[0]], [xs[1], ys[1], zs[0]], [xs[0], ys[1], zs[0]],
         [xs[0], ys[0], zs[1]], [xs[1], ys[0], zs[1]], [xs[1], ys[1], zs[1]], [xs[0], ys[1], zs[1]]]
    )
    return Mesh(vertices, _BOX_FACES.copy(), np.full(12, material))


def _ring_strip_faces(n_rings: int, n_sides: int, offset: int) -> list[list[int]]:
    faces = []
    for r in range(n_rings - 1):
        for s in range(n_sides):
            a = offset + r * n_sides + s
            b = offset + r * n_sides + (s + 1) % n_sides
            c, d = a + n_sides, b + n_sides
            faces += [[a, b, d], [a, d, c]]
    return faces


def tube(centres: np.ndarray, radii: np.ndarray, n_sides: int = 12, material: int = 0, smooth: bool = True) -> Mesh:
    """A closed tube through ring ``centres`` (R, 3) with per-ring ``radii`` (R, 2) along the two
    axes perpendicular to the tube; rings are perpendicular to the local direction."""
    centres = np.asarray(centres, float)
    radii = np.broadcast_to(np.asarray(radii, float).reshape(len(centres), -1), (len(centres), 2))
    tangents = np.gradient(centres, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    helper = np.array([1.0, 0.0, 0.0]) if abs(tangents[0, 0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    angles = np.linspace(0.0, 2.0 * np.pi, n_sides, endpoint=False)
    rings = []
    for centre, tangent, (ra, rb) in zip(centres, tangents, radii):
        u = np.cross(tangent, helper)
        u /= np.linalg.norm(u)
        v = np.cross(tangent, u)
        rings.append(centre + ra * np.cos(angles)[:, None] * u + rb * np.sin(angles)[:, None] * v)
    vertices = np.concatenate(rings + [centres[:1], centres[-1:]])
    n_rings = len(centres)
    faces = _ring_strip_faces(n_rings, n_sides, 0)
    first_cap, last_cap = n_rings * n_sides, n_rings * n_sides + 1
    last_ring = (n_rings - 1) * n_sides
    for s in range(n_sides):
        faces.append([first_cap, (s + 1) % n_sides, s])
        faces.append([last_cap, last_ring + s, last_ring + (s + 1) % n_sides])
    faces = np.array(faces)
    # Orient outwards: the first strip triangle's normal must point away from the axis.
    tri = vertices[faces[0]]
    normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    if np.dot(normal, tri[0] - centres[0]) < 0:
        faces = faces[:, ::-1]
    return Mesh(vertices, faces, np.full(len(faces), material), smooth=smooth)


def uv_sphere(centre, radii, n_rings: int = 8, n_sides: int = 12, material: int = 0) -> Mesh:
    """Ellipsoid with semi-axes ``radii`` (x, y, z), built as a tube of latitude rings."""
    theta = np.linspace(0.0, np.pi, n_rings + 2)[1:-1]
    radii = np.asarray(radii, float)
    centres = np.asarray(centre, float) + np.outer(-np.cos(theta), [0.0, 0.0, radii[2]])
    ring_radii = np.outer(np.sin(theta), radii[[1, 0]])  # a vertical tube's rings span y first, then x
    return tube(centres, ring_radii, n_sides=n_sides, material=material)


def merge(meshes: list[Mesh]) -> Mesh:
    """One mesh holding all parts (vertex and face order kept, part by part)."""
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
        np.concatenate([m.face_material for m in meshes]),
        smooth=all(m.smooth for m in meshes),
    )


def surface_points(mesh: Mesh, spacing: float) -> np.ndarray:
    """Points over every triangle of ``mesh`` on a barycentric lattice about ``spacing`` apart
    (its vertices among them), deterministic: what stands in for the surface when testing
    whether a box is free of it."""
    tri = mesh.vertices[mesh.faces]
    longest = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    steps = np.clip(np.ceil(longest / spacing).astype(int), 1, 200)
    out = [mesh.vertices]
    for n in np.unique(steps):
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        a, b = i[keep] / n, j[keep] / n
        weights = np.stack([1 - a - b, a, b], axis=1)  # (k, 3)
        out.append(np.matmul(weights, tri[steps == n]).reshape(-1, 3))  # (t, k, 3)
    return np.concatenate(out)
