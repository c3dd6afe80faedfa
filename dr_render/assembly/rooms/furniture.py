"""Furniture pieces in a local frame whose footprint is centred on the origin, standing on
z = 0, with its front facing +y (its back against a wall): real models from the Sweet Home 3D
catalogue at their catalogue sizes where it has the kind, generated ones otherwise.

Generated sizes are typical catalogue sizes in metres, jittered per seed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .. import meshes
from .catalog import CatalogEntry, entries_for, load_model
from ..types import AssetRecord, Material, Mesh, TextureRef

# Kinds whose back goes against a wall; the others stand free in the room.
WALL_KINDS = ("sofa", "shelf", "cabinet", "bed", "desk", "armchair", "wardrobe", "nightstand", "lamp", "plant",
              "kitchen_unit", "fridge", "filing_cabinet", "whiteboard")

# Material slot roles used by the builders; room.py binds each role to a scene material.
ROLES = ("wood", "fabric", "metal", "bedding", "books", "books_2", "books_3", "books_4")  # BOOK_ROLES among them
GENERATED_SHELF_SHARE = 0.5  # of shelves, even with the catalogue: its bookcases are often empty


@dataclass(frozen=True, eq=False)
class FurniturePiece:
    """``roles`` name the piece's material slots: scene-wide roles (wood, fabric, ...) for
    generated pieces, or the names of its own ``materials`` for catalogue models."""

    kind: str
    size: tuple[float, float, float]  # width (x), depth (y), height (z)
    mesh: Mesh  # local frame; face_material indexes ``roles``
    roles: tuple[str, ...]
    materials: tuple[Material, ...] = ()
    asset: AssetRecord | None = None
    top_m: float | None = None  # height of the surface props can stand on, if any
    # Things held by the piece that are instances of their own (rows of books on its boards), same frame.
    contents: tuple["FurniturePiece", ...] = ()


def quarter_turn(quarter_turns: int) -> np.ndarray:
    """The exact rotation (3, 3) about z by ``quarter_turns`` quarters."""
    c, s = round(np.cos(quarter_turns * np.pi / 2)), round(np.sin(quarter_turns * np.pi / 2))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], float)


def moved(piece: FurniturePiece, quarter_turns: int, offset) -> FurniturePiece:
    """``piece`` and its contents turned about z by ``quarter_turns`` and then shifted by ``offset``."""
    rotation = quarter_turn(quarter_turns)
    m = piece.mesh
    mesh = Mesh(m.vertices @ rotation.T + np.asarray(offset, float), m.faces, m.face_material, m.smooth, m.uv,
                m.sharp_angle_deg)
    return replace(piece, mesh=mesh, contents=tuple(moved(c, quarter_turns, offset) for c in piece.contents))


def books(rows: list[list[Mesh]]) -> tuple[FurniturePiece, ...]:
    """Each book as a piece of its own (kind ``books``): one instance per book, as Replica's
    annotations count them, so masks and instance ids separate the spines on a shelf."""
    out = []
    for book in (b for row in rows for b in row):
        size = tuple(float(x) for x in book.vertices.max(axis=0) - book.vertices.min(axis=0))
        out.append(FurniturePiece("books", size, book, ("wood", *BOOK_ROLES)))
    return tuple(out)


def _jitter(rng: np.random.Generator, value: float, rel: float = 0.1) -> float:
    return float(value * rng.uniform(1.0 - rel, 1.0 + rel))


def _legs(w: float, d: float, h: float, thick: float, material: int) -> list[Mesh]:
    xs, ys = (-w / 2 + thick, w / 2 - thick), (-d / 2 + thick, d / 2 - thick)
    return [meshes.box([x - thick / 2, y - thick / 2, 0], [x + thick / 2, y + thick / 2, h], material) for x in xs for y in ys]


def _table(rng, w=None, d=None, h=0.75) -> FurniturePiece:
    w = w or _jitter(rng, 1.4, 0.2)
    d = d or _jitter(rng, 0.85, 0.1)
    top = 0.04
    parts = [meshes.box([-w / 2, -d / 2, h - top], [w / 2, d / 2, h], 0)] + _legs(w, d, h - top, 0.06, 0)
    return FurniturePiece("table", (w, d, h), meshes.merge(parts), ("wood",))


def _desk(rng) -> FurniturePiece:
    w, d, h = _jitter(rng, 1.4, 0.1), _jitter(rng, 0.7, 0.08), 0.75
    parts = [meshes.box([-w / 2, -d / 2, h - 0.035], [w / 2, d / 2, h], 0)]
    parts += [meshes.box([w / 2 - 0.45, -d / 2 + 0.02, 0], [w / 2 - 0.02, d / 2 - 0.02, h - 0.035], 0)]  # drawer block
    parts += [meshes.box([-w / 2 + 0.02, -d / 2 + 0.02, 0], [-w / 2 + 0.06, d / 2 - 0.02, h - 0.035], 0)]  # side panel
    parts += [meshes.box([w / 2 - 0.3, d / 2 - 0.02, h * z], [w / 2 - 0.15, d / 2 + 0.005, h * z + 0.02], 1) for z in (0.3, 0.6)]
    return FurniturePiece("desk", (w, d, h), meshes.merge(parts), ("wood", "metal"))


def _chair(rng) -> FurniturePiece:
    w, d, h, seat = _jitter(rng, 0.46, 0.05), _jitter(rng, 0.48, 0.05), _jitter(rng, 0.9, 0.05), 0.46
    parts = [meshes.box([-w / 2, -d / 2, seat - 0.04], [w / 2, d / 2, seat], 0)] + _legs(w, d, seat - 0.04, 0.04, 0)
    parts.append(meshes.box([-w / 2, -d / 2, seat], [w / 2, -d / 2 + 0.04, h], 0))  # backrest
    return FurniturePiece("chair", (w, d, h), meshes.merge(parts), ("wood",))


def _sofa(rng) -> FurniturePiece:
    w, d, h = _jitter(rng, 2.0, 0.15), _jitter(rng, 0.9, 0.08), _jitter(rng, 0.85, 0.05)
    arm, back = 0.18, 0.2
    parts = [
        meshes.box([-w / 2, -d / 2, 0.08], [w / 2, d / 2, 0.4], 0),  # base
        meshes.box([-w / 2 + arm, -d / 2 + back, 0.4], [w / 2 - arm, d / 2, 0.52], 0),  # seat cushion
        meshes.box([-w / 2, -d / 2, 0.4], [w / 2, -d / 2 + back, h], 0),  # backrest
        meshes.box([-w / 2, -d / 2, 0.4], [-w / 2 + arm, d / 2, 0.65], 0),  # arms
        meshes.box([w / 2 - arm, -d / 2, 0.4], [w / 2, d / 2, 0.65], 0),
    ]
    parts += [meshes.box([x - 0.03, y - 0.03, 0], [x + 0.03, y + 0.03, 0.08], 1)
              for x in (-w / 2 + 0.08, w / 2 - 0.08) for y in (-d / 2 + 0.08, d / 2 - 0.08)]
    return FurniturePiece("sofa", (w, d, h), meshes.merge(parts), ("fabric", "metal"))


def _shelf(rng) -> FurniturePiece:
    w, d, h = _jitter(rng, 0.9, 0.15), _jitter(rng, 0.35, 0.1), _jitter(rng, 1.9, 0.1)
    t = 0.025
    parts = [
        meshes.box([-w / 2, -d / 2, 0], [-w / 2 + t, d / 2, h], 0),
        meshes.box([w / 2 - t, -d / 2, 0], [w / 2, d / 2, h], 0),
        meshes.box([-w / 2, -d / 2, 0], [w / 2, -d / 2 + 0.01, h], 0),  # back panel
    ]
    n_boards = int(rng.integers(4, 6))
    levels = np.linspace(0.0, h - t, n_boards + 1)
    for z in levels:
        parts.append(meshes.box([-w / 2 + t, -d / 2 + 0.01, z], [w / 2 - t, d / 2, z + t], 0))
    rows = [book_row(rng, (-w / 2 + t + 0.01, w / 2 - t - 0.01), -d / 2 + 0.012, z0 + t, z1 - z0 - t - 0.02, d - 0.03)
            for z0, z1 in zip(levels[:-1], levels[1:]) if rng.random() >= 0.25]  # a row of books on most boards
    return FurniturePiece("shelf", (w, d, h), meshes.merge(parts), ("wood",), contents=books(rows))


BOOK_ROLES = ("books", "books_2", "books_3", "books_4")  # material slots 1-4: spines of four colours


def book_row(rng: np.random.Generator, x_span: tuple[float, float], y_back: float, z: float, max_height: float,
             depth: float) -> list[Mesh]:
    """Books standing side by side from ``x_span[0]`` (backs at ``y_back``, bottoms at ``z``), of
    varied thickness, height and depth, spines in material slots 1-4, with an occasional gap."""
    books, x = [], x_span[0]
    while True:
        bw, bh = rng.uniform(0.02, 0.05), min(rng.uniform(0.17, 0.3), max_height)
        if x + bw > x_span[1] or bh < 0.05:
            return books
        bd = rng.uniform(0.6, 0.9) * depth
        books.append(meshes.box([x, y_back, z], [x + bw, y_back + bd, z + bh], int(rng.integers(1, 5))))
        x += bw + (rng.uniform(0.05, 0.2) if rng.random() < 0.1 else 0.002)


def _cabinet(rng) -> FurniturePiece:
    w, d, h = _jitter(rng, 1.0, 0.25), _jitter(rng, 0.45, 0.1), _jitter(rng, 0.85, 0.15)
    parts = [meshes.box([-w / 2, -d / 2, 0.05], [w / 2, d / 2, h - 0.03], 0),
             meshes.box([-w / 2 - 0.01, -d / 2, h - 0.03], [w / 2 + 0.01, d / 2 + 0.015, h], 0),
             meshes.box([-w / 2 + 0.03, -d / 2 + 0.03, 0], [w / 2 - 0.03, d / 2 - 0.03, 0.05], 1)]
    n_doors = 2 if w > 0.8 else 1
    for i in range(n_doors):
        x = -w / 2 + (i + 0.5) * w / n_doors + (0.35 if n_doors == 1 else (0.1 if i == 0 else -0.1)) * w / n_doors
        parts.append(meshes.box([x - 0.01, d / 2, h * 0.55], [x + 0.01, d / 2 + 0.02, h * 0.75], 1))
    return FurniturePiece("cabinet", (w, d, h), meshes.merge(parts), ("wood", "metal"))


def _bed(rng) -> FurniturePiece:
    w, d = _jitter(rng, 1.6, 0.12), _jitter(rng, 2.05, 0.03)
    parts = [
        meshes.box([-w / 2, -d / 2, 0], [w / 2, d / 2, 0.3], 0),  # frame
        meshes.box([-w / 2, -d / 2, 0], [w / 2, -d / 2 + 0.06, 1.0], 0),  # headboard
        meshes.box([-w / 2 + 0.03, -d / 2 + 0.06, 0.3], [w / 2 - 0.03, d / 2 - 0.03, 0.52], 1),  # mattress
        meshes.box([-w / 2 + 0.1, -d / 2 + 0.1, 0.52], [-0.05, -d / 2 + 0.5, 0.64], 1),  # pillows
        meshes.box([0.05, -d / 2 + 0.1, 0.52], [w / 2 - 0.1, -d / 2 + 0.5, 0.64], 1),
    ]
    return FurniturePiece("bed", (w, d, 1.0), meshes.merge(parts), ("wood", "bedding"), top_m=0.52)


BUILDERS = {
    "table": _table, "desk": _desk, "chair": _chair, "sofa": _sofa,
    "shelf": _shelf, "cabinet": _cabinet, "bed": _bed,
}


def _catalog_material(name: str, entry: CatalogEntry, mat, rng: np.random.Generator) -> Material:
    """Our material for one OBJ material: its texture if it has one, else its colour
    (brightness varied by seed); roughness from the Phong exponent, as Blender's importer."""
    roughness = float(np.clip(1.0 - np.sqrt(max(mat.shininess, 0.0) / 1000.0), 0.1, 0.95))
    if mat.texture:
        ref = TextureRef(entry.library, mat.texture)
        return Material(name, "image", mat.diffuse, mat.diffuse, roughness, texture=ref)
    color = tuple(float(c) for c in np.clip(np.asarray(mat.diffuse) * rng.uniform(0.85, 1.15), 0.0, 1.0))
    if mat.opacity < 1.0:  # the model's glass: table tops, cabinet doors, vases, bottles
        return Material(name, "glass", color, color, 0.02, transmission=float(np.clip(1.0 - mat.opacity, 0.05, 1.0)))
    return Material(name, "finish", color, tuple(0.93 * c for c in color), roughness, 0.1)


