"""Clutter and decor: what turns a furnished box into a lived-in room.

Everything here works in one room's own frame (interior x in [0, width], y in [0, depth]) and
keeps apart from what is already there through 3D boxes (``Space``): curtains beside the
windows and radiators under them (before the furniture, which then keeps off them), then props on the tops of tables,
desks, counters, cabinets and nightstands from pools that suit each surface, framed pictures
and catalogue pieces hung on free wall, light fixtures on the ceiling away from the area
lights, and small things on the floor along the walls. Each item is its own instance and
rests on what holds it: a top surface, a wall, the ceiling or the floor.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .. import meshes
from .catalog import entries_for
from .furniture import FurniturePiece, book_row, books, catalog_piece, moved, quarter_turn
from .openings import Opening, wall_box, wall_length
from ..types import Material, Mesh

GAP_M = 0.02  # between any two items
HEADROOM_M = 2.05  # nothing hangs lower than this from the ceiling: people walk beneath
# The catalogue pool that suits each kind of top surface.
SURFACE_POOLS = {"table": "prop", "desk": "prop_desk", "kitchen_unit": "prop_kitchen", "cabinet": "prop_cabinet",
                 "nightstand": "prop_nightstand", "filing_cabinet": "prop_desk", "wall_shelf": "prop_cabinet"}
WALL_SHELF_SHARE = 0.2  # of the wall decor
# Where a thing rests on a support: its surface seen from above in columns this wide; a top is
# flat under a footprint when at least FLAT_SHARE of the columns' highest points lie within
# FLAT_M of their median, and none above it (a tap, a rim, a sink's edge).
COLUMN_M, FLAT_M, FLAT_SHARE = 0.02, 0.01, 0.8
MIRROR_SHARE, MAX_MIRRORS = 0.08, 1  # of the wall decor; at most one mirror a room
NOTICE_BOARD_SHARE = 0.08  # of the wall decor


@dataclass
class Space:
    """What one room's volume already holds, as axis-aligned boxes (x0, y0, z0, x1, y1, z1),
    and the volumes in front of its openings that stay clear."""

    width: float
    depth: float
    height: float
    boxes: list[np.ndarray] = field(default_factory=list)
    clear: list[np.ndarray] = field(default_factory=list)

    @classmethod
    def of_room(cls, width: float, depth: float, height: float, holes) -> "Space":
        clear = []
        for o in holes:
            reach, z1 = (0.45, o.z1 + 0.05) if o.kind == "window" else (0.9, o.z1 + 0.1)
            z0 = max(o.z0 - 0.05, 0.0) if o.kind == "window" else 0.0
            clear.append(box_of(wall_box(o.wall, (o.u0 - 0.1, o.u1 + 0.1), (-0.2, reach), (z0, z1), width, depth)))
        return cls(width, depth, height, [], clear)

    def fits(self, box: np.ndarray, avoid_openings: bool = True, resting_on: np.ndarray | None = None) -> bool:
        """Whether ``box`` is inside the room and clear of everything but ``resting_on``, what holds it."""
        lo, hi = box[:3], box[3:]
        if (lo < -1e-9).any() or hi[0] > self.width + 1e-9 or hi[1] > self.depth + 1e-9 or hi[2] > self.height + 1e-9:
            return False
        others = [b for b in self.boxes if b is not resting_on] + (self.clear if avoid_openings else [])
        return not _overlaps_any(box, others, GAP_M)

    def take(self, box: np.ndarray) -> None:
        self.boxes.append(box)

    def claim(self, box: np.ndarray, avoid_openings: bool = True, resting_on: np.ndarray | None = None) -> bool:
        """Take ``box`` if it ``fits``; whether it did."""
        if not self.fits(box, avoid_openings, resting_on):
            return False
        self.take(box)
        return True


@dataclass(frozen=True)
class ColumnTops:
    """A support seen from above: the highest of its surface points in each ``COLUMN_M`` column
    over a rectangle (NaN where a column holds none), computed once per support."""

    origin: np.ndarray  # x0, y0 of the rectangle
    tops: np.ndarray  # (columns along x, along y)

    @classmethod
    def over(cls, points: np.ndarray, rect: np.ndarray) -> "ColumnTops":
        """Of ``points`` (a support's ``meshes.surface_points``) over ``rect`` (x0, y0, x1, y1)."""
        shape = np.maximum(np.ceil((rect[2:] - rect[:2]) / COLUMN_M).astype(int), 1)
        x, y = points[:, 0], points[:, 1]
        inside = (x >= rect[0]) & (x <= rect[2]) & (y >= rect[1]) & (y <= rect[3])
        cells = np.minimum(((points[inside, :2] - rect[:2]) / COLUMN_M).astype(int), shape - 1)
        tops = np.full(int(shape[0] * shape[1]), -np.inf)
        np.maximum.at(tops, cells[:, 0] * shape[1] + cells[:, 1], points[inside, 2])
        return cls(np.asarray(rect[:2], float), np.where(np.isfinite(tops), tops, np.nan).reshape(shape))

    def under(self, rect: np.ndarray) -> np.ndarray:
        """The tops of the columns whose centres lie in ``rect`` (x0, y0, x1, y1)."""
        lo = np.maximum(np.ceil((rect[:2] - self.origin) / COLUMN_M - 0.5).astype(int), 0)
        hi = np.minimum(np.floor((rect[2:] - self.origin) / COLUMN_M - 0.5).astype(int) + 1, self.tops.shape)
        return self.tops[lo[0]:hi[0], lo[1]:hi[1]].ravel()


def resting_height(surface: ColumnTops, rect: np.ndarray) -> float | None:
    """Where a thing with footprint ``rect`` rests on a support: the median column top under it,
    where the top is flat there; None where it is not (a sink, a tap, a rim, the edge of a board)."""
    tops = surface.under(rect)
    if not len(tops) or np.isnan(tops).all():
        return None
    rest = float(np.nanmedian(tops))
    flat = np.abs(tops - rest) <= FLAT_M
    return rest if flat.mean() >= FLAT_SHARE and not (tops > rest + FLAT_M).any() else None


def box_of(mesh: Mesh) -> np.ndarray:
    return np.concatenate([mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)])


