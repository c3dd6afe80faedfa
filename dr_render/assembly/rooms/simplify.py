"""Face budgets for catalogue models: a 10 cm clock of 19,500 triangles costs sync time on
every render call (Cycles' sync grows with the room's triangles) and BVH time, and shows
nothing a few thousand would not. Quadric decimation (fast-simplification) per material, with the
borders of each material's patch kept where they are, so that patches still meet without
cracks and the shared vertices can be welded again."""

from __future__ import annotations

import fast_simplification
import numpy as np
from scipy.spatial import cKDTree

# Triangles allowed per square metre of the model's bounding-box surface, and at least this
# many: a cup (0.06 m2) may keep 3,000, a radio (0.26 m2) 5,100, a sofa (7 m2) all of its own.
FACES_PER_SQUARE_METRE = 20_000
MIN_FACES = 3_000
# Patches of a material smaller than this are left as they are.
MIN_PATCH_FACES = 64
# fast-simplification's default of 7 moved a clock's hands by 7% of its size; 2 keeps every
# model tried within 2.3% (1% at the 99th percentile) for 10-20% more triangles.
AGGRESSION = 2.0


def face_budget(size_m: tuple[float, float, float]) -> int:
    """Triangles a model of this bounding box (width, depth, height) may keep."""
    w, d, h = size_m
    return max(MIN_FACES, int(FACES_PER_SQUARE_METRE * 2.0 * (w * d + w * h + d * h)))


def simplify_mesh(vertices: np.ndarray, faces: np.ndarray, face_material: np.ndarray, uv: np.ndarray | None,
                  max_faces: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """``(vertices, faces, face_material, uv)`` with about ``max_faces`` triangles (unchanged
    when already within it). Each material's patch is decimated to its share of the budget;
    new vertices take the texture coordinate of the nearest original vertex of their patch."""
    if len(faces) <= max_faces:
        return vertices, faces, face_material, uv
    reduction = 1.0 - max_faces / len(faces)
    out_v, out_f, out_m, out_uv = [], [], [], []
    offset = 0
    for material in np.unique(face_material):
        patch = faces[face_material == material]
        used, local = np.unique(patch, return_inverse=True)
        points, tris = vertices[used], local.reshape(-1, 3)
        if len(tris) >= MIN_PATCH_FACES:
            new_points, new_tris = fast_simplification.simplify(points, tris, target_reduction=reduction,
                                                                preserve_border=True, agg=AGGRESSION)
            if len(new_tris):
                nearest = cKDTree(points).query(new_points)[1]
                points, tris, used = new_points, new_tris, used[nearest]
        out_v.append(points)
        out_f.append(tris + offset)
        out_m.append(np.full(len(tris), material, np.int64))
        if uv is not None:
            out_uv.append(uv[used])
        offset += len(points)
    return _weld(np.concatenate(out_v), np.concatenate(out_f), np.concatenate(out_m),
                 np.concatenate(out_uv) if uv is not None else None)


def _weld(vertices: np.ndarray, faces: np.ndarray, face_material: np.ndarray, uv: np.ndarray | None):
    """Merge vertices of equal position (and texture coordinate): the patches' kept borders."""
    key = vertices if uv is None else np.column_stack([vertices, uv])
    unique, index = np.unique(key, axis=0, return_inverse=True)
    faces = index.reshape(-1)[faces]
    corners_differ = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces, face_material = faces[corners_differ], face_material[corners_differ]
    return (unique[:, :3], faces, face_material, unique[:, 3:] if uv is not None else None)
