"""Strand hair: styles across casts, strand counts, where strands grow and rest (outside the skin
and the garments, off the face), what each style's length means, bit-for-bit growth, the record,
and Cycles' flow on the strands against their projected vertices."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dr_render.assembly.people import clothing, garments, hair, human_body


def _dressed(seed: int, style: str | None = None):
    rng = np.random.default_rng(seed)
    params = human_body.sample_shape_params(rng)
    outfit = clothing.sample_outfit(rng, params)
    if style is not None:
        outfit = replace(outfit, hair=style, cap=False)
    shape = human_body.build_shape(params)
    return shape, outfit, clothing.dress(shape, outfit)


@pytest.fixture(scope="module")
def styled():
    """Every style on a body of its own."""
    return {name: _dressed(k, name) for k, name in enumerate(hair.STYLES)}


def _strand_points(body, style: str) -> np.ndarray:
    """(N, P, 3) the strands' centre lines, from the ribbons' vertex pairs."""
    ribbon = body.mesh.vertices[np.unique(body.mesh.faces[body.mesh.face_material == clothing.SLOTS.index("strands")])]
    return ribbon.reshape(-1, hair.STYLES[style].points, 2, 3).mean(axis=2)


def test_casts_wear_at_least_ten_styles_and_every_head_of_hair_has_3000_strands(styled):
    drawn = set()
    for seed in range(60):
        rng = np.random.default_rng(seed)
        drawn.add(clothing.sample_outfit(rng, human_body.sample_shape_params(rng)).hair)
    assert len(drawn) >= 10, drawn
    for name, (_, _, body) in styled.items():
        strands = _strand_points(body, name)
        assert len(strands) >= 3000, name


def test_strands_rest_outside_the_skin_and_the_garments_and_off_the_face(styled):
    """Signed distance of every strand point past the root from the nearest skin or garment vertex
    along its normal: never more than 2 mm inside; and none in front of the eyes."""
    for name, (shape, outfit, body) in styled.items():
        surface = body.mesh.face_material != clothing.SLOTS.index("strands")
        short = np.isin(body.mesh.face_material, [clothing.SLOTS.index("lashes"), clothing.SLOTS.index("brows")])
        kept = np.unique(body.mesh.faces[surface & ~short])
        normals = human_body.vertex_normals(body.mesh.vertices, body.mesh.faces[surface])
        points = _strand_points(body, name)[:, 1:].reshape(-1, 3)
        _, nearest = cKDTree(body.mesh.vertices[kept]).query(points)
        depth = np.einsum("ij,ij->i", points - body.mesh.vertices[kept][nearest], normals[kept][nearest])
        assert np.quantile(depth, 0.001) > -0.002, (name, np.quantile(depth, 0.001))
        iris = body.mesh.vertices[np.unique(body.mesh.faces[body.mesh.face_material == clothing.SLOTS.index("iris")])]
        in_front = (points[:, 0] > iris[:, 0].min()) & (np.abs(points[:, 2] - iris[:, 2].mean()) < 0.015) & \
            (np.abs(points[:, 1]) < np.abs(iris[:, 1]).max())
        assert not in_front.any(), name


def test_each_style_has_the_length_its_name_says(styled):
    """Tips: a buzz's within 1.5 cm of its roots; a bob's above the shoulders and below the
    ears; long hair's past the shoulder blades; a ponytail's hanging below the knot; an afro
    standing off the head; a bald head's fringe below the crown."""
    def tips(name):
        return _strand_points(styled[name][2], name)

    def joint(name, bone):
        return styled[name][2].skeleton.heads[styled[name][2].skeleton.index(bone), 2]

    buzz = tips("buzz")
    assert np.linalg.norm(buzz[:, -1] - buzz[:, 0], axis=1).max() < 0.015
    bob = tips("bob")[:, -1, 2]
    assert joint("bob", "LeftShoulder") < np.median(bob) < joint("bob", "Head")
    assert np.median(tips("long straight")[:, -1, 2]) < joint("long straight", "LeftShoulder") - 0.08
    pony = tips("ponytail")
    assert np.median(pony[:, -1, 2]) < np.median(pony[:, 0, 2]) - 0.15
    afro_body = styled["afro"][2]
    head = hair.Head.of(garments.Body.of(styled["afro"][0]))
    lift = afro_body.skeleton.heads[0, 2] - styled["afro"][0].skeleton.heads[0, 2]
    afro = tips("afro")[:, -1] - [0.0, 0.0, lift]
    assert np.median(np.linalg.norm(afro - head.centre, axis=1)) > head.radius + 0.03
    bald = tips("bald")
    crown = bald[:, 0, 2].max()
    assert crown < joint("bald", "Head") + 0.12 and len(bald) >= 3000