def box_of_piece(piece: FurniturePiece) -> np.ndarray:
    """The box of a piece with everything it holds."""
    v = np.concatenate([piece.mesh.vertices, *(c.mesh.vertices for c in piece.contents)])
    return np.concatenate([v.min(axis=0), v.max(axis=0)])


def _overlaps_any(box: np.ndarray, others: list[np.ndarray], gap: float) -> bool:
    """Whether ``box`` comes within ``gap`` of any of ``others`` (boxes lo + hi)."""
    if not others:
        return False
    o = np.asarray(others)
    return bool(np.any(np.all(box[:3] < o[:, 3:] + gap, axis=1) & np.all(o[:, :3] < box[3:] + gap, axis=1)))


def on_wall(piece: FurniturePiece, wall: int, u: float, z0: float, gap: float, width: float, depth: float) -> FurniturePiece:
    """``piece`` (local frame, front +y) with its back ``gap`` off ``wall``'s interior face, centred
    at ``u`` along it, its bottom at ``z0``; turned so that its front faces into the room."""
    n = gap + piece.size[1] / 2
    centre = {0: (u, n), 1: (width - n, u), 2: (u, depth - n), 3: (n, u)}[wall]
    return moved(piece, wall, (centre[0], centre[1], z0))


# ---- procedural pieces ---------------------------------------------------------------------

def _moulding(w: float, h: float, d: float, frame_w: float) -> list[Mesh]:
    """The four bars of a frame w x h (local frame: centred on x, bottom at z = 0, depth d about y = 0)."""
    return [meshes.box([-w / 2, -d / 2, 0], [w / 2, d / 2, frame_w], 0),
            meshes.box([-w / 2, -d / 2, h - frame_w], [w / 2, d / 2, h], 0),
            meshes.box([-w / 2, -d / 2, frame_w], [-w / 2 + frame_w, d / 2, h - frame_w], 0),
            meshes.box([w / 2 - frame_w, -d / 2, frame_w], [w / 2, d / 2, h - frame_w], 0)]


def _frame_material(rng: np.random.Generator, name: str) -> Material:
    colour = [(0.05, 0.04, 0.03), (0.75, 0.6, 0.3), (0.8, 0.8, 0.78), (0.35, 0.2, 0.1)][int(rng.integers(4))]
    return Material(f"{name}_frame", "wood" if colour[0] < 0.5 else "paint", colour, tuple(c * 0.7 for c in colour),
                    0.4, 0.03)


def mirror(rng: np.random.Generator, name: str, width: float, height: float) -> FurniturePiece:
    """A framed wall mirror (local frame, front +y): a perfectly reflective, flat pane behind the
    moulding. Its pixels carry the pane's own ground truth (the first surface a ray meets)."""
    frame_w, d = float(rng.uniform(0.02, 0.05)), 0.03
    parts = _moulding(width, height, d, frame_w)
    parts.append(meshes.box([-width / 2 + frame_w, -d / 2, frame_w], [width / 2 - frame_w, d / 2 - 0.006, height - frame_w],
                            1))
    glass = Material(f"{name}_glass", "plain", (0.92, 0.92, 0.92), (0.92, 0.92, 0.92), 0.0, metallic=1.0)
    materials = (_frame_material(rng, name), glass)
    return FurniturePiece("mirror", (width, d, height), meshes.merge(parts), tuple(m.name for m in materials), materials)


def picture(rng: np.random.Generator, name: str, width: float, height: float) -> FurniturePiece:
    """A framed picture (local frame, front +y, back at -y): a moulding round a canvas of
    abstract colour fields (cut recursively, as a Mondrian or a colour-field painting) or of
    horizontal bands (a landscape), each field painted with brush mottling."""
    frame_w, depth = float(rng.uniform(0.02, 0.06)), float(rng.uniform(0.025, 0.045))
    w, h, d = width, height, depth
    parts = _moulding(w, h, d, frame_w)
    x0, x1, z0, z1 = -w / 2 + frame_w, w / 2 - frame_w, frame_w, h - frame_w
    if rng.random() < 0.35:  # bands: sky, hills, ground
        cuts = np.sort(rng.uniform(z0, z1, int(rng.integers(2, 5))))
        fields = [(x0, za, x1, zb) for za, zb in zip([z0, *cuts], [*cuts, z1])]
    else:
        fields, todo = [], [(x0, z0, x1, z1)]
        while todo:
            fx0, fz0, fx1, fz1 = todo.pop()
            big = max(fx1 - fx0, fz1 - fz0) > 0.12 * max(w, h) and len(fields) + len(todo) < 9
            if not big or rng.random() < 0.2:
                fields.append((fx0, fz0, fx1, fz1))
                continue
            if fx1 - fx0 > fz1 - fz0:
                c = float(rng.uniform(fx0 + 0.3 * (fx1 - fx0), fx0 + 0.7 * (fx1 - fx0)))
                todo += [(fx0, fz0, c, fz1), (c, fz0, fx1, fz1)]
            else:
                c = float(rng.uniform(fz0 + 0.3 * (fz1 - fz0), fz0 + 0.7 * (fz1 - fz0)))
                todo += [(fx0, fz0, fx1, c), (fx0, c, fx1, fz1)]
    palette = rng.uniform(0.03, 0.85, (len(fields), 3)) * (rng.uniform(0.5, 1.0, (len(fields), 1)))
    for k, (fx0, fz0, fx1, fz1) in enumerate(fields):
        parts.append(meshes.box([fx0, -d / 2, fz0], [fx1, d / 2 - 0.008, fz1], k + 1))  # canvas sits behind the moulding
    materials = [_frame_material(rng, name)]
    materials += [Material(f"{name}_field_{k}", "paint", tuple(float(c) for c in rgb), tuple(float(c) * 0.75 for c in rgb),
                           0.7, float(rng.uniform(0.01, 0.04))) for k, rgb in enumerate(palette)]
    return FurniturePiece("picture", (w, d, h), meshes.merge(parts), tuple(m.name for m in materials), tuple(materials))


