"""A furnished, lit room from a spec and a random stream.

The interior spans x in [0, width], y in [0, depth], z in [0, height]; walls, floor and
ceiling are slabs outside it. Furniture stands on the floor, wall pieces with their back
to a wall, with no two footprints overlapping.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..spec import SceneSpec
from . import meshes
from .catalog import entries_for
from .furniture import WALL_KINDS, FurniturePiece, build_piece, catalog_piece
from .openings import Opening, door, keep_clear, sample_openings, wall_with_windows, window_frame
from .types import AssetRecord, Light, Material, Mesh, OccupancyGrid, ReferencePlane, StaticObject

WALL_THICKNESS_M = 0.12
OCCUPANCY_CELL_M = 0.05
FOOTPRINT_GAP_M = 0.05
MIN_FREE_FRACTION = 0.4  # of the floor, with walking clearance; furniture that would eat into it is dropped
WALK_CLEARANCE_M = 0.35


@dataclass(frozen=True, eq=False)
class Room:
    objects: list[StaticObject]
    materials: dict[str, Material]
    lights: list[Light]
    occupancy: OccupancyGrid
    size: tuple[float, float, float]
    params: dict
    planes: list[ReferencePlane]
    assets: list[AssetRecord]


def _color(rng: np.random.Generator, base, jitter: float = 0.06) -> tuple[float, float, float]:
    rgb = np.clip(np.asarray(base, float) * rng.uniform(1 - jitter, 1 + jitter, 3), 0.0, 1.0)
    return tuple(float(c) for c in rgb)


def _scaled(rgb, factor: float) -> tuple[float, float, float]:
    return tuple(float(np.clip(c * factor, 0.0, 1.0)) for c in rgb)


def _materials(spec: SceneSpec, rng: np.random.Generator) -> dict[str, Material]:
    wall = _color(rng, spec.wall_colors[rng.integers(len(spec.wall_colors))])
    floor_kind = spec.floor_kinds[rng.integers(len(spec.floor_kinds))]
    floor_base = {
        "wood": _color(rng, (0.32, 0.18, 0.08), 0.25),
        "tile": _color(rng, (0.55, 0.52, 0.47), 0.2),
        "fabric": _color(rng, (0.25, 0.22, 0.2), 0.3),
    }[floor_kind]
    floor_scale = {"wood": rng.uniform(0.12, 0.2), "tile": rng.uniform(0.3, 0.6), "fabric": rng.uniform(0.01, 0.03)}[floor_kind]
    wood = _color(rng, (0.35, 0.2, 0.1), 0.3)
    fabric = tuple(float(c) for c in rng.uniform(0.05, 0.5, 3))
    bedding = _color(rng, (0.7, 0.7, 0.68), 0.15)
    door_color = _color(rng, [(0.8, 0.79, 0.76), (0.45, 0.3, 0.18), (0.6, 0.62, 0.63)][int(rng.integers(3))], 0.05)
    return {
        "wall_paint": Material("wall_paint", "paint", wall, _scaled(wall, 0.9), 0.8, 0.5),
        "ceiling_paint": Material("ceiling_paint", "paint", (0.85, 0.85, 0.84), (0.8, 0.8, 0.79), 0.9, 0.6),
        "skirting": Material("skirting", "paint", (0.8, 0.8, 0.78), (0.75, 0.75, 0.73), 0.4, 0.3),
        "window_frame": Material("window_frame", "paint", (0.85, 0.85, 0.84), (0.8, 0.8, 0.79), 0.35, 0.3),
        "door_paint": Material("door_paint", "paint", door_color, _scaled(door_color, 0.92), 0.45, 0.4),
        "floor": Material("floor", floor_kind, floor_base, _scaled(floor_base, 0.6 if floor_kind != "tile" else 0.4),
                          0.35 if floor_kind != "fabric" else 0.9, float(floor_scale)),
        "wood": Material("wood", "wood", wood, _scaled(wood, 0.6), 0.45, float(rng.uniform(0.05, 0.12))),
        "fabric": Material("fabric", "fabric", fabric, _scaled(fabric, 0.7), 0.9, float(rng.uniform(0.005, 0.02))),
        "bedding": Material("bedding", "fabric", bedding, _scaled(bedding, 0.85), 0.9, 0.01),
        "metal": Material("metal", "metal", (0.6, 0.6, 0.62), (0.5, 0.5, 0.52), 0.3, 0.1, metallic=1.0),
        "books": Material("books", "plastic", tuple(float(c) for c in rng.uniform(0.1, 0.6, 3)), (0.1, 0.1, 0.12), 0.6, 0.03),
        "props": Material("props", "plastic", tuple(float(c) for c in rng.uniform(0.05, 0.7, 3)), (0.9, 0.9, 0.9), 0.3, 0.05),
    }


WALL_NAMES = ("wall_south", "wall_east", "wall_north", "wall_west")  # openings.py's wall numbers


def _shell(width: float, depth: float, height: float, holes: list[Opening]) -> list[tuple[str, str, Mesh, tuple[str, ...]]]:
    t = WALL_THICKNESS_M
    parts = [
        ("floor", "floor", meshes.box([-t, -t, -t], [width + t, depth + t, 0.0]), ("floor",)),
        ("ceiling", "ceiling", meshes.box([-t, -t, height], [width + t, depth + t, height + t]), ("ceiling_paint",)),
    ]
    parts += [(name, "wall", wall_with_windows(wall, width, depth, height, t, holes), ("wall_paint",))
              for wall, name in enumerate(WALL_NAMES)]
    s, k = 0.08, 0.015  # skirting height and depth
    skirting = meshes.merge([
        meshes.box([0, 0, 0], [width, k, s]), meshes.box([0, depth - k, 0], [width, depth, s]),
        meshes.box([0, k, 0], [k, depth - k, s]), meshes.box([width - k, k, 0], [width, depth - k, s]),
    ])
    parts.append(("skirting", "wall", skirting, ("skirting",)))
    for k, o in enumerate(x for x in holes if x.kind == "window"):
        parts.append((f"window_{k + 1}", "window", window_frame(o, width, depth, t), ("window_frame",)))
    for k, o in enumerate(x for x in holes if x.kind == "door"):
        parts.append((f"door_{k + 1}", "door", door(o, width, depth), ("door_paint", "metal")))
    return parts


def _place(vertices: np.ndarray, quarter_turns: int, centre_xy) -> np.ndarray:
    angle = quarter_turns * np.pi / 2
    c, s = round(np.cos(angle)), round(np.sin(angle))
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], float)
    return vertices @ rot.T + [centre_xy[0], centre_xy[1], 0.0]


def _footprint(piece: FurniturePiece, quarter_turns: int, centre_xy) -> np.ndarray:
    w, d = piece.size[:2]
    if quarter_turns % 2:
        w, d = d, w
    return np.array([centre_xy[0] - w / 2, centre_xy[1] - d / 2, centre_xy[0] + w / 2, centre_xy[1] + d / 2])


def _overlaps(box: np.ndarray, others: list[np.ndarray]) -> bool:
    g = FOOTPRINT_GAP_M
    return any(box[0] < o[2] + g and o[0] < box[2] + g and box[1] < o[3] + g and o[1] < box[3] + g for o in others)


def _candidate(piece: FurniturePiece, width: float, depth: float, rng: np.random.Generator,
               tables: list[np.ndarray]) -> tuple[int, tuple[float, float]]:
    """A pose for ``piece``: against a random wall, next to a table (chairs), or free."""
    w, d = piece.size[:2]
    if piece.kind in WALL_KINDS:
        wall = int(rng.integers(4))  # 0: y=0 wall, 1: x=width, 2: y=depth, 3: x=0
        along = width if wall in (0, 2) else depth
        if along < w + 0.2:
            return wall, (-1.0, -1.0)
        u = rng.uniform(w / 2 + 0.1, along - w / 2 - 0.1)
        gap = 0.02
        centre = {0: (u, d / 2 + gap), 1: (width - d / 2 - gap, u), 2: (u, depth - d / 2 - gap), 3: (d / 2 + gap, u)}[wall]
        return wall, centre
    if piece.kind == "chair" and tables:
        t = tables[int(rng.integers(len(tables)))]
        side = int(rng.integers(4))  # chair faces the table from one side; its front (+y local) points at it
        cx, cy = (t[0] + t[2]) / 2, (t[1] + t[3]) / 2
        offset = d / 2 + 0.12
        centre = {0: (cx + rng.uniform(-0.3, 0.3), t[1] - offset), 1: (t[2] + offset, cy + rng.uniform(-0.2, 0.2)),
                  2: (cx + rng.uniform(-0.3, 0.3), t[3] + offset), 3: (t[0] - offset, cy + rng.uniform(-0.2, 0.2))}[side]
        return side, centre
    margin = max(w, d) / 2 + 0.6
    if width < 2 * margin or depth < 2 * margin:
        return 0, (-1.0, -1.0)
    return int(rng.integers(4)), (rng.uniform(margin, width - margin), rng.uniform(margin, depth - margin))


def _occupancy(width: float, depth: float, footprints: list[np.ndarray]) -> OccupancyGrid:
    cols, rows = int(np.ceil(width / OCCUPANCY_CELL_M)), int(np.ceil(depth / OCCUPANCY_CELL_M))
    free = np.ones((rows + 2, cols + 2), np.uint8)  # one-cell border of wall around the floor
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = 0
    for box in footprints:
        c0, r0 = int(np.floor(box[0] / OCCUPANCY_CELL_M)) + 1, int(np.floor(box[1] / OCCUPANCY_CELL_M)) + 1
        c1, r1 = int(np.ceil(box[2] / OCCUPANCY_CELL_M)) + 1, int(np.ceil(box[3] / OCCUPANCY_CELL_M)) + 1
        free[max(r0, 0):r1, max(c0, 0):c1] = 0
    dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * OCCUPANCY_CELL_M
    # Distances are between cell centres; the wall border cell's centre sits half a cell outside.
    clearance = np.maximum(dist[1:-1, 1:-1] - OCCUPANCY_CELL_M / 2, 0.0) * (free[1:-1, 1:-1] > 0)
    return OccupancyGrid((0.0, 0.0), OCCUPANCY_CELL_M, clearance.astype(np.float32))


def _free_fraction(occ: OccupancyGrid) -> float:
    return float(np.mean(occ.clearance_m >= WALK_CLEARANCE_M))


def _generated_props(top: np.ndarray, height: float, rng: np.random.Generator) -> list[Mesh]:
    out = []
    for _ in range(int(rng.integers(1, 4))):
        size = rng.uniform(0.06, 0.2)
        x = rng.uniform(top[0] + size, top[2] - size)
        y = rng.uniform(top[1] + size, top[3] - size)
        if rng.random() < 0.5:
            out.append(meshes.box([x - size / 2, y - size / 2, height], [x + size / 2, y + size / 2, height + rng.uniform(0.05, 0.25)]))
        else:
            h = rng.uniform(0.1, 0.3)
            ring = np.array([[x, y, height], [x, y, height + h]])
            out.append(meshes.tube(ring, np.full((2, 2), size / 3), n_sides=16))
    return out


def _catalog_props(top: np.ndarray, height: float, rng: np.random.Generator, name: str) -> list[tuple[FurniturePiece, np.ndarray]]:
    """Up to three catalogue props that fit on the ``top`` rectangle without overlapping,
    each with its world footprint."""
    entries = [e for e in entries_for("prop") if max(e.size_m[:2]) < 0.6 * min(top[2] - top[0], top[3] - top[1])]
    out: list[tuple[FurniturePiece, np.ndarray]] = []
    for k in range(int(rng.integers(1, 4)) if entries else 0):
        entry = entries[int(rng.integers(len(entries)))]
        piece = catalog_piece("prop", entry, f"{name}_{k + 1}", rng)
        turns = int(rng.integers(4))
        w, d = piece.size[:2] if turns % 2 == 0 else piece.size[1::-1]
        centre = (rng.uniform(top[0] + w / 2, top[2] - w / 2), rng.uniform(top[1] + d / 2, top[3] - d / 2))
        box = np.array([centre[0] - w / 2, centre[1] - d / 2, centre[0] + w / 2, centre[1] + d / 2])
        if _overlaps(box, [b for _, b in out]):
            continue
        mesh = piece.mesh
        lifted = Mesh(_place(mesh.vertices, turns, centre) + [0.0, 0.0, height], mesh.faces, mesh.face_material,
                      mesh.smooth, mesh.uv, mesh.sharp_angle_deg)
        out.append((FurniturePiece("prop", piece.size, lifted, piece.roles, piece.materials, piece.asset), box))
    return out


# Inward normals of the walls (openings.py's numbering): sunlight through a window travels along them.
INWARD = {0: (0.0, 1.0), 1: (-1.0, 0.0), 2: (0.0, -1.0), 3: (1.0, 0.0)}


def _sunlight(window: Opening, rng: np.random.Generator) -> Light:
    """Sun shining in through ``window``: 20-45 degrees high, up to 35 degrees off its normal."""
    elevation, azimuth = np.radians(rng.uniform(20, 45)), np.radians(rng.uniform(-35, 35))
    nx, ny = INWARD[window.wall]
    c, s = np.cos(azimuth), np.sin(azimuth)
    horizontal = np.array([c * nx - s * ny, s * nx + c * ny]) * np.cos(elevation)
    direction = tuple(float(v) for v in (*horizontal, -np.sin(elevation)))
    return Light("sun", "SUN", (0.0, 0.0, 0.0), 1.0, float(rng.uniform(2.0, 4.0)), (1.0, 0.96, 0.9), direction)


def _lamp_light(name: str, centre, height: float) -> Light:
    """A warm bulb inside a floor lamp's shade."""
    return Light(f"{name}_bulb", "POINT", (float(centre[0]), float(centre[1]), 0.85 * height), 0.04, 30.0, (1.0, 0.85, 0.65))