def test_growth_repeats_bit_for_bit_and_another_seed_grows_other_strands():
    a, b = _dressed(3)[2], _dressed(3)[2]
    assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
    other_outfit = replace(_dressed(3)[1], hair_seed=_dressed(3)[1].hair_seed + 1)
    c = clothing.dress(_dressed(3)[0], other_outfit)
    strands = a.mesh.face_material == clothing.SLOTS.index("strands")
    assert not np.array_equal(a.mesh.vertices[a.mesh.faces[strands]], c.mesh.vertices[c.mesh.faces[strands]])


def test_long_hair_swings_about_its_skinned_place_and_short_hair_follows_the_head(styled):
    """Walking 2 s: long hair's tips lag and swing about where the skinning puts them (more than
    3 mm at the 90th percentile, never past their reach), its roots and a buzz stay put, bit for bit."""
    from dr_render.assembly import frame_times, locomotion
    from dr_render.assembly.actors import posed_vertices
    from dr_render.assembly.people import cloth, gait

    times = frame_times(60, 30.0)
    assert not styled["buzz"][2].freedom[styled["buzz"][2].garment < 0].any()
    body = styled["long straight"][2]
    show = locomotion.walk_only(body.skeleton, gait.sample_gait_style(np.random.default_rng(0)), 1.0, times, 30.0)
    moved = posed_vertices(body, show.rotations, show.root, 30.0)
    assert moved.tobytes() == posed_vertices(body, show.rotations, show.root, 30.0).tobytes()
    still = posed_vertices(replace(body, freedom=np.where(body.garment < 0, 0.0, body.freedom)), show.rotations,
                           show.root, 30.0)
    strands = np.unique(body.mesh.faces[body.mesh.face_material == clothing.SLOTS.index("strands")])
    tips, roots = strands[body.freedom[strands] >= 0.3], strands[body.freedom[strands] == 0]
    swing = np.linalg.norm(moved[15:] - still[15:], axis=2)
    assert np.percentile(swing[:, tips], 90) > 0.003
    assert swing[:, tips].max() <= cloth.MAX_SWING_M * hair.SWING_FREEDOM + 1e-9
    assert swing[:, roots].max() == 0.0


def test_everyone_has_eyebrows_above_the_eyes_that_the_brow_units_move(styled):
    for name in ("bald", "long wavy"):
        shape, _, body = styled[name]
        brows = np.unique(body.mesh.faces[body.mesh.face_material == clothing.SLOTS.index("brows")])
        iris = body.mesh.vertices[np.unique(body.mesh.faces[body.mesh.face_material == clothing.SLOTS.index("iris")])]
        above = brows[body.mesh.vertices[brows, 2] > iris[:, 2].max() + 0.008]
        for side in (1.0, -1.0):
            brow = above[np.sign(body.mesh.vertices[above, 1]) == side]
            assert len(brow) >= 6 * 200, (name, side, len(brow))
            assert np.ptp(body.mesh.vertices[brow, 1]) > 0.035  # an arch across the eye, not a tuft
        assert np.isin(above, body.face.vertices).mean() > 0.7  # most raised with the brows (the units spare the tails)


def test_brows_and_beards_take_the_hair_s_colour_a_shade_darker_and_lashes_stay_dark():
    """Grey or fair hair gives grey or fair brows (drawn-on black brows read as make-up), while the
    lashes stay dark."""
    for age, slots in ((0.3, {}), (0.95, {})):
        for seed in range(12):
            rng = np.random.default_rng(seed)
            params = {**human_body.sample_shape_params(rng), "age": age}
            materials = clothing.outfit_materials(rng, "p", params)
            slots[seed] = {m.name.split("_", 1)[1]: np.asarray(m.base_color) for m in materials}
            brows, strands, lashes = (slots[seed][k] for k in ("brows", "strands", "lashes"))
            assert np.allclose(brows, clothing.BROW_SHADE * strands)
            assert lashes.sum() <= max(brows.sum(), 0.05), (age, seed)
        assert age < 0.5 or any(s["brows"].mean() > 0.2 for s in slots.values())  # some grey brows