NOTE_COLOURS = ((0.95, 0.85, 0.25), (0.95, 0.55, 0.6), (0.45, 0.7, 0.9), (0.55, 0.85, 0.45), (0.95, 0.95, 0.93))


def notice_board(rng: np.random.Generator, name: str, width: float, height: float) -> FurniturePiece:
    """A cork board in a thin frame (local frame, front +y) with things pinned to it: printed
    pages (lines of text), coloured notes and cards, each a sheet 1 mm in front of the one
    before, so no two lie in one plane. One instance, as the scans' boards are."""
    frame_w, d = float(rng.uniform(0.015, 0.03)), 0.04
    parts = _moulding(width, height, d, frame_w)
    x0, x1, z0, z1 = -width / 2 + frame_w, width / 2 - frame_w, frame_w, height - frame_w
    parts.append(meshes.box([x0, -d / 2, z0], [x1, 0.0, z1], 1))  # the cork, its face 2 cm behind the frame's
    sheets = [(0.21, 0.297, 2), (0.148, 0.21, 2), (0.076, 0.076, 3), (0.1, 0.15, 4), (0.127, 0.076, 4)]
    for k in range(int(rng.integers(3, 11))):
        sw, sh, m = sheets[int(rng.integers(len(sheets)))]
        if rng.random() < 0.3:
            sw, sh = sh, sw
        if sw > x1 - x0 - 0.02 or sh > z1 - z0 - 0.02:
            continue
        cx, cz = float(rng.uniform(x0 + 0.01 + sw / 2, x1 - 0.01 - sw / 2)), float(rng.uniform(z0 + 0.01 + sh / 2,
                                                                                                  z1 - 0.01 - sh / 2))
        y = 0.001 * (k + 1)
        parts.append(meshes.box([cx - sw / 2, y - 0.0008, cz - sh / 2], [cx + sw / 2, y, cz + sh / 2], m))
    note, card = (NOTE_COLOURS[int(i)] for i in rng.choice(len(NOTE_COLOURS), 2, replace=False))
    materials = (_frame_material(rng, name),
                 Material(f"{name}_cork", "fabric", (0.55, 0.38, 0.22), (0.38, 0.25, 0.13), 0.9, 0.004),
                 Material(f"{name}_page", "print", (0.92, 0.92, 0.9), (0.08, 0.08, 0.1), 0.8, float(rng.uniform(0.005, 0.009))),
                 Material(f"{name}_note", "paint", note, tuple(c * 0.92 for c in note), 0.8, 0.02),
                 Material(f"{name}_card", "paint", card, tuple(c * 0.8 for c in card), 0.6, 0.01))
    return FurniturePiece("notice_board", (width, d, height), meshes.merge(parts), tuple(m.name for m in materials),
                          materials)


def wall_shelf(rng: np.random.Generator) -> tuple[FurniturePiece, bool]:
    """A floating board (local frame, front +y), and whether it carries a row of books (the
    others are left for props)."""
    w, d, t = float(rng.uniform(0.6, 1.2)), float(rng.uniform(0.22, 0.3)), 0.025
    board = meshes.box([-w / 2, -d / 2, 0.0], [w / 2, d / 2, t], 0)
    rows = [book_row(rng, (-w / 2 + 0.02, w / 2 - 0.02 - rng.uniform(0.0, 0.4 * w)), -d / 2 + 0.005, t, 0.28, d - 0.02)
            ] if rng.random() < 0.5 else []
    held = books(rows)
    height = max([t] + [float(b.mesh.vertices[:, 2].max()) for b in held])  # the space it takes, books included
    return FurniturePiece("wall_shelf", (w, d, height), board, ("wood",), top_m=t, contents=held), bool(held)


def pleated_sheet(width: float, height: float, amplitude: float, pleats: int, thickness: float = 0.01) -> Mesh:
    """A closed, pleated sheet of cloth hanging in the x-z plane (local frame: front +y, back
    at y = -(amplitude + thickness/2)), its folds a sine across x."""
    n = 8 * pleats + 1
    x = np.linspace(-width / 2, width / 2, n)
    y = amplitude * np.sin(2 * np.pi * pleats * (x + width / 2) / width)
    rings = []  # per x: back-bottom, front-bottom, front-top, back-top
    for xi, yi in zip(x, y):
        rings.append([[xi, yi - thickness / 2, 0], [xi, yi + thickness / 2, 0], [xi, yi + thickness / 2, height],
                      [xi, yi - thickness / 2, height]])
    vertices = np.array(rings, float).reshape(-1, 3)
    faces = []
    for i in range(n - 1):
        a, b = 4 * i, 4 * (i + 1)
        for k in range(4):  # the four sides of the strip between sections i and i + 1, outward
            p, q = a + k, a + (k + 1) % 4
            r, s = b + (k + 1) % 4, b + k
            faces += [[p, s, r], [p, r, q]]
    last = 4 * (n - 1)
    faces += [[0, 2, 1], [0, 3, 2], [last, last + 1, last + 2], [last, last + 2, last + 3]]
    faces = np.array(faces)
    # Orient outwards: the front face's normal must point to +y.
    tri = vertices[faces[2]]
    normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    centre = vertices.mean(axis=0)
    if np.dot(normal, tri.mean(axis=0) - centre) < 0:
        faces = faces[:, ::-1]
    return Mesh(vertices, faces, np.zeros(len(faces), np.int64), smooth=True)


def _textile_colour(rng: np.random.Generator) -> tuple[float, float, float]:
    """A furnishing fabric's colour: mostly muted (a grey of some lightness tinted by a hue),
    rarely saturated."""
    grey = float(rng.uniform(0.08, 0.75))
    hue = rng.uniform(0.0, 1.0, 3)
    saturation = float(rng.choice([0.1, 0.25, 0.4, 0.7], p=[0.35, 0.35, 0.2, 0.1]))
    return tuple(float(np.clip(grey * (1 - saturation + saturation * 2 * h), 0.0, 1.0)) for h in hue)


