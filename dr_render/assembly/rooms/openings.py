"""Windows and doors in the walls of a rectangular room.

Walls are numbered 0: y = 0 (south), 1: x = width (east), 2: y = depth (north), 3: x = 0
(west). A position on a wall is (u along it, n inward from its interior face, z up); the
interior faces stay planes, so validation can keep using them. Windows are open (frame and
mullions, no pane: glass would make depth and flow ambiguous) and show the environment map;
doors are closed leaves in a frame, standing 2 cm proud of the wall; doorways are open
holes down to the floor into a neighbouring room.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import meshes
from ..types import Mesh

FRAME_M = 0.05
MARGIN_M = 0.3  # from the corners and between openings


@dataclass(frozen=True)
class Opening:
    wall: int
    kind: str  # "window", "door" or "doorway"
    u0: float
    u1: float
    z0: float
    z1: float


def wall_length(wall: int, width: float, depth: float) -> float:
    return width if wall in (0, 2) else depth


def wall_box(wall: int, u, n, z, width: float, depth: float, material: int = 0) -> Mesh:
    """The axis-aligned box spanning ``u``, ``n``, ``z`` (each a (lo, hi) pair) on ``wall``."""
    (u0, u1), (n0, n1), (z0, z1) = u, n, z
    if wall == 0:
        lo, hi = (u0, n0, z0), (u1, n1, z1)
    elif wall == 2:
        lo, hi = (u0, depth - n1, z0), (u1, depth - n0, z1)
    elif wall == 1:
        lo, hi = (width - n1, u0, z0), (width - n0, u1, z1)
    else:
        lo, hi = (n0, u0, z0), (n1, u1, z1)
    return meshes.box(lo, hi, material)


def footprint(wall: int, u, n, width: float, depth: float) -> np.ndarray:
    """Floor rectangle (x0, y0, x1, y1) of the region ``u`` x ``n`` in front of ``wall``."""
    b = wall_box(wall, u, n, (0.0, 1.0), width, depth).vertices
    return np.array([b[:, 0].min(), b[:, 1].min(), b[:, 0].max(), b[:, 1].max()])


def sample_openings(rng: np.random.Generator, width: float, depth: float, height: float,
                    n_windows: int, n_doors: int, walls: tuple[int, ...] = (0, 1, 2, 3),
                    taken: tuple[Opening, ...] = ()) -> list[Opening]:
    """Doors first (so a window never takes the only free stretch of wall), each on a random
    one of ``walls`` where it fits beside the openings already there (``taken`` included)."""
    out: list[Opening] = list(taken)
    for kind in ["door"] * n_doors + ["window"] * n_windows:
        for _ in range(20):
            wall = int(walls[int(rng.integers(len(walls)))])
            length = wall_length(wall, width, depth)
            if kind == "door":
                w, z0, z1 = rng.uniform(0.8, 0.9), 0.0, min(rng.uniform(2.0, 2.1), height - 0.2)
            else:
                w, z0 = rng.uniform(0.9, 1.6), rng.uniform(0.8, 1.0)
                z1 = min(height - 0.3, z0 + rng.uniform(1.1, 1.5))
            if length < w + 2 * MARGIN_M:
                continue
            u0 = rng.uniform(MARGIN_M, length - MARGIN_M - w)
            if all(o.wall != wall or u0 + w + MARGIN_M < o.u0 or o.u1 + MARGIN_M < u0 for o in out):
                out.append(Opening(wall, kind, float(u0), float(u0 + w), float(z0), float(z1)))
                break
    return out[len(taken):]


def wall_with_windows(wall: int, width: float, depth: float, height: float, thickness: float,
                      openings: list[Opening], u_span: tuple[float, float] | None = None) -> Mesh:
    """The wall slab (over ``u_span``; by default the wall's length, corners included for the
    south and north walls) with a hole for each window and doorway (doors are closed: no hole)."""
    t = thickness
    u_lo, u_hi = u_span or ((-t, width + t) if wall in (0, 2) else (0.0, depth))
    holes = sorted((o for o in openings if o.wall == wall and o.kind in ("window", "doorway")), key=lambda o: o.u0)
    pieces, u = [], u_lo
    for o in holes:
        pieces += [((u, o.u0), (0.0, height)), ((o.u0, o.u1), (0.0, o.z0)), ((o.u0, o.u1), (o.z1, height))]
        u = o.u1
    pieces.append(((u, u_hi), (0.0, height)))
    return meshes.merge([wall_box(wall, us, (-t, 0.0), zs, width, depth) for us, zs in pieces
                         if us[1] - us[0] > 1e-6 and zs[1] - zs[0] > 1e-6])


def window_frame(o: Opening, width: float, depth: float, thickness: float) -> Mesh:
    """Frame and a mullion cross in the middle of the wall's thickness."""
    f, n = FRAME_M, (-thickness / 2 - 0.03, -thickness / 2 + 0.03)
    um, zm = (o.u0 + o.u1) / 2, (o.z0 + o.z1) / 2
    boxes = [((o.u0, o.u0 + f), (o.z0, o.z1)), ((o.u1 - f, o.u1), (o.z0, o.z1)),
             ((o.u0 + f, o.u1 - f), (o.z0, o.z0 + f)), ((o.u0 + f, o.u1 - f), (o.z1 - f, o.z1)),
             ((um - f / 2, um + f / 2), (o.z0 + f, o.z1 - f)), ((o.u0 + f, um - f / 2), (zm - f / 2, zm + f / 2)),
             ((um + f / 2, o.u1 - f), (zm - f / 2, zm + f / 2))]
    return meshes.merge([wall_box(o.wall, u, n, z, width, depth) for u, z in boxes])