def catalog_piece(kind: str, entry: CatalogEntry, name: str, rng: np.random.Generator) -> FurniturePiece:
    """A catalogue model as a piece whose materials are named ``<name>_<k>``."""
    model = load_model(entry)
    materials = tuple(_catalog_material(f"{name}_{k}", entry, m, rng) for k, m in enumerate(model.materials))
    mesh = Mesh(model.vertices, model.faces, model.face_material, smooth=True, uv=model.uv, sharp_angle_deg=35.0)
    # An adapted work: the credit says what was changed.
    changed = f"; simplified from {model.source_faces} to {len(model.faces)} triangles" \
        if len(model.faces) < model.source_faces else ""
    asset = AssetRecord(f"{entry.name} ({kind}{changed})", entry.source, entry.licence, entry.creator)
    return FurniturePiece(kind, entry.size_m, mesh, tuple(m.name for m in materials), materials, asset,
                          entry.drop_on_top_m if entry.drop_on_top_m is not None else entry.size_m[2])


BOARD_MIN_SHARE = 0.3  # of a shelf's footprint: a level of up-facing surface at least this large is a board
BOOK_CLEARANCE_M = 0.003  # between a book and the shelf around it


@dataclass(frozen=True)
class Board:
    """One board of a shelf model (local frame): the height of its top, the spans along x that
    it covers (compartments between dividers, or boards with open gaps between them) and its
    extent in depth."""

    z: float
    spans: tuple[tuple[float, float], ...]
    y0: float
    y1: float


