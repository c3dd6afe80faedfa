"""Wavefront OBJ + MTL as plain arrays: positions, triangles, per-vertex UVs, a material
per face. Written here because trimesh's reader drops ``map_Kd`` file names unless it can
decode the images itself, and the renderer needs the names to load the textures from the
catalogue's archives (checked with trimesh 5.2.5: an OBJ whose MTL names a texture it cannot
open loads with ``SimpleMaterial(image=None)`` and no trace of the name).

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
    positions, texcoords = [], []
    corners: dict[tuple[int, int], int] = {}
    faces, face_material = [], []
    used: dict[str, int] = {}
    current = used.setdefault("", 0)
    has_uv = False

    def corner(token: str) -> int:
        nonlocal has_uv
        refs = token.split("/")
        vi = int(refs[0])
        vi = vi - 1 if vi > 0 else len(positions) + vi
        ti = -1
        if len(refs) > 1 and refs[1]:
            ti = int(refs[1])
            ti = ti - 1 if ti > 0 else len(texcoords) + ti
            has_uv = True
        return corners.setdefault((vi, ti), len(corners))

    for raw in text.splitlines():
        if raw.startswith("v "):
            positions.append([float(v) for v in raw.split()[1:4]])
        elif raw.startswith("vt "):
            texcoords.append([float(v) for v in raw.split()[1:3]])
        elif raw.startswith("usemtl"):
            name = raw.split(maxsplit=1)[1].strip() if len(raw.split()) > 1 else ""
            current = used.setdefault(name, len(used))
        elif raw.startswith("f "):
            ids = [corner(tok) for tok in raw.split()[1:]]
            for k in range(1, len(ids) - 1):
                faces.append((ids[0], ids[k], ids[k + 1]))
                face_material.append(current)
    keys = np.array(list(corners), dtype=np.int64).reshape(-1, 2)
    vertices = np.asarray(positions, float)[keys[:, 0]] if len(keys) else np.zeros((0, 3))
    uv = None
    if has_uv:
        table = np.vstack([np.asarray(texcoords, float).reshape(-1, 2), [[0.0, 0.0]]])  # row -1: corners without one
        uv = table[keys[:, 1]]
    default = ObjMaterial("", (0.8, 0.8, 0.8), 50.0, 1.0, None)
    mats = tuple(materials.get(name, default) if name else default for name in used)
    return ObjMesh(vertices, np.asarray(faces, np.int64).reshape(-1, 3), np.asarray(face_material, np.int64), uv, mats)