def curtains(holes: tuple[Opening, ...], space: Space, rng: np.random.Generator,
             prefix: str) -> list[tuple[str, FurniturePiece]]:
    """A pair of pleated curtains at most windows (on the wall beside each side of the opening,
    from just above the floor to above the window), where the wall has room for them; they are
    the first things in ``space`` and may reach over their own window."""
    width, depth, height = space.width, space.depth, space.height
    out = []
    for k, o in enumerate(x for x in holes if x.kind == "window"):
        if rng.random() < 0.25:
            continue
        length = wall_length(o.wall, width, depth)
        others = [(x.u0 - 0.12, x.u1 + 0.12) for x in holes if x.wall == o.wall and x is not o]
        color = _textile_colour(rng)
        material = Material(f"{prefix}curtain_{k + 1}", "fabric", color, tuple(c * 0.75 for c in color), 0.9,
                            float(rng.uniform(0.004, 0.012)))
        panel_w, amplitude = float(rng.uniform(0.3, 0.5)), float(rng.uniform(0.015, 0.035))
        top = float(min(height - 0.03, o.z1 + rng.uniform(0.08, 0.25)))
        for side, (u0, u1) in enumerate(((o.u0 - panel_w + 0.08, o.u0 + 0.08), (o.u1 - 0.08, o.u1 + panel_w - 0.08))):
            if u0 < 0.03 or u1 > length - 0.03 or any(u0 < b and a < u1 for a, b in others):
                continue
            mesh = pleated_sheet(u1 - u0, top - 0.02, amplitude, int(max(2, round((u1 - u0) / 0.1))))
            piece = FurniturePiece("curtain", (u1 - u0, 2 * amplitude + 0.01, top - 0.02), mesh, (material.name,),
                                   (material,))
            placed = on_wall(piece, o.wall, (u0 + u1) / 2, 0.02, 0.03, width, depth)
            if not space.claim(box_of(placed.mesh), avoid_openings=False):  # e.g. another window's, round a corner
                continue
            out.append((f"{prefix}curtain_{k + 1}_{'lr'[side]}", placed))
    return out


def radiator(rng: np.random.Generator, name: str, width: float, height: float) -> FurniturePiece:
    """A panel radiator (local frame, front +y, bottom at z = 0): a back panel and vertical
    convector fins every 4-6 cm, a valve at one end, in white or grey enamel."""
    d, pitch = float(rng.uniform(0.07, 0.1)), float(rng.uniform(0.04, 0.06))
    parts = [meshes.box([-width / 2, -d / 2, 0.0], [width / 2, -d / 2 + 0.02, height], 0)]
    for x in np.arange(-width / 2 + pitch / 2, width / 2 - 0.01, pitch):
        parts.append(meshes.box([x - 0.008, -d / 2 + 0.02, 0.01], [x + 0.008, d / 2, height - 0.01], 0))
    side = float(rng.choice([-1.0, 1.0]))
    parts.append(meshes.box([side * width / 2 - 0.015, -0.015, -0.06], [side * width / 2 + 0.015, 0.015, 0.0], 1))
    colour = (0.85, 0.85, 0.83) if rng.random() < 0.75 else (0.35, 0.36, 0.37)
    materials = (Material(f"{name}_enamel", "paint", colour, tuple(c * 0.93 for c in colour), 0.35, 0.05),
                 Material(f"{name}_valve", "metal", (0.75, 0.75, 0.76), (0.6, 0.6, 0.62), 0.25, 0.02, metallic=1.0))
    return FurniturePiece("radiator", (width, d, height + 0.06), meshes.merge(parts), tuple(m.name for m in materials),
                          materials)


RADIATOR_BOTTOM_M = 0.14  # its valve reaches 6 cm lower


def radiators(holes: tuple[Opening, ...], space: Space, rng: np.random.Generator,
              prefix: str) -> list[tuple[str, FurniturePiece]]:
    """A radiator under most windows (where the sill is high enough and the wall is free),
    4 cm off the wall, its top below the window's clearance."""
    out = []
    for k, o in enumerate(x for x in holes if x.kind == "window"):
        height = min(0.6, o.z0 - 0.05 - GAP_M - 0.02 - RADIATOR_BOTTOM_M)
        if height < 0.3 or rng.random() < 0.2:
            continue
        width = float(min(o.u1 - o.u0 - 0.1, rng.uniform(0.6, 1.4)))
        name = f"{prefix}radiator_{k + 1}"
        placed = on_wall(radiator(rng, name, width, height), o.wall, (o.u0 + o.u1) / 2, RADIATOR_BOTTOM_M - 0.06, 0.04,
                         space.width, space.depth)
        if space.claim(box_of(placed.mesh)):
            out.append((name, placed))
    return out


