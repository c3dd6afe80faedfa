"""Lived-in interiors (issue 20): decor and clutter rest on what holds them, nothing
intersects, doors and windows stay clear, and a scene name brings its own look and cast.
Checked on the assembled meshes (no render), over every scene at 3 seeds."""

from dataclasses import replace

import numpy as np
import pytest

from helpers import furnished_scenes

from dr_render.assembly import assemble, meshes
from dr_render.assembly.rooms.room import WALL_THICKNESS_M
from dr_render.spec import load_spec

SHELL = ("floor", "ceiling", "wall", "window", "door")
TOL = 0.01  # m: boxes may touch, not cut into each other


def _box(obj) -> np.ndarray:
    v = obj.mesh.vertices
    return np.concatenate([v.min(axis=0), v.max(axis=0)])


def _cut(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(np.minimum(a[3:], b[3:]) - np.maximum(a[:3], b[:3]) > TOL))


def _support_name(obj_name: str) -> str | None:
    """``prop_on_<support>_<k>`` (or books_on_, cushion_on_) -> ``<support>``."""
    for prefix in ("prop_on_", "books_on_", "cushion_on_", "throw_on_"):
        if obj_name.startswith(prefix):
            return obj_name[len(prefix):].rsplit("_", 1)[0]
    return None


@pytest.fixture(scope="module", params=[0, 1, 2])
def scenes(request):
    return furnished_scenes(request.param)


def test_nothing_intersects_and_everything_rests_on_what_holds_it(scenes):
    for scene in scenes:
        where = f"{scene.name} seed {scene.seed}"
        things = [o for o in scene.objects if o.category not in SHELL]
        boxes = {o.name: _box(o) for o in things}
        height = scene.room_bounds[1][2]
        walls = [p for p in scene.reference_planes if abs(p.normal[2]) < 0.5]
        lo_room, hi_room = np.array(scene.room_bounds[0]), np.array(scene.room_bounds[1])
        for i, a in enumerate(things):
            box = boxes[a.name]
            assert (box[:3] >= lo_room - 1e-6).all() and (box[3:] <= hi_room + 1e-6).all(), f"{where}: {a.name} outside"
            support = _support_name(a.name)
            for b in things[i + 1:]:
                if support == b.name or _support_name(b.name) == a.name:
                    continue
                assert not _cut(box, boxes[b.name]), f"{where}: {a.name} and {b.name} intersect"
            if a.category == "books":  # a book standing on one of its shelf's boards
                holder = boxes[support]
                assert (box[:2] >= holder[:2] - 1e-6).all() and (box[3:5] <= holder[3:5] + 1e-6).all(), \
                    f"{where}: {a.name} sticks out of {support}"
                assert holder[2] - 1e-6 <= box[2] <= holder[5] + 1e-6, f"{where}: {a.name} is not on {support}"
            elif support is not None:  # on its support's top, inside its footprint
                top = boxes[support]
                assert box[2] <= top[5] + 1e-6 and box[2] > 0.2, f"{where}: {a.name} floats above {support}"
                assert (box[:2] >= top[:2] - 1e-6).all() and (box[3:5] <= top[3:5] + 1e-6).all(), \
                    f"{where}: {a.name} overhangs {support}"
            elif a.category == "light_fixture":
                assert abs(box[5] - height) < 1e-6 and box[2] >= 2.05 - 1e-6, f"{where}: {a.name} not on the ceiling"
            elif a.category in ("picture", "mirror", "wall_decor", "wall_shelf", "wall_fitting", "radiator", "notice_board"):
                gaps = [min(abs(box[:3] @ np.abs(p.normal) - off), abs(box[3:] @ np.abs(p.normal) - off))
                        for p in walls for off in (p.offset_m, p.offset_m + WALL_THICKNESS_M)]  # or the shared wall's far face
                reach = 0.05 if a.category == "radiator" else 0.02  # radiators stand 4 cm off the wall
                assert min(gaps) < reach, f"{where}: {a.name} is not on a wall"
            else:  # furniture, curtains and clutter stand on the floor
                assert box[2] < 0.03, f"{where}: {a.name} does not reach the floor ({box[2]:.3f} m)"


NEAR_M = 0.02  # triangles farther than this from a thing's points cannot be within the tolerances below