def build_room(spec: SceneSpec, rng: np.random.Generator) -> Room:
    width = float(rng.uniform(*spec.width_m))
    depth = float(rng.uniform(*spec.depth_m))
    height = float(rng.uniform(*spec.height_m))
    materials = _materials(spec, rng)
    objects: list[StaticObject] = []

    def add(name: str, category: str, mesh: Mesh, mats: tuple[str, ...]) -> None:
        objects.append(StaticObject(name, category, len(objects) + 1, mesh, mats))

    holes = sample_openings(rng, width, depth, height, int(rng.integers(spec.windows[0], spec.windows[1] + 1)),
                            int(rng.integers(spec.doors[0], spec.doors[1] + 1)))
    for name, category, mesh, mats in _shell(width, depth, height, holes):
        add(name, category, mesh, mats)
    # The interior faces of the shell, as planes n . X = offset.
    faces = {"floor": ((0, 0, 1), 0.0), "ceiling": ((0, 0, 1), height), "wall_south": ((0, 1, 0), 0.0),
             "wall_north": ((0, 1, 0), depth), "wall_west": ((1, 0, 0), 0.0), "wall_east": ((1, 0, 0), width)}
    planes = [ReferencePlane(o.instance_id, tuple(float(c) for c in faces[o.name][0]), float(faces[o.name][1]))
              for o in objects if o.name in faces]

    # Tables first so that chairs can be placed around them; then wall pieces, big before small.
    order = sorted(spec.furniture, key=lambda k: (k != "table", k == "chair"))
    footprints: list[np.ndarray] = []
    keep_out = [keep_clear(o, width, depth) for o in holes]
    tables: list[np.ndarray] = []
    placed: dict[str, int] = {}
    assets: list[AssetRecord] = []
    lamp_lights: list[Light] = []

    def add_piece(name: str, piece: FurniturePiece, mesh: Mesh) -> None:
        materials.update({m.name: m for m in piece.materials})
        add(name, piece.kind, mesh, piece.roles)
        if piece.asset is not None:
            assets.append(piece.asset)

    for kind in order:
        lo, hi = spec.furniture[kind]
        for _ in range(int(rng.integers(lo, hi + 1))):
            name = f"{kind}_{placed.get(kind, 0) + 1}"
            piece = build_piece(kind, rng, name)
            if piece is None:
                continue
            for _attempt in range(30):
                turns, centre = _candidate(piece, width, depth, rng, tables)
                box = _footprint(piece, turns, centre)
                if box[0] < 0 or box[1] < 0 or box[2] > width or box[3] > depth or _overlaps(box, footprints + keep_out):
                    continue
                if _free_fraction(_occupancy(width, depth, footprints + [box])) < MIN_FREE_FRACTION:
                    continue
                break
            else:
                continue  # no room for this piece: leave it out rather than overlap
            footprints.append(box)
            if kind == "table":
                tables.append(box)
            placed[kind] = placed.get(kind, 0) + 1
            m = piece.mesh
            add_piece(name, piece, Mesh(_place(m.vertices, turns, centre), m.faces, m.face_material, m.smooth, m.uv,
                                        m.sharp_angle_deg))
            if kind == "lamp":
                lamp_lights.append(_lamp_light(name, centre, piece.size[2]))
            if kind in ("table", "desk", "cabinet", "nightstand"):
                top_height = piece.top_m if piece.top_m is not None else piece.size[2]
                props = _catalog_props(box, top_height, rng, f"prop_on_{name}")
                for k, (prop, _) in enumerate(props):
                    add_piece(f"prop_on_{name}_{k + 1}", prop, prop.mesh)
                if not props and not entries_for("prop"):
                    add(f"props_on_{name}", "prop", meshes.merge(_generated_props(box, top_height, rng)), ("props",))

    n_lights = int(rng.integers(spec.lights[0], spec.lights[1] + 1)) or 1
    lights = []
    for i in range(n_lights):
        x = width * (i + 0.5) / n_lights + rng.uniform(-0.3, 0.3)
        y = depth * rng.uniform(0.35, 0.65)
        size = float(rng.uniform(0.6, 1.2))
        power = float(4.0 * width * depth / n_lights * rng.uniform(0.8, 1.2))
        warmth = rng.uniform(0.0, 0.15)
        lights.append(Light(f"ceiling_light_{i + 1}", "AREA", (float(x), float(y), height - 0.01), size, power,
                            (1.0, 1.0 - 0.3 * warmth, 1.0 - warmth)))
    lights += lamp_lights
    windows = [o for o in holes if o.kind == "window"]
    if windows:
        lights.append(_sunlight(windows[int(rng.integers(len(windows)))], rng))
    occupancy = _occupancy(width, depth, footprints)
    params = {"width_m": width, "depth_m": depth, "height_m": height, "furniture": placed,
              "floor": materials["floor"].kind, "lights": n_lights, "windows": len(windows),
              "doors": len(holes) - len(windows), "hdri": spec.hdris[int(rng.integers(len(spec.hdris)))],
              "hdri_rotation_deg": float(rng.uniform(0, 360))}
    return Room(objects, materials, lights, occupancy, (width, depth, height), params, planes, list(dict.fromkeys(assets)))