def wall_fittings(holes: tuple[Opening, ...], space: Space, rng: np.random.Generator,
                  prefix: str) -> list[tuple[str, FurniturePiece]]:
    """Light switches beside the doors and doorways (at 1.05 m, on the latch side), power
    sockets low on free wall (one per 3-4 m of wall): small plates 1 cm proud of the wall; and
    in most rooms one or two ventilation grilles high on a wall (slats in a frame), as the
    scans' "vent" instances are."""
    white = Material(f"{prefix}fittings", "plastic", (0.9, 0.9, 0.88), (0.8, 0.8, 0.78), 0.4, 0.01)
    spots = []
    for o in holes:
        if o.kind != "window":
            u = o.u1 + 0.17 if rng.random() < 0.5 else o.u0 - 0.17
            spots.append((o.wall, u, 1.05, "switch"))
    perimeter = sum(wall_length(w, space.width, space.depth) for w in range(4))
    for _ in range(int(perimeter / float(rng.uniform(3.0, 4.0)))):
        wall = int(rng.integers(4))
        spots.append((wall, float(rng.uniform(0.3, wall_length(wall, space.width, space.depth) - 0.3)),
                      float(rng.uniform(0.25, 0.35)), "socket"))
    for _ in range(int(rng.choice([0, 1, 1, 2]))):
        wall = int(rng.integers(4))
        spots.append((wall, float(rng.uniform(0.4, wall_length(wall, space.width, space.depth) - 0.4)),
                      float(space.height - rng.uniform(0.35, 0.6)), "vent"))
    out = []
    for wall, u, z, kind in spots:
        if kind == "vent":
            piece = _vent(float(rng.uniform(0.3, 0.5)), float(rng.uniform(0.15, 0.25)), int(rng.integers(5, 9)), white)
            w = piece.size[0]
        else:
            w = 0.08 if kind == "switch" else float(rng.choice([0.08, 0.15]))
            plate = meshes.box([-w / 2, -0.005, 0.0], [w / 2, 0.005, 0.08])
            piece = FurniturePiece("wall_fitting", (w, 0.01, 0.08), plate, (white.name,), (white,))
        if not (0.05 < u - w / 2 and u + w / 2 < wall_length(wall, space.width, space.depth) - 0.05):
            continue
        placed = on_wall(piece, wall, u, z, 0.0, space.width, space.depth)
        if space.claim(box_of(placed.mesh), avoid_openings=kind != "switch"):
            out.append((f"{prefix}{kind}_{len(out) + 1}", placed))
    return out


def _vent(w: float, h: float, slats: int, material: Material) -> FurniturePiece:
    """A ventilation grille: a 2 cm frame around ``slats`` horizontal louvres, 1.5 cm deep
    (local frame as the wall plates: back at y = -d / 2, facing +y, bottom at z = 0)."""
    d, f = 0.015, 0.02
    parts = [meshes.box([-w / 2, -d / 2, 0.0], [w / 2, d / 2, f]), meshes.box([-w / 2, -d / 2, h - f], [w / 2, d / 2, h]),
             meshes.box([-w / 2, -d / 2, f], [-w / 2 + f, d / 2, h - f]), meshes.box([w / 2 - f, -d / 2, f], [w / 2, d / 2, h - f]),
             meshes.box([-w / 2 + f, -d / 2, f], [w / 2 - f, -d / 2 + 0.002, h - f])]  # the back plate
    pitch = (h - 2 * f) / slats
    parts += [meshes.box([-w / 2 + f, -d / 2 + 0.002, f + k * pitch + 0.2 * pitch], [w / 2 - f, d / 2 - 0.003,
                                                                                   f + k * pitch + 0.6 * pitch])
              for k in range(slats)]
    return FurniturePiece("wall_fitting", (w, d, h), meshes.merge(parts), (material.name,), (material,))


# ---- catalogue pieces in the room ----------------------------------------------------------

def _scatter(space: Space, kind: str, entries, wanted: int, tries: int, name_of, rng: np.random.Generator, pose,
             resting_on: np.ndarray | None = None, avoid_openings: bool = True, accept=None) -> list:
    """Up to ``wanted`` catalogue pieces drawn from ``entries`` in ``tries`` draws, each posed by
    ``pose(piece)`` (None: draw again) and kept where it fits in ``space`` (and ``accept(box)``)."""
    out: list[tuple[str, FurniturePiece]] = []
    for _ in range(tries):
        if len(out) >= wanted or not entries:
            break
        name = name_of(len(out) + 1)
        placed = pose(catalog_piece(kind, entries[int(rng.integers(len(entries)))], name, rng))
        if placed is None:
            continue
        box = box_of(placed.mesh)
        if not space.fits(box, avoid_openings, resting_on) or (accept is not None and not accept(box)):
            continue
        space.take(box)  # accept() claims floor itself: it runs only once the box fits
        out.append((name, placed))
    return out


def surface_props(support: str, top: np.ndarray, top_z: float, turns: int, space: Space, rng: np.random.Generator,
                  name: str, support_box: np.ndarray, support_mesh: Mesh) -> list[tuple[str, FurniturePiece]]:
    """Things on one top surface (``top``: x0, y0, x1, y1 in the room frame, at about ``top_z``;
    the support's own box in ``space`` is ``support_box``, its mesh ``support_mesh``), from the
    surface's own pool, as many as its area holds (2-7), facing the way the support faces, each
    resting on the support's surface where it is flat under it (not on a tap or a rim that
    reaches higher than the top, nor over a sink)."""
    side = min(top[2] - top[0], top[3] - top[1])
    entries = [e for e in entries_for(SURFACE_POOLS.get(support, "prop")) if max(e.size_m[:2]) < 0.7 * side
               and top_z + e.size_m[2] < space.height - 0.05]
    if not entries:
        return []
    area = (top[2] - top[0]) * (top[3] - top[1])
    wanted = int(rng.integers(3, 5 + min(6, int(area / 0.15))))
    surface = ColumnTops.over(meshes.surface_points(support_mesh, COLUMN_M / 2), top)

    def pose(piece: FurniturePiece) -> FurniturePiece | None:
        w, d = piece.size[:2] if turns % 2 == 0 else piece.size[1::-1]
        if w > top[2] - top[0] - 0.02 or d > top[3] - top[1] - 0.02:
            return None
        x = rng.uniform(top[0] + w / 2 + 0.01, top[2] - w / 2 - 0.01)
        y = rng.uniform(top[1] + d / 2 + 0.01, top[3] - d / 2 - 0.01)
        z = resting_height(surface, np.array([x - w / 2, y - d / 2, x + w / 2, y + d / 2]))
        return None if z is None else moved(piece, turns, (x, y, z))

    return _scatter(space, "prop", entries, wanted, 4 * wanted, lambda k: f"{name}_{k}", rng, pose,
                    resting_on=support_box, avoid_openings=False)