def test_some_people_dye_their_hair_and_keep_their_brows():
    dyed = []
    for seed in range(300):
        rng = np.random.default_rng(seed)
        params = human_body.sample_shape_params(rng)
        outfit = clothing.sample_outfit(rng, params)
        materials = {m.name.split("_", 1)[1]: m for m in clothing.outfit_materials(rng, "p", params, outfit)}
        if outfit.dye != "none":
            dyed.append(outfit.dye)
            assert materials["strands"].base_color == clothing.DYES[outfit.dye]
            assert not np.allclose(materials["brows"].base_color,
                                   clothing.BROW_SHADE * np.asarray(clothing.DYES[outfit.dye]))
    assert 0.05 < len(dyed) / 300 < 0.2, len(dyed)
    assert len(set(dyed)) >= 4, set(dyed)


def test_a_beard_grows_on_the_jaw_and_chin_and_leaves_the_lips_bare():
    shape, outfit, _ = _dressed(2, "short crop")
    plain = clothing.dress(shape, replace(outfit, facial_hair="none"))
    bearded = clothing.dress(shape, replace(outfit, facial_hair="beard"))
    brows = clothing.SLOTS.index("brows")
    extra = np.count_nonzero(bearded.mesh.face_material == brows) - np.count_nonzero(plain.mesh.face_material == brows)
    assert extra == 4 * hair.FACIAL_STRANDS["beard"][0]  # two triangles a segment, two segments a strand
    body = garments.Body.of(shape)
    beard = hair.facial_hair(body, hair.Head.of(body), "beard", np.random.default_rng(0)).points[:, 0]
    base = human_body.load_base_mesh().vertex_groups
    teeth = shape.vertices[np.concatenate([base["helper-upper-teeth"], base["helper-lower-teeth"]])]
    mouth_z = teeth[:, 2].mean()
    assert np.mean(beard[:, 2] < mouth_z) > 0.5  # more on the jaw and chin than up the cheeks
    lips = (np.abs(beard[:, 1]) < 0.02) & (np.abs(beard[:, 2] - mouth_z) < 0.004) & (beard[:, 0] > teeth[:, 0].max())
    assert not lips.any()


def test_hair_is_recorded_and_the_scalp_under_long_hair_takes_its_colour(styled):
    for name in ("long straight", "buzz"):
        shape, outfit, body = styled[name]
        materials = clothing.outfit_materials(np.random.default_rng(0), "p", shape.params, outfit)
        record = clothing.hair_record(body, materials)
        assert record["style"] == name and record["kind"] == "strands" and record["strands"] >= 3000
        assert all(0.0 <= c <= 1.0 for c in record["colour"])
        scalp = np.count_nonzero(body.mesh.face_material == clothing.SLOTS.index("hair"))
        assert (scalp > 200) == (name == "long straight"), (name, scalp)


def test_flow_on_strands_matches_their_projected_vertices(tmp_path):
    """A close-up of a long-haired person's head: Cycles' forward flow on the strands equals the
    motion of the strands' surface points projected from their vertices (the skinned-point
    oracle of the cloth test, on hair)."""
    from helpers import TINY, plan_cast, surface_flow

    from dr_render.cameras import Intrinsics, StereoCameraPath, look_at
    from dr_render.io.sequence import Sequence
    from dr_render.pipeline import render_sequence

    settings = replace(TINY, width=96, height=72, samples=4, n_frames=2)
    for seed in range(40):
        plan = plan_cast("room_0", seed, settings, 1, animal_share=0.0)
        record = plan.scene.params["actors"][0]
        if record["hair"]["style"] in ("long straight", "long wavy", "shoulder-length", "bob", "curly"):
            break
    actor = plan.scene.actors[0]
    strand_faces = np.flatnonzero(actor.rest.face_material == actor.materials.index(f"{actor.name}_strands"))
    strand_vertices = np.unique(actor.rest.faces[strand_faces])
    head = actor.vertex_frames[1][strand_vertices].mean(axis=0)
    ahead = actor.root_path[3] - actor.root_path[0]
    ahead = ahead / max(np.linalg.norm(ahead), 1e-6)
    eye = head + 0.7 * np.array([-ahead[1], ahead[0], 0.0]) + [0.0, 0.0, 0.1]  # from the side
    cams = np.stack([look_at(eye, head)] * (settings.n_frames + 2))
    path = StereoCameraPath(Intrinsics.from_hfov(96, 72, 30.0), 0.05, settings.fps, cams)
    render_sequence(replace(plan, path=path), settings, tmp_path, progress=False)
    seq = Sequence(tmp_path)
    checked = 0
    for view in ("left", "right"):
        found = surface_flow(seq, actor, strand_faces, view, 0)
        if found is not None:
            flow, oracle, _, _ = found
            assert len(flow) >= 50, len(flow)
            assert np.median(np.linalg.norm(flow - oracle, axis=1)) < 0.01, view
            checked += 1
    assert checked == 2