class _Surface:
    """A support's mesh, asked for the distance from points to its nearest triangle (trimesh's
    closest points) among the triangles whose boxes come within ``NEAR_M`` of the points' box:
    the answer is exact up to NEAR_M and "farther" (inf) beyond it, and trimesh's own search
    over a whole 20k-triangle support was most of the interiors tests' time."""

    def __init__(self, mesh):
        self.vertices, self.faces = mesh.vertices, mesh.faces
        corners = mesh.vertices[mesh.faces]
        self.lo, self.hi = corners.min(axis=1), corners.max(axis=1)

    def distances(self, points: np.ndarray) -> np.ndarray:
        import trimesh

        near = ((self.hi >= points.min(axis=0) - NEAR_M) & (self.lo <= points.max(axis=0) + NEAR_M)).all(axis=1)
        if not near.any():
            return np.full(len(points), np.inf)
        local = trimesh.Trimesh(self.vertices, self.faces[near], process=False)
        return trimesh.proximity.closest_point(local, points)[1]


def _rest_gaps(thing, surface: _Surface) -> np.ndarray:
    """How far each of the thing's lowest vertices (within 2 mm of its bottom) lies from the
    support's ``surface``."""
    v = thing.mesh.vertices
    return surface.distances(v[v[:, 2] < v[:, 2].min() + 0.002])


def _cushion_contact(cushion, surface: _Surface, seat_points) -> tuple[float, int]:
    """How near the cushion comes to the seat's ``surface``, and how many of the seat's surface
    points lie inside the cushion (the ellipsoid its box holds, shrunk 5%)."""
    v = cushion.mesh.vertices
    centre, radii = (v.min(axis=0) + v.max(axis=0)) / 2, 0.95 * np.ptp(v, axis=0) / 2
    inside = (((seat_points - centre) / radii) ** 2).sum(axis=1) < 1.0
    return float(surface.distances(v).min()), int(inside.sum())


def test_things_rest_on_their_supports_surface_not_on_its_box(scenes):
    """Every prop and throw stands on its support's mesh, not just inside its box: most of
    its lowest points lie within 1 cm of the support's surface (a tap or a rim that reached above
    a counter once left props 7-53 cm in the air). A cushion touches its seat (within 1.5 cm)
    without cutting into it (cushions set at a fixed seat height hovered or sank 2-4 cm)."""
    for scene in scenes:
        objects = {o.name: o for o in scene.objects}
        held: dict[str, list] = {}
        for o in scene.objects:  # books on their boards: test_catalogue_bookcases_hold_books_...
            if _support_name(o.name) in objects and o.category != "books":
                held.setdefault(_support_name(o.name), []).append(o)
        for name, things in held.items():
            support = objects[name]
            surface = _Surface(support.mesh)
            points = meshes.surface_points(support.mesh, 0.01) if any(o.category == "cushion" for o in things) else None
            for o in things:
                where = f"{scene.name} seed {scene.seed}: {o.name} on {name}"
                if o.category == "cushion":
                    touch, cut = _cushion_contact(o, surface, points)
                    assert touch < 0.015 and cut == 0, f"{where}: {touch:.3f} m from it, {cut} of its points inside"
                    continue
                gaps = _rest_gaps(o, surface)
                resting = np.mean(gaps < 0.01)
                assert resting >= 0.5, f"{where}: {resting:.0%} of its lowest points rest on it " \
                                       f"(median gap {np.median(gaps):.3f} m)"


def test_an_ellipsoid_has_the_semi_axes_it_is_given():
    ball = meshes.uv_sphere([1.0, 2.0, 3.0], [0.3, 0.1, 0.2], n_rings=30, n_sides=40)
    assert np.allclose(np.ptp(ball.vertices, axis=0), [0.6, 0.2, 0.4], rtol=0.01)
    assert np.allclose((ball.vertices.min(axis=0) + ball.vertices.max(axis=0)) / 2, [1.0, 2.0, 3.0])


def test_doors_and_doorways_stay_clear(scenes):
    for scene in scenes:
        doors = [o for o in scene.objects if o.category == "door"]
        things = [o for o in scene.objects if o.category not in SHELL]
        for door in doors:
            d = _box(door)
            inward = np.zeros(6)
            thin = int(np.argmin(d[3:5] - d[:2]))  # the door's thin horizontal axis points into the room
            inward[[thin, thin + 3]] = (-0.8, 0.8)
            clear = d + inward
            for obj in things:
                assert not _cut(clear, _box(obj)), f"{scene.name} seed {scene.seed}: {obj.name} blocks {door.name}"


def test_rooms_hold_decor_and_clutter_of_many_kinds(scenes):
    counts = [len(s.objects) for s in scenes]
    for scene in scenes:
        kinds = {o.category for o in scene.objects}
        assert "prop" in kinds and kinds & {"picture", "wall_decor", "wall_shelf"}, f"{scene.name}: {sorted(kinds)}"
    for kinds in ({"picture"}, {"light_fixture"}, {"curtain"}, {"clutter"}, {"books"}, {"cushion", "throw"}):
        assert np.mean([any(o.category in kinds for o in s.objects) for s in scenes]) >= 0.5, kinds
    assert np.median(counts) >= 70, counts
    licences = {a.licence for s in scenes for a in s.assets}
    assert all(licences), "every asset names its licence"