def cushions(seat: str, footprint: np.ndarray, turns: int, space: Space, rng: np.random.Generator,
             name: str, seat_box: np.ndarray, seat_mesh: Mesh) -> list[tuple[str, FurniturePiece]]:
    """Soft cushions standing on a sofa's or armchair's seat against its back, 2-4 on a sofa, one
    on an armchair, each in a furnishing fabric of its own: moved forwards from the back until,
    let down onto the seat, it rests near the seat's level (the median top of the front half)
    with its body clear of the backrest."""
    w, d = (footprint[2] - footprint[0], footprint[3] - footprint[1])[:: 1 if turns % 2 == 0 else -1]
    wanted = 1 if seat == "armchair" else int(rng.integers(2, 5))
    centre = np.array([(footprint[0] + footprint[2]) / 2, (footprint[1] + footprint[3]) / 2, 0.0])
    local = (meshes.surface_points(seat_mesh, COLUMN_M / 2) - centre) @ quarter_turn(turns)  # the seat's own frame
    level = np.nanmedian(ColumnTops.over(local, np.array([-w / 2, 0.0, w / 2, d / 2])).tops)
    out = []
    for k in range(wanted):
        cw, ct, ch = float(rng.uniform(0.3, 0.45)), float(rng.uniform(0.1, 0.16)), float(rng.uniform(0.3, 0.42))
        if w < cw + 0.4:
            break
        x = float(rng.uniform(-w / 2 + 0.2 + cw / 2, w / 2 - 0.2 - cw / 2))
        colour = _textile_colour(rng)
        material = Material(f"{name}_{k + 1}", "fabric", colour, tuple(c * 0.75 for c in colour), 0.9,
                            float(rng.uniform(0.004, 0.01)))
        spot = _cushion_spot(local, level, x, (cw, ct, ch), -d / 2, 0.0)
        if spot is None:
            continue
        mesh = meshes.uv_sphere([x, spot[0], spot[1] + ch / 2], [cw / 2, ct / 2, ch / 2], n_rings=10, n_sides=16)
        placed = moved(FurniturePiece("cushion", (cw, ct, ch), mesh, (material.name,), (material,)), turns, centre)
        if not space.claim(box_of(placed.mesh), avoid_openings=False, resting_on=seat_box):
            continue
        out.append((f"{name}_{k + 1}", placed))
    return out


def _cushion_spot(local: np.ndarray, level: float, x: float, size: tuple[float, float, float], back: float,
                  front: float) -> tuple[float, float] | None:
    """(y, z of its lowest point) of the rearmost place between ``back`` and ``front`` where a
    cushion of ``size`` centred at ``x``, let down onto the seat's surface points ``local`` (the
    seat's frame) until it touches them, rests within 5 cm below and 3 cm above ``level`` (on
    the seat, not on the backrest nor down a gap) with its body clear of them."""
    radii = np.array(size) / 2
    near = local[np.abs(local[:, 0] - x) < radii[0]]
    near = near[near[:, 1] < front + radii[1]]
    near = near[np.argsort(near[:, 1], kind="stable")]
    for y in np.arange(back + radii[1] + 0.01, front, COLUMN_M):
        # Only the points within the cushion's depth can be under it or in its body.
        lo, hi = np.searchsorted(near[:, 1], [y - radii[1], y + radii[1]])
        near_y = near[lo:hi]
        offset = (near_y[:, :2] - [x, y]) / radii[:2]
        r2 = (offset ** 2).sum(axis=1)
        under = (r2 < 1.0) & (near_y[:, 2] < level + 0.1)  # the seat's points beneath its outline
        if not under.any():
            continue
        # The lower half of the cushion lies rz * (1 - sqrt(1 - r2)) above its lowest point.
        z = float((near_y[under, 2] - radii[2] * (1.0 - np.sqrt(1.0 - r2[under]))).max())
        if not level - 0.05 <= z <= level + 0.03:  # on the backrest, or down a gap between seat cushions
            continue
        body = (near_y - [x, y, z + radii[2]]) / (0.97 * radii)
        if not ((body ** 2).sum(axis=1) < 1.0).any():
            return float(y), z
    return None


def throw(bed_mesh: Mesh, footprint: np.ndarray, top_z: float, turns: int, space: Space, rng: np.random.Generator,
          name: str, bed_box: np.ndarray) -> list[tuple[str, FurniturePiece]]:
    """A folded throw across the foot of a bed (most beds), on the highest point of the bed
    beneath it (mattress, duvet) where that is no more than 10 cm above the bed's sleeping
    surface ``top_z`` (a footboard in the way: no throw)."""
    if rng.random() < 0.3:
        return []
    w, d = (footprint[2] - footprint[0], footprint[3] - footprint[1])[:: 1 if turns % 2 == 0 else -1]
    tw, td, tt = w - float(rng.uniform(0.1, 0.3)), float(rng.uniform(0.3, 0.55)), float(rng.uniform(0.02, 0.045))
    if tw < 0.5:
        return []
    y = d / 2 - float(rng.uniform(0.08, 0.2)) - td / 2  # along the bed, towards its foot (front, +y)
    slab = meshes.uv_sphere([0.0, y, tt / 2], [tw / 2, td / 2, tt / 2], n_rings=6, n_sides=24)
    flat = np.clip(slab.vertices, [-tw / 2 + 0.02, y - td / 2 + 0.02, 0.0], [tw / 2 - 0.02, y + td / 2 - 0.02, tt])
    slab = replace(slab, vertices=flat)  # a soft-edged, flat-topped fold
    centre = ((footprint[0] + footprint[2]) / 2, (footprint[1] + footprint[3]) / 2)
    region = box_of(moved(FurniturePiece("throw", (tw, td, tt), slab, ()), turns, (*centre, 0.0)).mesh)
    points = meshes.surface_points(bed_mesh, 0.02)
    inside = np.all((points[:, :2] >= region[:2]) & (points[:, :2] <= region[3:5]), axis=1)
    if not inside.any() or points[inside, 2].max() > top_z + 0.1:
        return []
    colour, second = _textile_colour(rng), _textile_colour(rng)
    material = Material(name, "fabric", colour, second, 0.95, float(rng.uniform(0.01, 0.04)))
    piece = FurniturePiece("throw", (tw, td, tt), slab, (material.name,), (material,))
    placed = moved(piece, turns, (*centre, float(points[inside, 2].max()) + 0.002))
    return [(name, placed)] if space.claim(box_of(placed.mesh), avoid_openings=False, resting_on=bed_box) else []