def door(o: Opening, width: float, depth: float) -> Mesh:
    """Casing (material 0), a leaf with two raised panels (material 0) and a handle (material 1)."""
    f = 0.07
    casing = [((o.u0 - f, o.u0), (o.z0, o.z1 + f)), ((o.u1, o.u1 + f), (o.z0, o.z1 + f)), ((o.u0, o.u1), (o.z1, o.z1 + f))]
    parts = [wall_box(o.wall, u, (0.0, 0.025), z, width, depth) for u, z in casing]
    parts.append(wall_box(o.wall, (o.u0, o.u1), (0.0, 0.02), (o.z0, o.z1), width, depth))
    for z in ((o.z0 + 0.15, o.z0 + 0.88), (o.z0 + 1.1, o.z1 - 0.15)):  # clear of the handle's height
        parts.append(wall_box(o.wall, (o.u0 + 0.12, o.u1 - 0.12), (0.02, 0.028), z, width, depth))
    hu = o.u1 - 0.08
    parts.append(wall_box(o.wall, (hu - 0.06, hu + 0.02), (0.02, 0.07), (0.98, 1.02), width, depth, material=1))
    return meshes.merge(parts)


def keep_clear(o: Opening, width: float, depth: float) -> np.ndarray:
    """Floor in front of an opening where no furniture may stand (doors need a way through)."""
    reach = 0.45 if o.kind == "window" else 0.9
    return footprint(o.wall, (o.u0 - 0.1, o.u1 + 0.1), (0.0, reach), width, depth)


def skirting(width: float, depth: float, openings: list[Opening], walls: tuple[int, ...] = (0, 1, 2, 3),
             height: float = 0.08, thickness: float = 0.015) -> Mesh:
    """Skirting boards along ``walls``, broken where a doorway reaches the floor."""
    parts = []
    for wall in walls:
        length = wall_length(wall, width, depth)
        lo, hi = (0.0, length) if wall in (0, 2) else (thickness, length - thickness)
        cuts = sorted((o.u0, o.u1) for o in openings if o.wall == wall and o.kind == "doorway")
        for start, end in zip([lo] + [c[1] for c in cuts], [c[0] for c in cuts] + [hi]):
            if end - start > 1e-3:
                parts.append(wall_box(wall, (start, end), (0.0, thickness), (0.0, height), width, depth))
    return meshes.merge(parts)