def _spans(intervals: np.ndarray) -> tuple[tuple[float, float], ...]:
    """The union of intervals (n, 2), as sorted disjoint spans."""
    out: list[list[float]] = []
    for a, b in intervals[np.argsort(intervals[:, 0])]:
        if out and a <= out[-1][1] + 1e-3:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([float(a), float(b)])
    return tuple((a, b) for a, b in out)


def boards(mesh: Mesh, size: tuple[float, float, float]) -> list[Board]:
    """The boards of a shelf model, bottom up: the levels (1 cm bins) of its up-facing triangles
    that cover enough of its footprint, below its top; a board modelled in layers (a lip, a
    rim, less than 4 cm apart) counts once, as its largest layer."""
    tri = mesh.vertices[mesh.faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(normal, axis=1) / 2
    up = (normal[:, 2] > 0.95 * 2 * area) & (np.ptp(tri[:, :, 2], axis=1) < 1e-3)
    z = tri[:, :, 2].mean(axis=1)
    levels = np.round(z[up] / 0.01)
    out: list[tuple[float, Board]] = []  # (area, board)
    for level in np.unique(levels):
        pick = np.flatnonzero(up)[levels == level]
        covered = float(area[pick].sum())
        if covered < BOARD_MIN_SHARE * size[0] * size[1] or z[pick].max() > size[2] - 0.05:
            continue
        t = tri[pick]
        board = Board(float(z[pick].max()), _spans(np.column_stack([t[:, :, 0].min(axis=1), t[:, :, 0].max(axis=1)])),
                      float(t[:, :, 1].min()), float(t[:, :, 1].max()))
        if out and board.z - out[-1][1].z < 0.04:
            if out[-1][0] >= covered:
                continue
            out.pop()
        out.append((covered, board))
    return [b for _, b in out]


def filled_shelf(piece: FurniturePiece, rng: np.random.Generator) -> FurniturePiece:
    """A catalogue shelf with rows of books on most of its boards (the catalogue's bookcases
    stand empty), a row per span of board, each book kept where it is clear of the model's own
    surface (uprights, dividers, the board above, books the model already has)."""
    levels = boards(piece.mesh, piece.size)
    surface = meshes.surface_points(piece.mesh, 0.01)
    surface = surface[np.argsort(surface[:, 2], kind="stable")]  # bottom up: a row's height band is a slice
    rows = []
    for k, board in enumerate(levels):
        above = levels[k + 1].z if k + 1 < len(levels) else piece.size[2]
        if rng.random() < 0.2 or above - board.z < 0.12 or board.y1 - board.y0 < 0.12:
            continue
        for x0, x1 in board.spans:
            row = book_row(rng, (x0 + 0.01, x1 - 0.01), board.y0 + 0.005, board.z + 0.001,
                           min(0.32, above - board.z - 0.03), board.y1 - board.y0 - 0.02)
            if row:
                merged = meshes.merge(row)
                band = surface[np.searchsorted(surface[:, 2], merged.vertices[:, 2].min()):
                               np.searchsorted(surface[:, 2], merged.vertices[:, 2].max() + BOOK_CLEARANCE_M)]
                near = band[_inside(band, merged)]  # the few points that could touch a book of it
                rows.append([b for b in row if not _inside(near, b).any()])
    return replace(piece, contents=books(rows))


def _inside(points: np.ndarray, mesh: Mesh) -> np.ndarray:
    """Which points lie within BOOK_CLEARANCE_M of ``mesh``'s box (above the plane it stands on)."""
    lo, hi = mesh.vertices.min(axis=0) - BOOK_CLEARANCE_M, mesh.vertices.max(axis=0) + BOOK_CLEARANCE_M
    lo[2] += 2 * BOOK_CLEARANCE_M  # it stands on its board
    return np.all((points > lo) & (points < hi), axis=1)


def build_piece(kind: str, rng: np.random.Generator, name: str) -> FurniturePiece | None:
    """A catalogue model of ``kind`` drawn by ``rng`` where the catalogue has one (shelves filled
    with books), else a generated piece; None for kinds only the catalogue provides when it is
    not installed."""
    entries = entries_for(kind)
    if entries and not (kind == "shelf" and rng.random() < GENERATED_SHELF_SHARE):
        piece = catalog_piece(kind, entries[int(rng.integers(len(entries)))], name, rng)
        return filled_shelf(piece, rng) if kind == "shelf" else piece
    return BUILDERS[kind](rng) if kind in BUILDERS else None