def _free_span(space: Space, wall: int, z0: float, z1: float, size: tuple[float, float, float], gap: float,
               rng: np.random.Generator, piece: FurniturePiece) -> tuple[FurniturePiece, np.ndarray] | None:
    """``piece`` on ``wall`` at a random free place between heights z0 and z1, with the box it
    took in ``space``; or None."""
    length = wall_length(wall, space.width, space.depth)
    if length < size[0] + 0.3 or z1 < z0:
        return None
    return _hang(space, wall, float(rng.uniform(size[0] / 2 + 0.15, length - size[0] / 2 - 0.15)),
                 float(rng.uniform(z0, z1)), gap, piece)


def _hang(space: Space, wall: int, u: float, z0: float, gap: float, piece: FurniturePiece,
          ) -> tuple[FurniturePiece, np.ndarray] | None:
    """``piece`` on ``wall`` centred at ``u``, its bottom at ``z0``, with the box it took; or None
    where that is not free wall."""
    length = wall_length(wall, space.width, space.depth)
    if not (piece.size[0] / 2 + 0.05 <= u <= length - piece.size[0] / 2 - 0.05):
        return None
    placed = on_wall(piece, wall, u, z0, gap, space.width, space.depth)
    box = box_of_piece(placed)
    return (placed, box) if space.claim(box) else None


GALLERY_SHARE = 0.45  # of the pictures: the first of a group of two to four hung side by side


def _gallery(space: Space, wall: int, first: FurniturePiece, rng: np.random.Generator,
             name: str) -> list[tuple[str, FurniturePiece]]:
    """One to three smaller frames beside a picture just hung (``first``), level with its centre
    or its top, 6-12 cm apart: the groups of photos and prints real walls carry."""
    box = box_of_piece(first)
    u_axis = 0 if wall in (0, 2) else 1
    centre_u, centre_z, top = (box[u_axis] + box[u_axis + 3]) / 2, (box[2] + box[5]) / 2, box[5]
    reach = [(box[u_axis + 3] - box[u_axis]) / 2] * 2  # how far the group reaches either way along the wall
    out = []
    for k in range(int(rng.integers(1, 4))):
        side = k % 2
        w = float(rng.uniform(0.2, 0.45))
        h = float(np.clip(w * rng.choice([0.75, 1.0, 1.33]), 0.2, 0.6))
        piece = picture(rng, f"{name}_{k + 2}", w, h)
        gap = float(rng.uniform(0.06, 0.12))
        u = centre_u + (1 if side == 0 else -1) * (reach[side] + gap + w / 2)
        z0 = top - h if rng.random() < 0.5 else centre_z - h / 2
        hung = _hang(space, wall, u, z0, 0.005, piece)
        if hung is None:
            break
        reach[side] += gap + w
        out.append((f"{name}_{k + 2}", hung[0]))
    return out


def wall_decor(space: Space, walls: tuple[int, ...], rng: np.random.Generator, prefix: str,
               ) -> list[tuple[str, FurniturePiece]]:
    """Framed pictures (most, some in groups), wall shelves, notice boards, a mirror and catalogue
    wall pieces (clocks, a dart board, a flat TV, wall lights, coat hooks) on free wall, about
    one per 1.0-1.6 m of wall; what stands on the shelves and the group's further frames come
    on top of that count."""
    perimeter = sum(wall_length(w, space.width, space.depth) for w in walls)
    wanted = int(rng.integers(max(3, int(perimeter / 1.6)), max(4, int(perimeter / 1.0)) + 1))
    hung = entries_for("wall_item")
    out, mirrors, count = [], 0, 0
    for _ in range(8 * wanted):
        if count >= wanted:
            break
        name = f"{prefix}wall_decor_{count + 1}"
        wall = int(walls[int(rng.integers(len(walls)))])
        draw = rng.random()
        if draw < WALL_SHELF_SHARE:
            piece, with_books = wall_shelf(rng)
            hung_shelf = _free_span(space, wall, 1.1, 1.6, piece.size, 0.0, rng, piece)
            if hung_shelf is not None:
                placed, box = hung_shelf
                count += 1
                out.append((name, placed))
                out += [(f"books_on_{name}_{k + 1}", b) for k, b in enumerate(placed.contents)]
                if not with_books:  # the box is the board's alone
                    out += surface_props("wall_shelf", box[[0, 1, 3, 4]], box[2] + placed.top_m, wall, space, rng,
                                         f"prop_on_{name}", box, placed.mesh)
            continue
        if hung and draw < WALL_SHELF_SHARE + 0.25:
            entry = hung[int(rng.integers(len(hung)))]
            piece = catalog_piece("wall_decor", entry, name, rng)
            z = entry.elevation_m
            spot = _free_span(space, wall, z, z + 0.15, piece.size, 0.005, rng, piece)
        elif draw < WALL_SHELF_SHARE + 0.25 + NOTICE_BOARD_SHARE:
            w, h = float(rng.uniform(0.5, 1.2)), float(rng.uniform(0.4, 0.9))
            piece = notice_board(rng, name, w, h)
            lo = float(rng.uniform(1.0, 1.3))
            spot = _free_span(space, wall, lo, min(lo + 0.1, space.height - 0.15 - h), piece.size, 0.005, rng, piece)
        elif mirrors < MAX_MIRRORS and draw < WALL_SHELF_SHARE + 0.25 + NOTICE_BOARD_SHARE + MIRROR_SHARE:
            w, h = float(rng.uniform(0.4, 0.9)), float(rng.uniform(0.6, 1.1))
            piece = mirror(rng, name, w, h)
            lo = float(rng.uniform(0.9, 1.2))
            spot = _free_span(space, wall, lo, min(lo + 0.1, space.height - 0.15 - h), piece.size, 0.005, rng, piece)
            mirrors += spot is not None
        else:
            w = float(np.clip(rng.lognormal(np.log(0.55), 0.4), 0.2, 1.4))
            h = float(np.clip(w * rng.choice([0.6, 0.75, 1.0, 1.33, 1.5]), 0.2, 1.1))
            piece = picture(rng, name, w, h)
            centre = float(rng.uniform(1.4, 1.75))
            lo = max(0.9, centre - h / 2)
            spot = _free_span(space, wall, lo, min(lo + 0.1, space.height - 0.15 - h), piece.size, 0.005, rng, piece)
        if spot is not None:
            count += 1
            out.append((name, spot[0]))
            if spot[0].kind == "picture" and rng.random() < GALLERY_SHARE:
                out += _gallery(space, wall, spot[0], rng, name)
    return out


