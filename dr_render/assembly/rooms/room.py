"""A furnished, lit floor plan from a spec and a random stream.

The main room's interior spans x in [0, width], y in [0, depth], z in [0, height]; an annex
(when the spec has one and the seed draws it) lies east of it, beyond the shared wall, joined
by a doorway. Walls, floors and ceilings are slabs outside the interiors. Furniture stands on
the floor, wall pieces with their back to a wall, with no two footprints overlapping.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ...spec import SceneSpec
from .. import meshes
from .catalog import TextureEntry, entries_for, textures_for
from .decor import (HEADROOM_M, Space, box_of, ceiling_fixtures, curtains, cushions, floor_clutter, radiators, rugs,
                    surface_props, throw, wall_decor, wall_fittings)
from .furniture import BOOK_ROLES, WALL_KINDS, FurniturePiece, build_piece, moved
from .openings import MARGIN_M, Opening, door, keep_clear, sample_openings, skirting, wall_with_windows, window_frame
from ..types import (AssetRecord, Light, Material, Mesh, OccupancyGrid, Place, ReferencePlane, StaticObject, TextureRef,
                     free_clearance)

WALL_THICKNESS_M = 0.12
OCCUPANCY_CELL_M = 0.05
FOOTPRINT_GAP_M = 0.05
MIN_FREE_FRACTION = 0.4  # of the floor, with walking clearance; furniture that would eat into it is dropped
# Furniture along a wall takes floor next to it, which people cross least: it may bring it down to this.
MIN_FREE_FRACTION_AT_WALLS = 0.32
# Floor clutter stands along walls too but comes last, and keeps more: over the trajectory test's 20
# rooms the ar_glasses preset found a path in 16 with 0.32, 18 with 0.36, 19 with 0.40 (where clutter
# stayed out of half the rooms; with 0.36 it is in 67-89% of them, seeds 0-2).
MIN_FREE_FRACTION_FOR_CLUTTER = 0.36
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
    places: tuple[Place, ...] = ()


def _color(rng: np.random.Generator, base, jitter: float = 0.06) -> tuple[float, float, float]:
    rgb = np.clip(np.asarray(base, float) * rng.uniform(1 - jitter, 1 + jitter, 3), 0.0, 1.0)
    return tuple(float(c) for c in rgb)


def _scaled(rgb, factor: float) -> tuple[float, float, float]:
    return tuple(float(np.clip(c * factor, 0.0, 1.0)) for c in rgb)


FLOOR_MATERIALS = {"wood": "planks", "tile": "tile", "fabric": "carpet"}  # a spec's floor kind -> its material
FLOOR_TEXTURE_SHARE = 0.7  # of wood and tile floors, where the texture catalogue is installed
WALL_TEXTURES = (("plaster", 0.12), ("brick", 0.06))  # shares of rooms whose walls are roughcast or bricks
FEATURE_WALL_SHARE, FEATURE_TEXTURE_SHARE = 0.6, 0.5  # seeds with one wall a room set apart; of those, stone or brick
DADO_SHARE = 0.25  # of painted and papered walls: boards below a rail at about 1 m


def _texture(name: str, entry: TextureEntry, roughness: float) -> Material:
    return Material(name, "image", (0.8, 0.8, 0.8), (0.8, 0.8, 0.8), roughness, texture=TextureRef(entry.archive, entry.member))


def _materials(spec: SceneSpec, rng: np.random.Generator) -> tuple[dict[str, Material], dict[str, TextureEntry]]:
    """The room's materials, and the catalogue textures (by material name) that floor and walls
    show at their true size instead of a procedural pattern."""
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
    textures: dict[str, TextureEntry] = {}
    floors = textures_for(floor_kind) if floor_kind in ("wood", "tile") else ()
    if floors and rng.random() < FLOOR_TEXTURE_SHARE:
        textures["floor"] = floors[int(rng.integers(len(floors)))]
    draw = rng.random()
    for kind, share in WALL_TEXTURES:
        choices = textures_for(kind)
        if draw < share and choices:
            textures["wall_paint"] = choices[int(rng.integers(len(choices)))]
            break
        draw -= share
    dado = {}
    if rng.random() < DADO_SHARE:  # panelled lower wall: white, a deeper tone of the wall, or a muted colour
        tones = [(0.82, 0.81, 0.78), _scaled(wall, 0.55), _color(rng, (0.35, 0.42, 0.4), 0.4)]
        dado = {"dado_m": float(rng.uniform(0.85, 1.15)), "dado_color": tones[int(rng.integers(3))]}
    materials = {
        "wall_paint": (Material("wall_paint", "wallpaper", wall, _scaled(wall, float(rng.uniform(0.75, 0.9))), 0.85,
                                float(rng.uniform(0.05, 0.15)), **dado) if rng.random() < 0.3 else
                       Material("wall_paint", "plaster", wall, _scaled(wall, 0.9), 0.8, 0.5, **dado)),
        # Roller patches of ceiling paint: seen from below at a distance, the grain blurs away
        # and an even mottle was all but flat (30% of ceiling pixels over the gradient bar).
        "ceiling_paint": Material("ceiling_paint", "plaster", (0.85, 0.85, 0.84), (0.74, 0.74, 0.73), 0.9, 0.35),
        "skirting": Material("skirting", "paint", (0.8, 0.8, 0.78), (0.75, 0.75, 0.73), 0.4, 0.3),
        "window_frame": Material("window_frame", "paint", (0.85, 0.85, 0.84), (0.8, 0.8, 0.79), 0.35, 0.3),
        "door_paint": Material("door_paint", "wood" if max(door_color) < 0.5 else "paint", door_color,
                               _scaled(door_color, 0.8 if max(door_color) < 0.5 else 0.78), 0.45, 0.4),
        "floor": Material("floor", FLOOR_MATERIALS[floor_kind], floor_base, _scaled(floor_base, 0.6 if floor_kind != "tile" else 0.4),
                          0.35 if floor_kind != "fabric" else 0.9, float(floor_scale)),
        "wood": Material("wood", "wood", wood, _scaled(wood, 0.6), 0.45, float(rng.uniform(0.05, 0.12))),
        "fabric": Material("fabric", "fabric", fabric, _scaled(fabric, 0.7), 0.9, float(rng.uniform(0.005, 0.02))),
        "bedding": Material("bedding", "fabric", bedding, _scaled(bedding, 0.85), 0.9, 0.01),
        "metal": Material("metal", "metal", (0.6, 0.6, 0.62), (0.5, 0.5, 0.52), 0.3, 0.1, metallic=1.0),
        **{name: Material(name, "plastic", tuple(float(c) for c in rng.uniform(0.05, 0.7, 3)), (0.1, 0.1, 0.12), 0.6, 0.03)
           for name in BOOK_ROLES},  # spines of several colours
        "props": Material("props", "plastic", tuple(float(c) for c in rng.uniform(0.05, 0.7, 3)), (0.9, 0.9, 0.9), 0.3, 0.05),
    }
    if rng.random() < FEATURE_WALL_SHARE:  # one wall of each room papered, painted deeper, or in stone or brick
        features = textures_for("feature")
        if features and rng.random() < FEATURE_TEXTURE_SHARE:
            textures["feature_wall"] = features[int(rng.integers(len(features)))]
        else:
            deep = _scaled(_color(rng, wall, 0.4), float(rng.uniform(0.45, 0.8)))
            kind = "wallpaper" if rng.random() < 0.5 else "plaster"
            materials["feature_wall"] = Material("feature_wall", kind, deep, _scaled(deep, float(rng.uniform(0.6, 0.85))),
                                                 0.85, float(rng.uniform(0.03, 0.12)) if kind == "wallpaper" else 0.5)
    for name, entry in textures.items():
        materials[name] = _texture(name, entry, 0.35 if name == "floor" else 0.85)
    return materials, textures


WALL_NAMES = ("wall_south", "wall_east", "wall_north", "wall_west")  # openings.py's wall numbers


@dataclass(frozen=True)
class RoomBox:
    """One room of the floor plan: interior x in [x0, x0 + width], y in [0, depth]."""

    prefix: str  # "" for the main room, "annex_" for the second
    x0: float
    width: float
    depth: float
    walls: tuple[int, ...]  # the walls it builds (the annex shares the main room's east wall)
    holes: tuple[Opening, ...]


def _shift(mesh: Mesh, dx: float) -> Mesh:
    return Mesh(mesh.vertices + [dx, 0.0, 0.0], mesh.faces, mesh.face_material, mesh.smooth, mesh.uv, mesh.sharp_angle_deg)


def _planar_uv(mesh: Mesh, repeat_m: tuple[float, float] | None, wall: int | None = None) -> Mesh:
    """``mesh`` with UVs at true scale, one texture repeat per ``repeat_m`` (width, height): a floor
    maps (x, y), a wall (along it plus into it, z), so its reveals continue the pattern."""
    if repeat_m is None:
        return mesh
    v = mesh.vertices
    if wall is None:
        uv = v[:, :2] / np.asarray(repeat_m)
    else:
        along, into = (v[:, 0], v[:, 1]) if wall in (0, 2) else (v[:, 1], v[:, 0])
        uv = np.column_stack([(along + into) / repeat_m[0], v[:, 2] / repeat_m[1]])
    return replace(mesh, uv=uv)


def _shell(room: RoomBox, height: float, repeats: dict[str, tuple[float, float]],
           feature: int | None) -> list[tuple[str, str, Mesh, tuple[str, ...]]]:
    """Floor, ceiling, walls with their openings, skirting, window frames and doors of one room
    (wall ``feature`` in the feature-wall material); floor and walls get UVs where their
    material is a texture that repeats every ``repeats[name]``."""
    t, w, d, p = WALL_THICKNESS_M, room.width, room.depth, room.prefix
    x_lo = -t if 3 in room.walls else 0.0  # an annex's slabs start where the shared wall ends
    parts = [
        (f"{p}floor", "floor", _planar_uv(meshes.box([x_lo, -t, -t], [w + t, d + t, 0.0]), repeats.get("floor")),
         ("floor",)),
        (f"{p}ceiling", "ceiling", meshes.box([x_lo, -t, height], [w + t, d + t, height + t]), ("ceiling_paint",)),
    ]
    span = None if 3 in room.walls else (0.0, w + t)
    holes = list(room.holes)
    for wall in room.walls:
        slab = wall_with_windows(wall, w, d, height, t, holes, span if wall in (0, 2) else None)
        material = "feature_wall" if wall == feature else "wall_paint"
        face, rest = (_planar_uv(m, repeats.get(material), wall) for m in _split_interior_face(slab, wall, w, d))
        parts.append((f"{p}{WALL_NAMES[wall]}", "wall", face, (material,)))
        if len(rest.faces):  # reveals of openings, ends and outer face: not on the wall's plane
            parts.append((f"{p}{WALL_NAMES[wall]}_reveals", "wall", rest, (material,)))
    parts.append((f"{p}skirting", "wall", skirting(w, d, holes, (0, 1, 2, 3)), ("skirting",)))
    for k, o in enumerate(x for x in holes if x.kind == "window"):
        parts.append((f"{p}window_{k + 1}", "window", window_frame(o, w, d, t), ("window_frame",)))
    for k, o in enumerate(x for x in holes if x.kind == "door"):
        parts.append((f"{p}door_{k + 1}", "door", door(o, w, d), ("door_paint", "metal")))
    return [(name, category, _shift(mesh, room.x0), mats) for name, category, mesh, mats in parts]


def _split_interior_face(mesh: Mesh, wall: int, width: float, depth: float) -> tuple[Mesh, Mesh]:
    """(the triangles on the wall's interior plane, the others), so that every pixel of the
    wall object lies on its reference plane."""
    axis, value = {0: (1, 0.0), 1: (0, width), 2: (1, depth), 3: (0, 0.0)}[wall]
    on_plane = np.all(np.abs(mesh.vertices[mesh.faces][:, :, axis] - value) < 1e-9, axis=1)

    def part(mask):
        used, local = np.unique(mesh.faces[mask], return_inverse=True)
        return Mesh(mesh.vertices[used], local.reshape(-1, 3), mesh.face_material[mask])

    return part(on_plane), part(~on_plane)


def _planes(room: RoomBox, height: float, ids: dict[str, int]) -> list[ReferencePlane]:
    """The interior faces of a room's shell, as planes n . X = offset."""
    p, x0 = room.prefix, room.x0
    faces = {f"{p}floor": ((0, 0, 1), 0.0), f"{p}ceiling": ((0, 0, 1), height), f"{p}wall_south": ((0, 1, 0), 0.0),
             f"{p}wall_north": ((0, 1, 0), room.depth), f"{p}wall_west": ((1, 0, 0), x0),
             f"{p}wall_east": ((1, 0, 0), x0 + room.width)}
    return [ReferencePlane(ids[name], tuple(float(c) for c in n), float(o)) for name, (n, o) in faces.items() if name in ids]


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


def _occupancy(width: float, depth: float, footprints: list[np.ndarray],
               free_rects: list[tuple[float, float, float, float]] | None = None) -> OccupancyGrid:
    """Clearance map over [0, width] x [0, depth]: free inside ``free_rects`` (x0, y0, x1, y1;
    by default the whole rectangle) and outside every footprint."""
    cols, rows = int(np.ceil(width / OCCUPANCY_CELL_M)), int(np.ceil(depth / OCCUPANCY_CELL_M))
    free = np.zeros((rows + 2, cols + 2), np.uint8)  # one-cell border of wall around the floor

    def cells(box):
        c0, r0 = int(np.floor(box[0] / OCCUPANCY_CELL_M + 1e-9)) + 1, int(np.floor(box[1] / OCCUPANCY_CELL_M + 1e-9)) + 1
        c1, r1 = int(np.ceil(box[2] / OCCUPANCY_CELL_M - 1e-9)) + 1, int(np.ceil(box[3] / OCCUPANCY_CELL_M - 1e-9)) + 1
        return slice(max(r0, 1), min(r1, rows + 1)), slice(max(c0, 1), min(c1, cols + 1))

    for rect in free_rects or [(0.0, 0.0, width, depth)]:
        free[cells(rect)] = 1
    see_through = free[1:-1, 1:-1] > 0  # the rooms and doorways, before furniture
    for box in footprints:
        c0, r0 = int(np.floor(box[0] / OCCUPANCY_CELL_M)) + 1, int(np.floor(box[1] / OCCUPANCY_CELL_M)) + 1
        c1, r1 = int(np.ceil(box[2] / OCCUPANCY_CELL_M)) + 1, int(np.ceil(box[3] / OCCUPANCY_CELL_M)) + 1
        free[max(r0, 0):r1, max(c0, 0):c1] = 0
    return OccupancyGrid((0.0, 0.0), OCCUPANCY_CELL_M, free_clearance(free[1:-1, 1:-1] > 0, OCCUPANCY_CELL_M),
                         see_through)


def _with_tops(occupancy: OccupancyGrid, solids: list[Mesh]) -> OccupancyGrid:
    """``occupancy`` with how high each footprint cell's contents rise: the highest point of the
    furnishings (``solids``) over it, below HEADROOM_M (ceiling fixtures hang above people);
    0 on free floor and where nothing in a footprint rises over the cell, inf at walls."""
    top = np.zeros(occupancy.clearance_m.shape, np.float32)
    for mesh in solids:
        points = meshes.surface_points(mesh, occupancy.cell_m / 2)
        points = points[points[:, 2] < HEADROOM_M]
        rows, cols, inside = occupancy.cells(points[:, :2])
        np.maximum.at(top, (rows[inside], cols[inside]), points[inside, 2].astype(np.float32))
    top[occupancy.clearance_m > 0] = 0.0
    top[~occupancy.see_through] = np.inf
    return replace(occupancy, top_m=top)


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


@dataclass(frozen=True)
class Support:
    """A top surface things can be put on: the piece's kind and name, its footprint (room frame),
    height and facing (quarter turns: its front)."""

    kind: str
    name: str
    top: np.ndarray
    height: float
    turns: int


SUPPORT_KINDS = ("table", "desk", "cabinet", "nightstand", "kitchen_unit", "filing_cabinet")
SEAT_KINDS = ("sofa", "armchair")  # their seats take cushions, and people sit on them
REACH_KINDS = ("table", "desk", "cabinet", "kitchen_unit", "filing_cabinet")  # people may reach onto their tops
BED_KINDS = ("bed",)  # a throw across the foot
SEAT_HEIGHT_M = 0.52  # of the generated sofa, whose catalogue twin would say


def _furnish(room: RoomBox, counts: dict[str, tuple[int, int]], rng: np.random.Generator, placed: dict[str, int],
             taken: list[np.ndarray]):
    """Furniture of one room in its own frame: [(name, piece)], footprints, lamp bulbs (world),
    and the top surfaces. Tables first so that chairs can go around them, then what stands
    against a wall (which may take floor down to MIN_FREE_FRACTION_AT_WALLS), then the rest;
    doors, doorways, windows and the ``taken`` footprints (curtains) are kept clear."""
    width, depth = room.width, room.depth
    order = sorted(counts, key=lambda k: (k != "table", k not in WALL_KINDS, k == "chair"))
    footprints: list[np.ndarray] = []
    keep_out = [keep_clear(o, width, depth) for o in room.holes] + list(taken)
    tables: list[np.ndarray] = []
    pieces, lamps, supports = [], [], []
    for kind in order:
        lo, hi = counts[kind]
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
                floor_kept = MIN_FREE_FRACTION_AT_WALLS if kind in WALL_KINDS else MIN_FREE_FRACTION
                if _free_fraction(_occupancy(width, depth, footprints + [box])) < floor_kept:
                    continue
                break
            else:
                continue  # no room for this piece: leave it out rather than overlap
            footprints.append(box)
            if kind in ("table", "desk"):  # chairs go to tables and desks
                tables.append(box)
            placed[kind] = placed.get(kind, 0) + 1
            piece = moved(piece, turns, (centre[0], centre[1], 0.0))
            pieces.append((name, piece))
            pieces += [(f"books_on_{name}_{k + 1}", held) for k, held in enumerate(piece.contents)]
            if kind == "lamp":
                lamps.append(_lamp_light(name, (centre[0] + room.x0, centre[1]), piece.size[2]))
            if kind in SUPPORT_KINDS + SEAT_KINDS + BED_KINDS:
                default = SEAT_HEIGHT_M if kind in SEAT_KINDS else piece.size[2]
                supports.append(Support(kind, name, box, piece.top_m if piece.top_m is not None else default, turns))
    return pieces, footprints, lamps, supports


def _dress(room: RoomBox, height: float, counts: dict[str, tuple[int, int]], rng: np.random.Generator,
           placed: dict[str, int], ceiling_lights: list[Light]):
    """One room furnished and dressed, in its own frame: curtains, furniture, props on every top,
    wall decor, ceiling fixtures and floor clutter. Returns [(name, piece, mesh)], the floor
    footprints actors must walk around, the lamp bulbs, the places people visit and the names of
    what hangs on the walls and the ceiling (what people and cloth pass beneath)."""
    width, depth = room.width, room.depth
    space = Space.of_room(width, depth, height, room.holes)
    hangings = curtains(room.holes, space, rng, room.prefix) + radiators(room.holes, space, rng, room.prefix)
    curtain_prints = [box_of(p.mesh)[[0, 1, 3, 4]] for _, p in hangings]
    pieces, footprints, lamps, supports = _furnish(room, counts, rng, placed, curtain_prints)
    footprints += curtain_prints
    boxes = {name: box_of(piece.mesh) for name, piece in pieces}
    for box in boxes.values():
        space.take(box)
    items = hangings + pieces
    for s in supports:
        support = next(p for n, p in pieces if n == s.name)
        if s.kind in BED_KINDS:
            items += throw(support.mesh, s.top, s.height, s.turns, space, rng, f"throw_on_{s.name}_1", boxes[s.name])
            continue
        if s.kind in SEAT_KINDS:
            items += cushions(s.kind, s.top, s.turns, space, rng, f"cushion_on_{s.name}", boxes[s.name], support.mesh)
            continue
        props = surface_props(s.kind, s.top, s.height, s.turns, space, rng, f"prop_on_{s.name}", boxes[s.name],
                              support.mesh)
        if not props and not entries_for("prop"):  # no catalogue: generated boxes and cylinders
            props = [(f"props_on_{s.name}", FurniturePiece("prop", (0.0, 0.0, 0.0),
                                                           meshes.merge(_generated_props(s.top, s.height, rng)),
                                                           ("props",)))]
        items += props
    walls = (0, 1, 2, 3)
    lights_xy = [(light.position[0] - room.x0, light.position[1], light.size_m) for light in ceiling_lights]
    mounted = (wall_fittings(room.holes, space, rng, room.prefix) + wall_decor(space, walls, rng, room.prefix)
               + ceiling_fixtures(space, lights_xy, rng, room.prefix))
    items += mounted

    def claim_floor(footprint: np.ndarray) -> bool:
        if _free_fraction(_occupancy(width, depth, footprints + [footprint])) < MIN_FREE_FRACTION_FOR_CLUTTER:
            return False
        footprints.append(footprint)
        return True

    items += floor_clutter(space, walls, rng, room.prefix, claim_floor)
    anchors = [s.top for s in supports if s.kind in ("table", "sofa")]
    items += rugs(space, anchors, rng, room.prefix)  # walkable: not in the footprints
    shift = np.array([room.x0, 0.0, room.x0, 0.0])
    placed_items = [(name, piece, _shift(piece.mesh, room.x0)) for name, piece in items]
    return (placed_items, [b + shift for b in footprints], lamps, _places(supports, placed_items, shift),
            {name for name, _ in mounted})


def _places(supports: list[Support], items, shift: np.ndarray) -> list[Place]:
    """The pieces among ``supports`` people may sit on or reach onto, each with its surface and
    what lies or stands on it (world)."""
    out = []
    for s in supports:
        use = "sit" if s.kind in SEAT_KINDS else "reach" if s.kind in REACH_KINDS else None
        if use is None:
            continue
        on_it = (f"cushion_on_{s.name}_", f"prop_on_{s.name}_")
        parts = [mesh for name, _, mesh in items
                 if name in (s.name, f"props_on_{s.name}") or name.startswith(on_it)]
        angle = s.turns * np.pi / 2  # the piece's front is +y before its quarter turns
        out.append(Place(s.name, use, s.top + shift, (float(-np.sin(angle)), float(np.cos(angle))), meshes.merge(parts)))
    return out


def _ceiling_lights(room: RoomBox, height: float, count: int, rng: np.random.Generator, first: int) -> list[Light]:
    lights = []
    for i in range(count):
        x = room.x0 + room.width * (i + 0.5) / count + rng.uniform(-0.3, 0.3)
        y = room.depth * rng.uniform(0.35, 0.65)
        size = float(rng.uniform(0.6, 1.2))
        power = float(4.0 * room.width * room.depth / count * rng.uniform(0.8, 1.2))
        warmth = rng.uniform(0.0, 0.15)
        lights.append(Light(f"ceiling_light_{first + i}", "AREA", (float(x), float(y), height - 0.01), size, power,
                            (1.0, 1.0 - 0.3 * warmth, 1.0 - warmth)))
    return lights


def build_room(spec: SceneSpec, rng: np.random.Generator) -> Room:
    width = float(rng.uniform(*spec.width_m))
    depth = float(rng.uniform(*spec.depth_m))
    height = float(rng.uniform(*spec.height_m))
    materials, textures = _materials(spec, rng)
    repeats = {name: entry.size_m for name, entry in textures.items()}
    t = WALL_THICKNESS_M

    # The floor plan: the main room and, as the spec allows, an annex east of it through a doorway.
    rooms: list[RoomBox] = []
    annex = spec.annex
    doorway = None
    if annex is not None and rng.random() < annex.probability:
        a_width = float(rng.uniform(*annex.width_m))
        a_depth = float(min(rng.uniform(*annex.depth_m), depth))
        w = float(rng.uniform(0.9, 1.3))
        if a_depth >= w + 2 * MARGIN_M:
            u0 = float(rng.uniform(MARGIN_M, a_depth - MARGIN_M - w))
            doorway = (u0, u0 + w, min(2.1, height - 0.3))
            main_taken = (Opening(1, "doorway", u0, u0 + w, 0.0, doorway[2]),)
            annex_holes = sample_openings(rng, a_width, a_depth, height, int(rng.integers(0, 2)), 0, walls=(0, 1, 2),
                                          taken=(Opening(3, "doorway", u0, u0 + w, 0.0, doorway[2]),))
            rooms.append(RoomBox("annex_", width + t, a_width, a_depth, (0, 1, 2),
                                 (Opening(3, "doorway", u0, u0 + w, 0.0, doorway[2]), *annex_holes)))
    main_walls = (0, 2, 3) if doorway else (0, 1, 2, 3)
    main_holes = sample_openings(rng, width, depth, height, int(rng.integers(spec.windows[0], spec.windows[1] + 1)),
                                 int(rng.integers(spec.doors[0], spec.doors[1] + 1)), walls=main_walls,
                                 taken=main_taken if doorway else ())
    rooms.insert(0, RoomBox("", 0.0, width, depth, (0, 1, 2, 3), (*(main_taken if doorway else ()), *main_holes)))

    objects: list[StaticObject] = []

    def add(name: str, category: str, mesh: Mesh, mats: tuple[str, ...]) -> None:
        objects.append(StaticObject(name, category, len(objects) + 1, mesh, mats))

    for room in rooms:
        feature = int(room.walls[int(rng.integers(len(room.walls)))]) if "feature_wall" in materials else None
        for name, category, mesh, mats in _shell(room, height, repeats, feature):
            add(name, category, mesh, mats)
    ids = {o.name: o.instance_id for o in objects}
    planes = [plane for room in rooms for plane in _planes(room, height, ids)]

    placed: dict[str, int] = {}
    assets: list[AssetRecord] = [entry.asset for entry in textures.values()]
    footprints: list[np.ndarray] = []
    lights: list[Light] = []
    places: list[Place] = []
    solids: list[Mesh] = []  # what stands on the floor or on what does (not what hangs on walls and ceilings), world
    n_lights = int(rng.integers(spec.lights[0], spec.lights[1] + 1)) or 1
    for room in rooms:
        counts = spec.furniture if not room.prefix else annex.furniture
        count = n_lights if not room.prefix else 1
        ceiling = _ceiling_lights(room, height, count, rng, len([x for x in lights if x.kind == "AREA"]) + 1)
        pieces, boxes, lamps, room_places, mounted = _dress(room, height, counts, rng, placed, ceiling)
        places += room_places
        for name, piece, mesh in pieces:
            materials.update({m.name: m for m in piece.materials})
            add(name, piece.kind, mesh, piece.roles)
            if name not in mounted:
                solids.append(mesh)
            if piece.asset is not None:
                assets.append(piece.asset)
        footprints += boxes
        lights += ceiling + lamps
    windows = [o for room in rooms for o in room.holes if o.kind == "window"]
    if windows:
        lights.append(_sunlight(windows[int(rng.integers(len(windows)))], rng))

    total_width = rooms[-1].x0 + rooms[-1].width if doorway else width
    free = [(r.x0, 0.0, r.x0 + r.width, r.depth) for r in rooms]
    if doorway:
        free.append((width, doorway[0], width + t, doorway[1]))
    occupancy = _with_tops(_occupancy(total_width, depth, footprints, free), solids)
    params = {"width_m": width, "depth_m": depth, "height_m": height, "furniture": placed,
              "floor": materials["floor"].kind, "textures": {k: e.name for k, e in textures.items()},
              "lights": n_lights, "windows": len(windows),
              "doors": sum(o.kind == "door" for r in rooms for o in r.holes),
              "annex": {"width_m": rooms[-1].width, "depth_m": rooms[-1].depth, "doorway_y_m": list(doorway[:2])}
              if doorway else None,
              "hdri": spec.hdris[int(rng.integers(len(spec.hdris)))], "hdri_rotation_deg": float(rng.uniform(0, 360))}
    return Room(objects, materials, lights, occupancy, (total_width, depth, height), params, planes,
                list(dict.fromkeys(assets)), tuple(places))
