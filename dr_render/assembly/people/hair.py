"""Strand hair, grown from the scalp in the rest pose: thousands of thin ribbons that are part of
the person's mesh.

Why ribbons in the mesh rather than Blender hair curves: a strand that is mesh is plain vertex data
like the skin, so its depth, flow, instance id, tracks, USD and validate's checks are exact through
the paths that already exist; curves would need their own way through each. Cycles' Principled
Hair BSDF shades curves only, so the ribbons wear a strand material (``materials``) whose
anisotropic highlight runs along each strand, coloured by melanin and redness as that BSDF is.

A style (``STYLES``) says how long strands are, which way they are combed, how far they stand off
the scalp (volume), how much gravity bends them, where they are cut, whether they are gathered
(ponytail, bun), waved or curled, and how they clump. Growth steps every strand a few millimetres
at a time, keeping it outside the skin and the garments (so long hair falls over the shoulders,
not through them), then resamples it with points denser near the root, where it bends round the
head. Hair follows the head's skinning, and below the neck blends towards the shoulders and back
it rests on. Deterministic: the same style and generator give the same strands, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from . import garments as gm
from . import human_body as hb

STEP_M = 0.004  # of growth
ROOT_LIFT_M = 0.0005  # roots sit this far off the skin
TAIL_BACK = np.array([-1.5, 0.0, 0.0])  # per metre: a ponytail's strands bend back off the neck as they fall
TAIL_GRAVITY = 30.0
TAIL_CLEARANCE_M = 0.012
TIE_M = 0.025  # strands this near the knot are tied into the tail
VOLUME_RAMP_M = 0.03  # a strand reaches its layer's distance from the scalp over this length
STRANDS_PER_CLUMP = 25
ROUND_RAISE_M = 0.015  # a round cut's centre above the cranium's
OUTLINE_BAND_M = 0.03  # strands turn along a round cut's outline within this of it
COIL_POINTS = 2.6  # of a strand's points to a turn of its coil: a strand of a few points zigzags round its line
# The share of strands that fly away, and how far their tips stray (of their length, and at most).
FLYAWAY_SHARE, FLYAWAY, FLYAWAY_MAX_M = 0.03, 0.12, 0.012


@dataclass(frozen=True)
class HairStyle:
    """``comb``: which way strands lie from the root (``back``, ``part`` (away from a
    parting ``part_m`` left of the middle; negative is right), ``out`` (standing), ``gather`` (to a
    point at the back, then ``tail``: a ponytail or a bun)); ``cut``: the joint a long style is cut
    level with (``None``: strands keep their length); ``lift``: how much a root points away from
    the scalp; ``gravity``: bend per metre; ``volume_m``: the outer layer's distance off the scalp;
    ``wave_m``, ``wavelength_m``: waves; ``curl_m``: the radius of tight curls' coils; ``clump``: how
    far tips draw together; ``recede``: how far back the hairline starts (degrees); ``round_m``:
    tips cut round, this far beyond the cranium."""

    name: str
    length_m: float
    strands: int
    points: int
    comb: str
    width_m: float = 0.0007
    lift: float = 0.2
    gravity: float = 8.0
    volume_m: float = 0.01
    cut: str | None = None
    part_m: float = 0.0
    wave_m: float = 0.0
    wavelength_m: float = 0.09
    curl_m: float = 0.0
    clump: float = 0.4
    tail: str = ""
    recede: float = 0.0
    fringe_only: bool = False
    round_m: float = 0.0  # tips cut round this far beyond the cranium (an afro's rounded outline)

    def record(self, strands: int) -> dict:
        return {"style": self.name, "kind": "strands" if strands else "none", "strands": strands}


STYLES = {s.name: s for s in (
    HairStyle("buzz", 0.007, 6000, 2, "back", width_m=0.0005, lift=0.35, gravity=0.0, volume_m=0.002, clump=0.0),
    HairStyle("short crop", 0.035, 5000, 3, "back", lift=0.2, gravity=6.0, volume_m=0.006, clump=0.15),
    HairStyle("side part", 0.07, 4500, 4, "part", part_m=0.03, lift=0.1, gravity=12.0, volume_m=0.008, clump=0.2),
    HairStyle("quiff", 0.065, 4500, 4, "back", lift=0.15, gravity=6.0, volume_m=0.01, clump=0.2),
    HairStyle("bob", 0.22, 3500, 7, "part", width_m=0.0009, cut="Neck1", gravity=18.0, volume_m=0.014, clump=0.5),
    HairStyle("shoulder-length", 0.32, 3500, 8, "part", width_m=0.0009, part_m=0.02, cut="LeftShoulder",
              gravity=18.0, volume_m=0.014, clump=0.5),
    HairStyle("long straight", 0.5, 3200, 9, "part", width_m=0.0009, cut="Spine1", gravity=20.0, volume_m=0.012,
              clump=0.55),
    HairStyle("long wavy", 0.5, 3200, 10, "part", width_m=0.0009, part_m=0.025, cut="Spine1", gravity=18.0,
              volume_m=0.02, wave_m=0.012, clump=0.6),
    HairStyle("ponytail", 0.3, 3200, 9, "gather", width_m=0.0009, gravity=10.0, volume_m=0.004, clump=0.5,
              tail="ponytail"),
    HairStyle("bun", 0.2, 3200, 9, "gather", width_m=0.0009, gravity=6.0, volume_m=0.004, clump=0.3, tail="bun"),
    HairStyle("afro", 0.08, 5000, 8, "out", width_m=0.0011, lift=0.25, gravity=0.0, volume_m=0.045, curl_m=0.005,
              clump=0.25, round_m=0.065),
    HairStyle("curly", 0.16, 3500, 12, "part", width_m=0.0009, lift=0.2, gravity=12.0, volume_m=0.025, wave_m=0.006,
              wavelength_m=0.05, curl_m=0.006, clump=0.5),
    HairStyle("bald", 0.012, 3000, 2, "back", lift=0.3, gravity=0.0, volume_m=0.003, clump=0.0, recede=60.0,
              fringe_only=True),
)}
FEMALE_STYLES = {"bob": 0.14, "shoulder-length": 0.18, "long straight": 0.18, "long wavy": 0.14, "ponytail": 0.12,
                 "bun": 0.08, "curly": 0.08, "afro": 0.04, "side part": 0.04}
MALE_STYLES = {"buzz": 0.14, "short crop": 0.26, "side part": 0.2, "quiff": 0.14, "curly": 0.06, "afro": 0.05,
               "bald": 0.1, "shoulder-length": 0.05}


BROW_ABOVE_EYES_M = 0.02
# Of the cranium's radius: the cheeks' half width, where the face starts in front of the centre, how far the
# forehead and the chin are above and below it. Hair stays out of that box.
FACE_HALF_WIDTH, FACE_FRONT, FOREHEAD, CHIN_BELOW = 0.85, 0.2, 0.45, 1.7
FALLS_ON_FACE_M = 0.1  # hair longer than this would fall over the face: it is kept aside


@dataclass(frozen=True, eq=False)
class Head:
    """The cranium as a sphere (centre, radius) fitted to the skin above the eyes, in the actor
    frame, and the height of the brows (hair stays off the face below them)."""

    centre: np.ndarray
    radius: float
    brow_z: float

    @classmethod
    def of(cls, body: gm.Body) -> "Head":
        shape = body.shape
        base = hb.load_base_mesh()
        eye_z = np.mean([shape.vertices[base.vertex_groups[g]].mean(axis=0)[2] for g in ("joint-l-eye",
                                                                                           "joint-r-eye")])
        skin = np.unique(body.quads)
        head = skin[shape.weights[skin, shape.skeleton.index("Head")] > 0.5]
        cranium = shape.vertices[head][shape.vertices[head][:, 2] > eye_z]
        solution = np.linalg.lstsq(np.column_stack([2 * cranium, np.ones(len(cranium))]), (cranium ** 2).sum(axis=1),
                                   rcond=None)[0]
        centre = solution[:3]
        return cls(centre, float(np.sqrt(solution[3] + centre @ centre)), float(eye_z + BROW_ABOVE_EYES_M))

    def clear_of_face(self, p: np.ndarray, side: np.ndarray, offset: np.ndarray) -> np.ndarray:
        """``p`` with the points in front of the face and the forehead moved aside to the cheeks
        (to the side of ``side``'s sign) and ``offset`` beyond them."""
        rel = p - self.centre
        half = FACE_HALF_WIDTH * self.radius + offset
        zone = (rel[:, 0] > FACE_FRONT * self.radius) & (p[:, 2] < self.centre[2] + FOREHEAD * self.radius) & \
            (p[:, 2] > self.centre[2] - CHIN_BELOW * self.radius) & (np.abs(rel[:, 1]) < half)
        p[zone, 1] = self.centre[1] + side[zone] * half[zone]
        return p

    def angles(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(azimuth from the front, elevation) in degrees of ``points`` seen from the centre."""
        d = points - self.centre
        azimuth = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
        elevation = np.degrees(np.arcsin(np.clip(d[:, 2] / np.linalg.norm(d, axis=1), -1.0, 1.0)))
        return azimuth, elevation


# The hairline: the lowest elevation (degrees) hair grows at, by azimuth from the face's front.
HAIRLINE_AZIMUTH = (0.0, 25.0, 50.0, 70.0, 82.0, 100.0, 130.0, 160.0, 180.0)
HAIRLINE_ELEVATION = (33.0, 31.0, 22.0, 12.0, 14.0, 16.0, -12.0, -28.0, -32.0)
SIDEBURN = (70.0, 82.0, -12.0)  # azimuths between which hair grows down to this elevation, before the ear
FRINGE_TOP = 8.0  # a bald head keeps hair below this elevation behind the temples


def on_scalp(head: Head, style: HairStyle, points: np.ndarray, margin_deg: float | np.ndarray = 0.0) -> np.ndarray:
    """Whether hair of the style grows at each point (above its hairline by ``margin_deg``)."""
    return hairline_depth(head, style, points) >= margin_deg


def hairline_depth(head: Head, style: HairStyle, points: np.ndarray) -> np.ndarray:
    """How far (degrees) inside the style's hairline each point is (negative: outside it)."""
    azimuth, elevation = head.angles(points)
    azimuth = np.abs(azimuth)
    line = np.interp(azimuth, HAIRLINE_AZIMUTH, HAIRLINE_ELEVATION)
    line = np.where(azimuth < 60.0, line + style.recede * np.clip(1.0 - azimuth / 60.0, 0.0, 1.0) ** 0.5, line)
    burn = (azimuth > SIDEBURN[0]) & (azimuth < SIDEBURN[1])
    line = np.where(burn, np.minimum(line, SIDEBURN[2]), line)
    depth = elevation - line
    if style.fringe_only:
        depth = np.minimum(depth, np.minimum(FRINGE_TOP - elevation, azimuth - 60.0))
    return np.where(np.linalg.norm(points - head.centre, axis=1) < 1.6 * head.radius, depth, -90.0)


def scalp_quads(body: gm.Body, head: Head, style: HairStyle, margin_deg: float = 0.0) -> np.ndarray:
    """(Q,) whether each body quad is on the scalp: one of its corners."""
    return on_scalp(head, style, body.shape.vertices[body.quads.ravel()], margin_deg).reshape(body.quads.shape).any(
        axis=1)


@dataclass(frozen=True, eq=False)
class Strands:
    """Grown strands: points (N, P, 3) root first, in the actor frame; each root's nearest skin
    vertex (base-mesh index, for its skinning and the face's motion); widths (N, P)."""

    points: np.ndarray
    root_vertex: np.ndarray
    widths: np.ndarray

    @property
    def count(self) -> int:
        return len(self.points)

    @classmethod
    def none(cls, points: int) -> "Strands":
        return cls(np.zeros((0, points, 3)), np.zeros(0, np.int64), np.zeros((0, points)))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _tangential(v: np.ndarray, normals: np.ndarray) -> np.ndarray:
    return v - np.einsum("ij,ij->i", v, normals)[:, None] * normals


TAPER_FLOOR, TAPER_DEG = 0.35, 20.0  # short cuts are this share of their length at the hairline, full this far in
HAIRLINE_SOFTNESS_DEG = 2.5  # roots thin out over this much either side of the hairline


def _roots(body: gm.Body, inside, quads: np.ndarray, count: int, rng: np.random.Generator):
    """``count`` points spread over the quads by area and kept where ``inside(points, margins)``
    holds, the margins (degrees) drawn so that the edge thins out softly: positions, normals,
    nearest skin vertex."""
    verts, normals = body.shape.vertices, body.normals
    tris = hb.triangulate(quads)
    a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    tries = 3 * count
    pick = rng.choice(len(tris), size=tries, p=area / area.sum())
    u, v = rng.random(tries), rng.random(tries)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    w = np.column_stack([1.0 - u - v, u, v])
    t = tris[pick]
    points = np.einsum("nk,nkj->nj", w, verts[t])
    kept = np.flatnonzero(inside(points, rng.normal(0.0, HAIRLINE_SOFTNESS_DEG, tries)))[:count]
    n = _unit(np.einsum("nk,nkj->nj", w[kept], normals[t[kept]]))
    nearest = t[kept, w[kept].argmax(axis=1)]
    return points[kept] + ROOT_LIFT_M * n, n, nearest


def _gather_point(head: Head, tail: str) -> np.ndarray:
    """Where a ponytail is tied (the back of the head) or a bun sits (higher, on the crown's back)."""
    elevation = np.radians(5.0 if tail == "ponytail" else 40.0)
    return head.centre + head.radius * 1.15 * np.array([-np.cos(elevation), 0.0, np.sin(elevation)])


def _comb(style: HairStyle, head: Head, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """The unit direction each root's strand leaves it in."""
    rel = points - head.centre
    if style.comb == "out":
        along = normals
    elif style.comb == "gather":
        along = _gather_point(head, style.tail) - points
    elif style.comb == "back":
        along = np.tile([-1.0, 0.0, -0.35], (len(points), 1))
        if style.name == "quiff":  # the front sweeps up and back over the crown
            front = rel[:, 0] > 0.35 * head.radius
            along[front] = [-0.6, 0.0, 1.0]
    else:  # away from the parting on the top and front, then down; straight down at the back
        side = np.where(rel[:, 1] >= style.part_m, 1.0, -1.0)
        front = np.clip(0.5 + rel[:, 0] / head.radius, 0.15, 1.0)
        along = np.column_stack([-0.25 - 0.4 * (rel[:, 0] > 0.3 * head.radius), side * front,
                                 np.full(len(points), -0.5)])
    tangent = _unit(_tangential(along, normals))
    return _unit(style.lift * normals + (1.0 - style.lift) * tangent)


def _grow_paths(style: HairStyle, head: Head, surface: gm.Surface, roots, normals, rng, cut_z: float | None):
    """(N, S, 3) polylines at STEP_M spacing and each strand's length in steps."""
    n = len(roots)
    steps = int(np.ceil(style.length_m / STEP_M))
    lengths = style.length_m * rng.uniform(0.75, 1.1, n)
    if style.round_m:  # out to a round outline
        reach = head.radius + style.round_m - np.linalg.norm(_from_outline_centre(roots, head), axis=1)
        lengths = np.clip(reach, 0.3 * style.length_m, style.length_m * 1.3) * rng.uniform(0.93, 1.04, n)
        steps = int(np.ceil(lengths.max() / STEP_M))
    if style.cut is None and not style.tail:  # short cuts taper to the hairline
        lengths *= np.clip(TAPER_FLOOR + hairline_depth(head, style, roots) / TAPER_DEG, TAPER_FLOOR, 1.0)
    if style.comb == "gather":
        lengths = lengths + np.linalg.norm(_gather_point(head, style.tail) - roots, axis=1)
        steps = int(np.ceil(lengths.max() / STEP_M))
    layer = ROOT_LIFT_M + style.volume_m * rng.random(n) ** 0.7
    direction = _comb(style, head, roots, normals)
    gather = _gather_point(head, style.tail) if style.comb == "gather" else None
    tied = np.zeros(n, bool)
    side = np.where(roots[:, 1] - head.centre[1] >= style.part_m, 1.0, -1.0)
    path = np.empty((n, steps + 1, 3))
    path[:, 0] = p = roots.copy()
    down = np.array([0.0, 0.0, -1.0])
    for k in range(1, steps + 1):
        s = k * STEP_M
        if gather is not None:
            pull = _unit(gather - p)
            tied |= np.linalg.norm(gather - p, axis=1) < TIE_M
            direction = np.where(tied[:, None], _unit(direction + TAIL_GRAVITY * STEP_M * down + TAIL_BACK * STEP_M),
                                 _unit(direction + 0.6 * pull))
        else:
            direction = _unit(direction + style.gravity * STEP_M * down)
        if style.round_m:  # near the outline a strand turns along it: the mass shows coils' sides, not ends
            direction = _along_outline(direction, _from_outline_centre(p, head), head.radius + style.round_m)
        p = p + STEP_M * direction
        offset = np.where(tied, TAIL_CLEARANCE_M, layer * min(1.0, s / VOLUME_RAMP_M)) + ROOT_LIFT_M
        p = surface.outside(p, offset)
        if style.length_m > FALLS_ON_FACE_M:
            p = head.clear_of_face(p, side, offset)
        direction = _unit(p - path[:, k - 1])
        path[:, k] = p
    count = np.minimum(np.ceil(lengths / STEP_M).astype(int), steps)
    if cut_z is not None:  # cut level, a little longer at the back as a cut falls
        level = cut_z - 0.03 * np.clip(-(roots[:, 0] - head.centre[0]) / head.radius, 0.0, 1.0) \
            + rng.normal(0.0, 0.008, n)
        below = path[:, :, 2] < level[:, None]
        first = np.where(below.any(axis=1), below.argmax(axis=1), steps)
        count = np.minimum(count, np.maximum(first, 2))
    return path, count


def _from_outline_centre(points: np.ndarray, head: Head) -> np.ndarray:
    """``points`` relative to a round cut's centre, ``ROUND_RAISE_M`` above the cranium's."""
    return points - head.centre - [0.0, 0.0, ROUND_RAISE_M]


def _along_outline(direction: np.ndarray, rel: np.ndarray, radius_m: float) -> np.ndarray:
    """``direction`` turned towards the sphere of ``radius_m`` round the points at ``rel`` from its
    centre, the more the nearer they come to it (within ``OUTLINE_BAND_M``)."""
    radial = _unit(rel)
    along = _unit(direction - np.einsum("ij,ij->i", direction, radial)[:, None] * radial)
    near = np.clip((np.linalg.norm(rel, axis=1) - radius_m + OUTLINE_BAND_M) / OUTLINE_BAND_M, 0.0, 1.0)[:, None]
    return _unit((1.0 - near) * direction + near * along)


def _resample(path: np.ndarray, count: np.ndarray, points: int) -> np.ndarray:
    """(N, points, 3): each polyline's first ``count`` steps at arc-length fractions denser near the root."""
    fractions = np.linspace(0.0, 1.0, points) ** 1.4
    out = np.empty((len(path), points, 3))
    for i in range(len(path)):  # strands differ in length: one interpolation each
        at = fractions * count[i]
        lo = np.minimum(at.astype(int), count[i] - 1)
        t = (at - lo)[:, None]
        out[i] = (1 - t) * path[i, lo] + t * path[i, lo + 1]
    return out


def _sideways(points: np.ndarray, head_centre: np.ndarray) -> np.ndarray:
    """(N, P, 3) unit directions across each strand, in the surface it lies on (seen from the head)."""
    tangent = _unit(np.gradient(points, axis=1))
    side = np.cross(tangent, _unit(points - head_centre))
    weak = np.linalg.norm(side, axis=2) < 0.2
    side[weak] = np.cross(tangent[weak], [0.0, 0.0, 1.0])
    return _unit(side)


def _shaped(style: HairStyle, points: np.ndarray, head_centre: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Clumps (tips drawn to a guide strand's), waves in step within a clump, tight curls and a few
    flyaways, each growing from root to tip."""
    n, p, _ = points.shape
    t = np.linspace(0.0, 1.0, p)[None, :, None]
    guides = rng.choice(n, size=max(n // STRANDS_PER_CLUMP, 1), replace=False)
    mine = guides[cKDTree(points[guides, 0]).query(points[:, 0], workers=1)[1]]
    length = np.linalg.norm(np.diff(points, axis=1), axis=2).sum(axis=1)[:, None, None]
    if style.wave_m:
        arc = np.concatenate([np.zeros((n, 1)), np.cumsum(np.linalg.norm(np.diff(points, axis=1), axis=2), axis=1)],
                             axis=1)
        phase = rng.uniform(0, 2 * np.pi, (n, 1))[mine] + rng.normal(0.0, 0.3, (n, 1))
        points = points + style.wave_m * np.sin(2 * np.pi * arc / style.wavelength_m + phase)[..., None] * \
            _sideways(points, head_centre) * np.minimum(1.0, t * 4)
    if style.curl_m:  # a coil round the strand's line, in step within a clump (a lock), either hand
        across = _sideways(points, head_centre)
        third = _unit(np.cross(_unit(np.gradient(points, axis=1)), across))
        hand = rng.choice([-1.0, 1.0], (n, 1))
        turn = (hand * rng.uniform(0, 2 * np.pi, (n, 1)))[mine] + rng.normal(0.0, 0.4, (n, 1))
        phase = turn + np.sign(turn) * 2 * np.pi * np.arange(p)[None, :] / COIL_POINTS
        radius = style.curl_m * rng.uniform(0.7, 1.3, (n, 1, 1)) * np.minimum(1.0, t * 3)
        points = points + radius * (np.cos(phase)[..., None] * across + np.sin(phase)[..., None] * third)
    if style.clump:
        pull = style.clump * rng.uniform(0.6, 1.0, (n, 1, 1)) * t ** 1.2
        points = points + pull * (points[mine] + (points[:, :1] - points[mine, :1]) * (1 - t) - points)
    stray = rng.random(n) < FLYAWAY_SHARE
    points[stray] += rng.normal(0.0, 1.0, (stray.sum(), p, 3)) * np.minimum(FLYAWAY * length[stray], FLYAWAY_MAX_M) \
        * t[0] ** 2
    return points


def grow(body: gm.Body, head: Head, style: HairStyle, scalp: np.ndarray, surface_points: np.ndarray,
         surface_normals: np.ndarray, rng: np.random.Generator) -> Strands:
    """The style's strands rooted in the ``scalp`` quads of ``body``, resting on the given surface
    (skin and garments, outward normals)."""
    if not scalp.any():
        return Strands.none(style.points)
    roots, normals, nearest = _roots(body, lambda p, margin: on_scalp(head, style, p, margin), body.quads[scalp],
                                     style.strands, rng)
    surface = gm.Surface(surface_points, surface_normals)
    cut_z = body.z(style.cut) if style.cut else None
    path, count = _grow_paths(style, head, surface, roots, normals, rng, cut_z)
    points = _resample(path, count, style.points)
    if style.tail == "bun":
        points = _coiled(points, head, rng)
    points = _shaped(style, points, head.centre, rng)
    points[:, 1:] = surface.outside(points[:, 1:].reshape(-1, 3), np.full(points[:, 1:, 0].size, ROOT_LIFT_M),
                                    passes=3).reshape(points[:, 1:].shape)
    t = np.linspace(0.0, 1.0, style.points)
    widths = style.width_m * rng.uniform(0.7, 1.3, (len(points), 1)) * (1.0 - 0.65 * t)[None, :]
    return Strands(points, nearest, widths)


BROW_STRANDS = 300  # a side
BROW_SPAN_M = (0.008, 0.06)  # from the face's middle, inner to outer end, for a cranium of BROW_RADIUS_M
BROW_RADIUS_M = 0.083
BROW_LOW_M, BROW_ARCH_M, BROW_THICK_M = 0.011, 0.006, (0.009, 0.004)  # above the eyes; thick inside, thin outside
BROW_LENGTH_M, BROW_WIDTH_M = 0.008, 0.00025


def brows(body: gm.Body, head: Head, rng: np.random.Generator) -> Strands:
    """Eyebrows: short strands in an arch above each eye, thick at the inner end, combed outwards
    and a little up; rooted in the skin the face's brow units move."""
    verts = body.shape.vertices
    base = hb.load_base_mesh().vertex_groups
    eye = np.array([verts[base[g]].mean(axis=0) for g in ("joint-l-eye", "joint-r-eye")])
    k = head.radius / BROW_RADIUS_M

    def inside(points, margin_deg):
        across = (np.abs(points[:, 1] - head.centre[1]) / k - BROW_SPAN_M[0]) / (BROW_SPAN_M[1] - BROW_SPAN_M[0])
        low = eye[0, 2] + k * (BROW_LOW_M + BROW_ARCH_M * np.sin(np.pi * np.clip(across, 0, 1) ** 0.8))
        thick = k * np.interp(across, [0, 1], BROW_THICK_M) * (1.0 + margin_deg / 20.0)
        return (across >= 0) & (across <= 1) & (points[:, 2] > low) & (points[:, 2] < low + thick) & \
            (points[:, 0] > eye[:, 0].min() - 0.015 * k)

    face = body.quads[inside(verts[body.quads].mean(axis=1), np.full(len(body.quads), 20.0))]
    if not len(face):
        return Strands.none(3)
    roots, normals, nearest = _roots(body, inside, face, 2 * BROW_STRANDS, rng)
    outwards = np.column_stack([np.zeros(len(roots)), np.sign(roots[:, 1] - head.centre[1]),
                                0.35 * np.ones(len(roots))])
    return _short_strands(roots, normals, nearest, outwards, 0.15, 0.3, BROW_LENGTH_M * k, 0.7, BROW_WIDTH_M, rng)


def _short_strands(roots, normals, nearest, comb, lift: float, bend: float, length_m: float, shortest: float,
                   width_m: float, rng: np.random.Generator) -> Strands:
    """Strands of three points: out along ``comb`` (laid on the skin, raised by ``lift``), then
    bent ``bend`` back towards it; each ``shortest``-1.2 times ``length_m`` long, tapering."""
    along = _unit(_tangential(comb, normals) + lift * normals)
    length = length_m * rng.uniform(shortest, 1.2, len(roots))[:, None]
    middle = roots + 0.5 * length * along
    tip = middle + 0.5 * length * _unit(along - bend * normals)
    widths = width_m * np.array([1.0, 0.8, 0.4])[None, :] * rng.uniform(0.8, 1.2, (len(roots), 1))
    return Strands(np.stack([roots, middle, tip], axis=1), nearest, widths)


# Facial hair of a share of men (``FACIAL_HAIR``, by kind: how many strands, how long, how wide).
FACIAL_HAIR = {"none": 0.6, "stubble": 0.2, "moustache": 0.05, "beard": 0.15}
FACIAL_STRANDS = {"stubble": (4000, 0.0018, 0.0003), "moustache": (700, 0.011, 0.0005), "beard": (3500, 0.018, 0.0006)}
# The beard's upper edge (m above the mouth, by azimuth from the front), the lips it leaves bare (half width, below
# and above the mouth), for a cranium of BROW_RADIUS_M.
BEARD_AZIMUTH, BEARD_TOP_M = (0.0, 25.0, 45.0, 70.0, 95.0), (0.016, 0.02, 0.03, 0.045, 0.055)
LIPS_M = (0.027, 0.009, 0.008)
MOUSTACHE_M = (0.03, 0.02)  # half width, top above the mouth


def facial_hair(body: gm.Body, head: Head, kind: str, rng: np.random.Generator) -> Strands:
    """Stubble, a moustache or a beard: short strands on the jaw, chin, cheeks and upper lip (the
    moustache only on the lip), combed down; rooted in the skin the mouth's units move."""
    if kind == "none":
        return Strands.none(3)
    verts = body.shape.vertices
    base = hb.load_base_mesh().vertex_groups
    teeth = np.concatenate([verts[base[g]] for g in ("helper-upper-teeth", "helper-lower-teeth")])
    mouth = np.array([teeth[:, 0].max(), head.centre[1], teeth[:, 2].mean()])
    k = head.radius / BROW_RADIUS_M
    head_bone = body.shape.skeleton.index("Head")
    skin = body.shape.weights[:, head_bone]

    def inside(points, margin_deg):
        azimuth = np.abs(head.angles(points)[0])
        rel_z, rel_y = points[:, 2] - mouth[2], np.abs(points[:, 1] - mouth[1])
        lips = (rel_y < LIPS_M[0] * k) & (rel_z > -LIPS_M[1] * k) & (rel_z < LIPS_M[2] * k)
        if kind == "moustache":
            area = (rel_y < MOUSTACHE_M[0] * k) & (rel_z < MOUSTACHE_M[1] * k) & (rel_z > 0)
        else:
            top = np.interp(azimuth, BEARD_AZIMUTH, BEARD_TOP_M) * k * (1.0 - margin_deg / 40.0)
            area = (azimuth < BEARD_AZIMUTH[-1]) & (rel_z < top) & (points[:, 2] > body.z("Neck1") - 0.02 * k)
        return area & ~lips & (points[:, 0] > head.centre[0] - 0.2 * head.radius)

    on_head = skin[body.quads].min(axis=1) > 0.3
    quads = body.quads[on_head & inside(verts[body.quads].mean(axis=1), np.full(len(body.quads), -20.0))]
    count, length_m, width_m = FACIAL_STRANDS[kind]
    roots, normals, nearest = _roots(body, inside, quads, count, rng)
    down = np.tile([0.3, 0.0, -1.0], (len(roots), 1))
    return _short_strands(roots, normals, nearest, down, 0.35, 0.25, length_m * k, 0.6, width_m, rng)


NAPE_BLEND_M = 0.12  # below the top of the neck, hair follows the shoulders and back more than the head, over this
NAPE_SHARE = 0.8  # at most this much


def strand_weights(strands: Strands, body: gm.Body) -> np.ndarray:
    """(N*P*2, B) skin weights of the ribbons' vertices: their root's, and below the neck blended
    towards those of the skin each point rests over."""
    weights = body.shape.weights
    points = strands.points.reshape(-1, 3)
    skin = np.unique(body.quads)
    under = skin[cKDTree(body.shape.vertices[skin]).query(points, workers=1)[1]]
    share = NAPE_SHARE * np.clip((body.z("Neck1") - points[:, 2]) / NAPE_BLEND_M, 0.0, 1.0)[:, None]
    root = np.repeat(weights[strands.root_vertex], strands.points.shape[1], axis=0)
    return np.repeat((1.0 - share) * root + share * weights[under], 2, axis=0)


SWING_FREEDOM = 0.35  # of a long strand's tip (cloth's freedom: up to this share of its swing reach)
SWING_FROM = 0.25  # of the strand's points: the part nearer the root follows the head


def strand_freedom(strands: Strands, style: HairStyle) -> np.ndarray:
    """(N*P*2,) how far each ribbon vertex may swing about where the skinning puts it (``cloth``):
    long, cut and tied hair swings from a quarter of the way down, short cuts follow the head."""
    points = strands.points.shape[1]
    along = np.clip((np.linspace(0.0, 1.0, points) - SWING_FROM) / (1.0 - SWING_FROM), 0.0, 1.0) ** 1.5
    swings = style.cut is not None or style.tail == "ponytail"
    share = np.tile(np.repeat(SWING_FREEDOM * along, 2), strands.count)
    return share if swings else np.zeros_like(share)


def _coiled(points: np.ndarray, head: Head, rng: np.random.Generator) -> np.ndarray:
    """A bun: past the knot, each strand winds round a ball on the crown's back."""
    knot = _gather_point(head, "bun")
    centre = knot + _unit(knot - head.centre) * 0.03
    radius = rng.uniform(0.022, 0.034, len(points))
    out = points.copy()
    dist = np.linalg.norm(points - knot, axis=2)
    tied = dist.argmin(axis=1)  # where a strand comes nearest the knot, it is tied there
    axis = _unit(knot - head.centre)
    e1 = _unit(np.cross(axis, [0.0, 1.0, 0.0]))
    e2 = np.cross(axis, e1)
    for i in range(len(points)):
        rest = points.shape[1] - tied[i]
        if rest < 2:
            continue
        turn = rng.uniform(0, 2 * np.pi) + np.linspace(0.0, rng.uniform(2.5, 4.5) * np.pi, rest)
        tilt = rng.uniform(-1.2, 1.2) + np.linspace(0.0, rng.uniform(-0.8, 0.8), rest)
        ring = (np.cos(turn)[:, None] * e1 + np.sin(turn)[:, None] * e2) * np.cos(tilt)[:, None] \
            + np.sin(tilt)[:, None] * axis
        out[i, tied[i]:] = centre + radius[i] * ring
    return out


def ribbons(strands: Strands, head_centre: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each strand as a ribbon lying flat on the head (two vertices a point): vertices (N*P*2, 3),
    triangles facing out, and texture coordinates per face corner (u root to tip, v the strand's own)."""
    pts, widths = strands.points, strands.widths
    n, p, _ = pts.shape
    side = _sideways(pts, head_centre) * (0.5 * widths)[..., None]
    vertices = np.stack([pts + side, pts - side], axis=2).reshape(-1, 3)  # (n, p, 2) order
    base = (np.arange(n) * 2 * p)[:, None] + 2 * np.arange(p - 1)[None, :]
    left, right, left2, right2 = base, base + 1, base + 2, base + 3
    faces = np.concatenate([np.stack([left, left2, right], -1), np.stack([right, left2, right2], -1)], axis=1)
    u = np.linspace(0.0, 1.0, p)
    v = (np.arange(n) * 0.61803398875) % 1.0
    corner_u = np.concatenate([np.stack([u[:-1], u[1:], u[:-1]], -1), np.stack([u[:-1], u[1:], u[1:]], -1)])
    corner_uv = np.stack([np.broadcast_to(corner_u, (n, *corner_u.shape)),
                          np.broadcast_to(v[:, None, None], (n, *corner_u.shape))], axis=-1)
    return vertices, faces.reshape(-1, 3), corner_uv.reshape(-1, 3, 2)
