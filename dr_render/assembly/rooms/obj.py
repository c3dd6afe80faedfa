"""Wavefront OBJ + MTL as plain arrays: positions, triangles, per-vertex UVs, a material
per face. Written here because trimesh's reader drops ``map_Kd`` file names unless it can
decode the images itself, and the renderer needs the names to load the textures from the
catalogue's archives (trimesh 5.2.5: an OBJ whose MTL names a texture it cannot open loads
with ``SimpleMaterial(image=None)`` and no trace of the name; tests/test_catalog.py shows it).

Vertices are split wherever one position carries several texture coordinates, so UVs are
per vertex. Polygons are fanned into triangles; negative (relative) indices are resolved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ObjMaterial:
    name: str
    diffuse: tuple[float, float, float]  # Kd
    shininess: float  # Ns
    opacity: float  # d
    texture: str | None  # map_Kd, relative to the MTL file


@dataclass(frozen=True, eq=False)
class ObjMesh:
    vertices: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3)
    face_material: np.ndarray  # (F,) index into materials
    uv: np.ndarray | None  # (V, 2), None when the file has no texture coordinates
    materials: tuple[ObjMaterial, ...]


def parse_mtl(text: str) -> dict[str, ObjMaterial]:
    out, current = {}, None
    fields: dict = {}

    def close():
        if current is not None:
            out[current] = ObjMaterial(current, fields.get("kd", (0.8, 0.8, 0.8)), fields.get("ns", 50.0),
                                       fields.get("d", 1.0), fields.get("map_kd"))

    for raw in text.splitlines():
        parts = raw.strip().split(maxsplit=1)
        if len(parts) < 2:
            continue
        key, value = parts[0].lower(), parts[1].strip()
        if key == "newmtl":
            close()
            current, fields = value, {}
        elif key == "kd":
            fields["kd"] = tuple(float(np.clip(float(v), 0.0, 1.0)) for v in value.split()[:3])
        elif key in ("ns", "d"):
            fields[key] = float(value.split()[0])
        elif key == "map_kd":
            fields["map_kd"] = value.split()[-1]  # options such as -s u v come first
    close()
    return out


def parse_obj(text: str, materials: dict[str, ObjMaterial]) -> ObjMesh:
    """Vertices in the order their (position, texture coordinate) pairs first appear, triangles
    in file order; one pass over the lines, the indices resolved and deduplicated as arrays
    (the catalogue's models run to a million corners)."""
    positions, texcoords, tokens = [], [], []
    counts, face_mats, seen_v, seen_t = [], [], [], []  # per face line
    used: dict[str, int] = {}
    current = used.setdefault("", 0)
    for raw in text.splitlines():
        if raw.startswith("v "):
            positions.append(raw.split()[1:4])
        elif raw.startswith("vt "):
            texcoords.append(raw.split()[1:3])
        elif raw.startswith("usemtl"):
            name = raw.split(maxsplit=1)[1].strip() if len(raw.split()) > 1 else ""
            current = used.setdefault(name, len(used))
        elif raw.startswith("f "):
            corners = raw.split()[1:]
            tokens.extend(corners)
            counts.append(len(corners))
            face_mats.append(current)
            seen_v.append(len(positions))
            seen_t.append(len(texcoords))
    refs = [t.split("/") for t in tokens]
    vi = np.array([r[0] for r in refs], np.int64)
    ti = np.array([r[1] if len(r) > 1 and r[1] else 0 for r in refs], np.int64)  # 0: none (indices start at 1)
    counts_a = np.asarray(counts, np.int64)
    vi = np.where(vi > 0, vi - 1, np.repeat(np.asarray(seen_v, np.int64), counts_a) + vi)  # negative: relative
    has_uv = bool((ti != 0).any())
    ti = np.where(ti > 0, ti - 1, np.where(ti < 0, np.repeat(np.asarray(seen_t, np.int64), counts_a) + ti, -1))
    # A vertex per distinct (position, texture coordinate) pair, numbered in order of first use.
    _, first, inverse = np.unique(vi * (len(texcoords) + 1) + ti + 1, return_index=True, return_inverse=True)
    order = np.argsort(first)
    number = np.empty(len(order), np.int64)
    number[order] = np.arange(len(order))
    corner_id, keys = number[inverse.ravel()], first[order]
    # Polygons fanned into triangles (0, k, k + 1).
    n_tri = np.clip(counts_a - 2, 0, None)
    face = np.repeat(np.arange(len(counts_a)), n_tri)
    start = (np.cumsum(counts_a) - counts_a)[face]
    k = np.arange(len(face)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    faces = corner_id[np.column_stack([start, start + k, start + k + 1])] if len(face) else np.zeros((0, 3), np.int64)
    vertices = np.asarray(positions, float).reshape(-1, 3)[vi[keys]] if len(keys) else np.zeros((0, 3))
    uv = None
    if has_uv:
        table = np.vstack([np.asarray(texcoords, float).reshape(-1, 2), [[0.0, 0.0]]])  # row -1: corners without one
        uv = table[ti[keys]]
    default = ObjMaterial("", (0.8, 0.8, 0.8), 50.0, 1.0, None)
    mats = tuple(materials.get(name, default) if name else default for name in used)
    return ObjMesh(vertices, faces.reshape(-1, 3), np.asarray(face_mats, np.int64)[face], uv, mats)