def ceiling_fixtures(space: Space, lights_xy: list[tuple[float, float, float]], rng: np.random.Generator,
                     prefix: str) -> list[tuple[str, FurniturePiece]]:
    """One or two catalogue fixtures (lamps, a fan, a fluorescent tube) on the ceiling, at least
    0.5 m clear of the area lights (x, y, size) so that they never hide one."""
    entries = [e for e in entries_for("ceiling_light") if space.height - e.size_m[2] >= HEADROOM_M]
    wanted = 1 + int(space.width * space.depth > 20)

    def pose(piece: FurniturePiece) -> FurniturePiece | None:
        r = max(piece.size[:2]) / 2
        x, y = rng.uniform(r + 0.3, space.width - r - 0.3), rng.uniform(r + 0.3, space.depth - r - 0.3)
        if any(np.hypot(x - lx, y - ly) < r + s / 2 * np.sqrt(2) + 0.5 for lx, ly, s in lights_xy):
            return None
        return moved(piece, int(rng.integers(4)), (x, y, space.height - piece.size[2]))

    return _scatter(space, "light_fixture", entries, wanted, 10 * wanted, lambda k: f"{prefix}ceiling_fixture_{k}", rng,
                    pose)


def floor_clutter(space: Space, walls: tuple[int, ...], rng: np.random.Generator, prefix: str,
                  accept) -> list[tuple[str, FurniturePiece]]:
    """Small things on the floor along the walls (bags, shoes, boxes, baskets, toys, bins), about
    one per 3 m^2; ``accept(footprint)`` says whether the floor can spare the footprint (actors
    need their walking space)."""
    entries = [e for e in entries_for("clutter") if max(e.size_m[:2]) < 1.1]
    wanted = int(rng.integers(2, 3 + int(space.width * space.depth / 3)))

    def pose(piece: FurniturePiece) -> FurniturePiece | None:
        wall = int(walls[int(rng.integers(len(walls)))])
        length = wall_length(wall, space.width, space.depth)
        if length < piece.size[0] + 0.3:
            return None
        u = float(rng.uniform(piece.size[0] / 2 + 0.05, length - piece.size[0] / 2 - 0.05))
        return on_wall(piece, wall, u, 0.0, float(rng.uniform(0.03, 0.15)), space.width, space.depth)

    return _scatter(space, "clutter", entries, wanted, 15 * wanted, lambda k: f"{prefix}clutter_{k}", rng, pose,
                    accept=lambda box: accept(box[[0, 1, 3, 4]]))


RUG_THICKNESS_M = 0.004  # thin enough that feet sinking into it stay out of sight


def rugs(space: Space, anchors: list[np.ndarray], rng: np.random.Generator, prefix: str) -> list[tuple[str, FurniturePiece]]:
    """Up to two rugs on the floor, most centred under a table or sofa (``anchors``: their
    footprints), catalogue ones or plain woven ones; furniture stands on them and people walk
    over them (they are 4 mm thick and not obstacles), doors and doorways stay clear."""
    entries = entries_for("rug")
    out: list[tuple[str, FurniturePiece]] = []
    for k in range(int(rng.choice([0, 1, 1, 2]))):
        name = f"{prefix}rug_{k + 1}"
        if entries and rng.random() < 0.5:
            piece = catalog_piece("rug", entries[int(rng.integers(len(entries)))], name, rng)
        else:
            colour = _textile_colour(rng)
            material = Material(name, "fabric", colour, tuple(c * 0.6 for c in colour), 0.95, float(rng.uniform(0.01, 0.05)))
            w, d = float(rng.uniform(1.2, 2.4)), float(rng.uniform(0.8, 1.8))
            piece = FurniturePiece("rug", (w, d, 1.0), meshes.box([-w / 2, -d / 2, 0.0], [w / 2, d / 2, 1.0]),
                                   (material.name,), (material,))
        flat = replace(piece.mesh, vertices=piece.mesh.vertices * [1.0, 1.0, RUG_THICKNESS_M / piece.size[2]])
        piece = replace(piece, mesh=flat, size=(*piece.size[:2], RUG_THICKNESS_M))
        if anchors and rng.random() < 0.7:
            a = anchors[int(rng.integers(len(anchors)))]
            centre = ((a[0] + a[2]) / 2, (a[1] + a[3]) / 2)
        else:
            centre = (rng.uniform(0.0, space.width), rng.uniform(0.0, space.depth))
        placed = moved(piece, int(rng.integers(4)), (centre[0], centre[1], 0.0))
        box = box_of(placed.mesh)
        inside = box[0] > 0.05 and box[1] > 0.05 and box[3] < space.width - 0.05 and box[4] < space.depth - 0.05
        others = space.clear + [box_of(r.mesh) for _, r in out]  # rugs keep off doors and each other only
        if not inside or _overlaps_any(box, others, GAP_M):
            continue
        out.append((name, placed))
    return out