def test_catalogue_bookcases_hold_books_clear_of_their_uprights_and_on_their_boards():
    """Every catalogue shelf, filled: each book is clear of the model's surface (its triangles,
    densely sampled) and stands on an up-facing triangle of the model just beneath it."""
    from dr_render.assembly.rooms.catalog import entries_for
    from dr_render.assembly.rooms.furniture import catalog_piece, filled_shelf

    rng, filled = np.random.default_rng(3), 0
    for k, entry in enumerate(entries_for("shelf")):
        piece = filled_shelf(catalog_piece("shelf", entry, f"shelf_{k}", rng), rng)
        tri = piece.mesh.vertices[piece.mesh.faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        up = tri[normal[:, 2] > 0.95 * np.linalg.norm(normal, axis=1)]
        up_z, up_lo, up_hi = up[:, :, 2].mean(axis=1), up.min(axis=1)[:, :2], up.max(axis=1)[:, :2]
        weights = np.random.default_rng(0).dirichlet(np.ones(3), 40)  # random points on every triangle
        points = np.concatenate([np.einsum("kc,tcd->tkd", weights, tri).reshape(-1, 3), piece.mesh.vertices])
        for row in piece.contents:
            for b in range(len(row.mesh.faces) // 12):  # the row's books, 8 vertices each
                v = row.mesh.vertices[8 * b:8 * b + 8]
                lo, hi = v.min(axis=0) + [0.0, 0.0, 0.004], v.max(axis=0)
                inside = np.all((points > lo) & (points < hi), axis=1)
                assert not inside.any(), f"{entry.name}: a book cuts the model at {points[inside][0]}"
                centre = (lo[:2] + hi[:2]) / 2
                below = (np.abs(up_z - lo[2] + 0.004) < 0.005) & np.all((up_lo <= centre) & (centre <= up_hi), axis=1)
                assert below.any(), f"{entry.name}: a book at {centre} stands on nothing"
            filled += 1
    assert filled >= len(entries_for("shelf")), "most catalogue shelves get rows of books"


def test_floors_and_walls_show_catalogue_textures_at_their_true_size(scenes):
    from dr_render.assembly.rooms.catalog import load_textures

    if not load_textures():
        pytest.fail("no Sweet Home 3D textures: install.sh installs Debian's sweethome3d")
    by_name: dict[tuple[str, str], list] = {}  # several textures share a name ("Stone")
    for t in load_textures():
        by_name.setdefault((t.category, t.name), []).append(t)
    category = {"floor": "Floor", "wall_paint": "Wall", "feature_wall": "Wall"}
    textured = [s for s in scenes if s.params["room"]["textures"]]
    assert len(textured) >= len(scenes) // 3, "most wood and tile floors are textured"
    for scene in textured:
        for material, name in scene.params["room"]["textures"].items():
            member = scene.materials[material].texture.member
            assert member in [e.member for e in by_name[category[material], name]], (material, name, member)
            assert any(a.source.endswith(member) and a.licence for a in scene.assets), name
        if "floor" in scene.params["room"]["textures"]:
            floor = next(o for o in scene.objects if o.name == "floor")
            v, uv = floor.mesh.vertices, floor.mesh.uv
            i, j = np.argmin(v[:, 0] + v[:, 1]), np.argmax(v[:, 0] + v[:, 1])  # opposite corners
            repeats = (uv[j] - uv[i]) / (v[j, :2] - v[i, :2])
            size = next(e.size_m for e in by_name["Floor", scene.params["room"]["textures"]["floor"]]
                        if e.member == scene.materials["floor"].texture.member)
            assert np.allclose(repeats, 1.0 / np.asarray(size)), (scene.name, repeats, size)


def test_one_seed_gives_each_scene_its_own_look_and_cast():
    a = assemble(replace(load_spec("room_0"), animal_share=0.0), 7, 2, 30.0)
    b = assemble(replace(load_spec("room_2"), animal_share=0.0), 7, 2, 30.0)
    assert a.materials["wall_paint"].base_color != b.materials["wall_paint"].base_color
    first = lambda scene: scene.params["actors"][0]  # noqa: E731
    assert first(a) != first(b)
    again = assemble(replace(load_spec("room_0"), animal_share=0.0), 7, 2, 30.0)
    assert first(again) == first(a)


@pytest.mark.render
def test_a_catalogue_texture_and_a_procedural_picture_reach_the_image(tmp_path):
    """A generated picture hung on the wall and a textured catalogue prop in front of the camera
    both show up in the instance ids, and the picture's colour fields differ from each other."""
    from helpers import TINY, fixed_camera, wall_scene

    from dr_render.assembly.rooms.catalog import entries_for
    from dr_render.assembly.rooms.decor import picture
    from dr_render.assembly.rooms.furniture import catalog_piece
    from dr_render.assembly.types import StaticObject
    from dr_render.cameras import Intrinsics
    from dr_render.pipeline import SequencePlan, render_sequence
    from dr_render.io.sequence import Sequence

    rng = np.random.default_rng(3)
    art = picture(rng, "art", 0.9, 0.9)
    art_vertices = art.mesh.vertices @ np.diag([-1.0, -1.0, 1.0]) + [-0.45, 2.0 - 0.03, -0.45]  # faces the camera
    textured = next(p for p in (catalog_piece("prop", e, f"item_{i}", rng) for i, e in enumerate(entries_for("prop_cabinet")))
                    if any(m.kind == "image" for m in p.materials) and max(p.size) > 0.2)
    scale = 0.5 / max(textured.size)
    item_vertices = textured.mesh.vertices @ np.diag([-scale, -scale, scale]) + [0.35, 1.2, -0.25]
    base = wall_scene(2.0)
    objects = base.objects + (StaticObject("art", "picture", 2, replace(art.mesh, vertices=art_vertices), art.roles),
                              StaticObject("item", "prop", 3, replace(textured.mesh, vertices=item_vertices),
                                           textured.roles))
    materials = {**base.materials, **{m.name: m for m in art.materials + textured.materials}}
    scene = replace(base, objects=objects, materials=materials)
    render_sequence(SequencePlan(scene, fixed_camera(Intrinsics.from_hfov(64, 48, 90.0)), {}), replace(TINY, n_frames=1),
                    tmp_path / "seq", progress=False)
    seq = Sequence(tmp_path / "seq")
    ids, rgb = seq.load("left", "instance", 0), seq.load("left", "rgb_exr", 0)
    assert (ids == 2).sum() > 30 and (ids == 3).sum() > 10, np.unique(ids, return_counts=True)
    colours = rgb[ids == 2]
    assert colours.std(axis=0).max() > 0.03, "the picture's colour fields all look alike"


@pytest.mark.render
@pytest.mark.parametrize("colour", [(0.75, 0.7, 0.62), (0.35, 0.4, 0.45)])
def test_a_plastered_wall_a_few_metres_off_keeps_its_texture_at_the_preview_pixel_size(tmp_path, colour):
    """A room's painted plaster 3.5 m away, at 1.5 cm a pixel (a wall at the preview's 320x180):
    more than 46% of its pixels pass issue 20's gradient bar. Its 3 cm grain alone blurs to 40%
    there; the 10 cm strokes bring it to 51%."""
    from helpers import TINY, fixed_camera, wall_scene

    from dr_render.assembly.types import Material
    from dr_render.cameras import Intrinsics
    from dr_render.pipeline import SequencePlan, render_sequence
    from dr_render.io.sequence import Sequence
    from dr_render.validate import textured

    plaster = Material("grey", "plaster", colour, tuple(0.9 * c for c in colour), 0.8, 0.5)  # as room.py's wall_paint
    base = wall_scene(3.5)
    intrinsics = Intrinsics.from_hfov(96, 72, 23.0)
    assert 3.5 / intrinsics.fx == pytest.approx(0.015, rel=0.05)
    scene = replace(base, materials={**base.materials, "grey": plaster})
    render_sequence(SequencePlan(scene, fixed_camera(intrinsics), {}), replace(TINY, n_frames=1, width=96, height=72),
                    tmp_path / "seq", progress=False)
    share = textured(Sequence(tmp_path / "seq").load("left", "rgb_png", 0))[4:-4, 4:-4].mean()
    assert share > 0.46, share


def _pane_at_2m(scene, tmp_path, size=(64, 48)):
    """``scene`` rendered from the origin looking along +y (``size``, two frames), with instance 2
    a pane at y = 2 m filling the centre: its pixels there carry the pane's own id, depth and
    disparity (first surface). The sequence and the centre's mean colour."""
    from helpers import TINY, fixed_camera

    from dr_render.cameras import Intrinsics
    from dr_render.pipeline import SequencePlan, render_sequence
    from dr_render.io.sequence import Sequence

    width, height = size
    render_sequence(SequencePlan(scene, fixed_camera(Intrinsics.from_hfov(width, height, 90.0), 2), {}),
                    replace(TINY, n_frames=2, width=width, height=height), tmp_path / "seq", progress=False)
    seq = Sequence(tmp_path / "seq")
    ids, depth, rgb = seq.load("left", "instance", 0), seq.load("left", "depth", 0), seq.load("left", "rgb_exr", 0)
    centre = (slice(height // 2 - 2, height // 2 + 2), slice(width // 2 - 2, width // 2 + 2))
    assert (ids[centre] == 2).all() and np.allclose(depth[centre], 2.0, atol=1e-3), depth[centre]
    assert np.allclose(seq.load("left", "disparity", 0)[centre], seq.K[0, 0] * seq.baseline_m / 2.0, rtol=1e-3)
    return seq, rgb[centre].reshape(-1, 3).mean(axis=0)


@pytest.mark.render
def test_a_mirror_carries_its_own_ground_truth_and_shows_the_reflection(tmp_path, monkeypatch):
    """A framed mirror 2 m in front of the camera reflects a red ball behind the camera: the
    pixels show red (a real reflection) while depth, disparity and ids are the pane's own (first
    surface, as Replica's mirrors); validate's stereo photometry leaves the mirror out."""
    from helpers import RED, wall_scene

    from dr_render import validate
    from dr_render.assembly import meshes
    from dr_render.assembly.rooms.decor import mirror
    from dr_render.assembly.rooms.furniture import moved
    from dr_render.assembly.types import Light, StaticObject

    pane = moved(mirror(np.random.default_rng(0), "mirror", 1.2, 1.2), 2, (0.0, 2.009, -0.6))  # pane face at y = 2
    ball = meshes.uv_sphere([0.0, -1.5, 0.0], [0.5] * 3, n_rings=24, n_sides=32)
    base = wall_scene(3.0, n_frames=2)
    objects = base.objects + (StaticObject("mirror", "mirror", 2, pane.mesh, pane.roles),
                              StaticObject("ball", "prop", 3, ball, ("red",)))
    lamp = Light("key", "POINT", (0.8, -0.5, 1.0), 0.1, 200.0)  # off the mirror's axis: its reflection is off-centre
    scene = replace(base, objects=objects, lights=(lamp,),
                    materials={**base.materials, "red": RED, **{m.name: m for m in pane.materials}})
    # At 128x96 the reflection (its virtual image 5.5 m away) is 2 px of disparity off the pane's.
    seq, red = _pane_at_2m(scene, tmp_path, (128, 96))
    assert red[0] > 2 * red[1], f"the mirror does not reflect the ball: {red}"
    assert all(r.passed for r in validate.check_stereo(seq)), validate.format_table(validate.check_stereo(seq))
    monkeypatch.setattr(validate, "_view_dependent_ids", lambda _: [])  # judged as a matte surface, the reflection fails
    assert not all(r.passed for r in validate.check_stereo(seq) if r.metric.startswith("photometric"))


@pytest.mark.render
def test_glass_carries_its_own_ground_truth_and_shows_what_lies_behind(tmp_path):
    """A pane of catalogue-style glass 2 m in front of the camera, a red ball behind it: the
    pixels show red through the glass while depth and ids are the pane's own (first surface),
    and the instance table marks the pane view-dependent so that photometry leaves it out."""
    from helpers import RED, wall_scene

    from dr_render import validate
    from dr_render.assembly import meshes
    from dr_render.assembly.types import Light, Material, StaticObject

    pane = meshes.box([-0.8, 2.0, -0.6], [0.8, 2.01, 0.6])
    glass = Material("clear", "glass", (0.95, 0.95, 0.95), (0.95, 0.95, 0.95), 0.02, transmission=0.9)
    ball = meshes.uv_sphere([0.0, 2.5, 0.0], [0.35] * 3, n_rings=24, n_sides=32)
    base = wall_scene(3.0, n_frames=2)
    objects = base.objects + (StaticObject("pane", "table", 2, pane, ("clear",)), StaticObject("ball", "prop", 3, ball, ("red",)))
    lamp = Light("key", "POINT", (0.5, 0.5, 1.0), 0.1, 200.0)
    scene = replace(base, objects=objects, lights=(lamp,), materials={**base.materials, "red": RED, "clear": glass})
    assert [r["view_dependent"] for r in scene.instance_table() if r["id"] in (2, 3)] == [True, False]
    seq, red = _pane_at_2m(scene, tmp_path)
    assert red[0] > 2 * red[1], f"the ball does not show through the glass: {red}"
    assert 2 in validate._view_dependent_ids(seq)
