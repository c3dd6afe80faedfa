"""Bring your own Replica: a scene from the user's copy of a Replica scan, with our actors,
camera paths and outputs (never redistributed, never a default).

Read: ``mesh.ply`` (binary little-endian quads, Z up, metres, 8-bit sRGB vertex colours);
when present ``habitat/mesh_semantic.ply`` (per-face ``object_id``; matched to the faces of
``mesh.ply`` by their centroids) and ``habitat/info_semantic.json`` (class of each object).
The scan is moved so its floor is z = 0 and its footprint starts at the origin; every object
becomes an instance (named <class>_<object id>; ids counted from 1, 0 stays "no surface"); the colours, which carry the
captured lighting, are shown as emission, so the room lights the actors as it was lit.
The free floor is where the scan has floor and nothing between 0.1 and 1.9 m above it.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from ...errors import DrRenderError
from ...io.reading import reading
from ...srgb import srgb_to_linear
from ..types import AssetRecord, Material, Mesh, OccupancyGrid, StaticObject, free_clearance

OCCUPANCY_CELL_M = 0.05
OBSTACLE_BAND_M = (0.1, 1.9)  # scan points at these heights stand in the way
CATEGORY_OF_CLASS = {"wall": "wall", "floor": "floor", "rug": "floor", "ceiling": "ceiling", "window": "window",
                     "door": "door", "sofa": "sofa", "couch": "sofa", "table": "table", "chair": "chair",
                     "shelf": "shelf", "cabinet": "cabinet", "bed": "bed", "desk": "desk", "lamp": "lamp",
                     "plant": "plant"}
SCAN_MATERIAL = "replica_scan"


class ReplicaError(DrRenderError):
    pass


MAX_SCAN_SPAN_M = 100.0  # Replica's scans are rooms and flats of a few metres


def _read_ply(path: Path):
    from plyfile import PlyData, PlyParseError

    with reading(path, "PLY file", also=(PlyParseError,)):
        return PlyData.read(str(path))


def _faces(ply, path: Path) -> np.ndarray:
    """Triangles (F, 3) of a PLY's polygon faces (Replica's quads are split along 0-2)."""
    faces = ply["face"]
    name = next((n for n in ("vertex_indices", "vertex_index") if n in faces.data.dtype.names), None)
    if name is None:
        raise ReplicaError(f"{path}: faces have no vertex_indices")
    polygons = faces.data[name]
    tris = [(p[0], p[k], p[k + 1]) for p in polygons for k in range(1, len(p) - 1)]
    owner = np.array([i for i, p in enumerate(polygons) for _ in range(len(p) - 2)], np.int64)
    tris = np.asarray(tris, np.int64).reshape(-1, 3)
    if tris.size and (tris.min() < 0 or tris.max() >= len(ply["vertex"].data)):
        raise ReplicaError(f"{path}: faces index vertices that do not exist; the file is damaged")
    return tris, owner


def _semantics(root: Path, vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
    """Object id per triangle (-1 where unknown) and the class name of each object id."""
    sem_path = root / "habitat" / "mesh_semantic.ply"
    if not sem_path.is_file():
        return np.full(len(faces), -1, np.int64), {}
    ply = _read_ply(sem_path)
    v = ply["vertex"].data
    sem_vertices = np.column_stack([v["x"], v["y"], v["z"]]).astype(float)
    if not np.all(np.isfinite(sem_vertices)):
        raise ReplicaError(f"{sem_path}: NaN or infinite vertices; the file is damaged")
    sem_faces, owner = _faces(ply, sem_path)
    if "object_id" not in ply["face"].data.dtype.names:
        raise ReplicaError(f"{sem_path}: faces have no object_id")
    object_id = np.asarray(ply["face"].data["object_id"], np.int64)[owner]
    key = lambda verts, tris: [tuple(k) for k in np.round(verts[tris].mean(axis=1) * 1000).astype(np.int64)]  # noqa: E731
    lookup = dict(zip(key(sem_vertices, sem_faces), object_id))
    ids = np.array([lookup.get(k, -1) for k in key(vertices, faces)], np.int64)
    classes: dict[int, str] = {}
    info = root / "habitat" / "info_semantic.json"
    if info.is_file():
        with reading(info, "Replica info_semantic.json"):
            data = json.loads(info.read_text(encoding="utf-8"))
            classes = {int(o["id"]): str(o.get("class_name", "other")) for o in data.get("objects", [])}
    return ids, classes


def _occupancy(vertices: np.ndarray, width: float, depth: float) -> OccupancyGrid:
    cols, rows = int(np.ceil(width / OCCUPANCY_CELL_M)) + 1, int(np.ceil(depth / OCCUPANCY_CELL_M)) + 1
    c = np.clip((vertices[:, 0] / OCCUPANCY_CELL_M).astype(int), 0, cols - 1)
    r = np.clip((vertices[:, 1] / OCCUPANCY_CELL_M).astype(int), 0, rows - 1)
    floor, blocked = np.zeros((rows, cols), bool), np.zeros((rows, cols), bool)
    z = vertices[:, 2]
    floor[r[z < 0.05], c[z < 0.05]] = True
    obstacle = (z > OBSTACLE_BAND_M[0]) & (z < OBSTACLE_BAND_M[1])
    blocked[r[obstacle], c[obstacle]] = True
    floor = cv2.morphologyEx(floor.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)) > 0  # scan holes
    free = floor & ~blocked
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = False
    # How high each obstacle rises: what reaches the top of the band is as a wall, as is what is not floor.
    top = np.zeros((rows, cols), np.float32)
    np.maximum.at(top, (r[obstacle], c[obstacle]), z[obstacle].astype(np.float32))
    top[(top >= OBSTACLE_BAND_M[1] - 0.05) | ~floor] = np.inf
    top[free] = 0.0
    return OccupancyGrid((0.0, 0.0), OCCUPANCY_CELL_M, free_clearance(free, OCCUPANCY_CELL_M), top_m=top)


def read_replica(root: str | Path):
    """(objects, materials, occupancy, size (w, d, h), assets) of the Replica scan at ``root``."""
    root = Path(root)
    mesh_path = root / "mesh.ply"
    if not mesh_path.is_file():
        raise ReplicaError(f"{root} is not a Replica scene folder: it has no mesh.ply (expected <replica>/<scene>/mesh.ply)")
    ply = _read_ply(mesh_path)
    v = ply["vertex"].data
    names = v.dtype.names
    if not {"x", "y", "z"} <= set(names):
        raise ReplicaError(f"{mesh_path}: vertices have no x, y, z")
    vertices = np.column_stack([v["x"], v["y"], v["z"]]).astype(float)
    if len(vertices) == 0 or not np.all(np.isfinite(vertices)):
        raise ReplicaError(f"{mesh_path}: {'no vertices' if len(vertices) == 0 else 'NaN or infinite vertices'}; "
                           "the file is damaged: copy it from the Replica release again")
    span = float(np.max(vertices.max(axis=0) - vertices.min(axis=0)))
    if span > MAX_SCAN_SPAN_M:
        raise ReplicaError(f"{mesh_path}: the scan spans {span:.3g} m, more than a flat's {MAX_SCAN_SPAN_M:.0f} m "
                           "(a damaged file, or not in metres)")
    if {"red", "green", "blue"} <= set(names):
        colors = srgb_to_linear(np.column_stack([v["red"], v["green"], v["blue"]]).astype(float) / 255.0)
    else:
        colors = np.full((len(vertices), 3), 0.5)
    faces, _ = _faces(ply, mesh_path)
    ids, classes = _semantics(root, vertices, faces)
    floor_z = float(np.percentile(vertices[:, 2], 1.0))
    vertices = vertices - [vertices[:, 0].min(), vertices[:, 1].min(), floor_z]
    size = tuple(float(s) for s in vertices.max(axis=0))
    objects = []
    for k, object_id in enumerate(np.unique(ids)):
        tris = faces[ids == object_id]
        used, local = np.unique(tris, return_inverse=True)
        class_name = classes.get(int(object_id), "scan" if object_id < 0 else "other")
        category = CATEGORY_OF_CLASS.get(class_name, "other")
        mesh = Mesh(vertices[used], local.reshape(-1, 3), np.zeros(len(tris), np.int64), colors=colors[used])
        objects.append(StaticObject(f"{class_name}_{object_id}" if object_id >= 0 else "scan", category, k + 1, mesh,
                                    (SCAN_MATERIAL,)))
    material = Material(SCAN_MATERIAL, "vertex_color", (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), 1.0)
    asset = AssetRecord(f"Replica scene {root.name}", str(root), "Replica research licence (the user's own copy; "
                        "not redistributable)", "Straub et al., The Replica Dataset, 2019")
    return objects, {SCAN_MATERIAL: material}, _occupancy(vertices, size[0], size[1]), size, asset
