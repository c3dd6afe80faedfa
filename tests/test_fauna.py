"""Artist-made animals (issue 21): 0 A.D.'s PMD, PSA and actor files read in place, skinned
as the formats say, walking with their own clips, recorded with source and licence; a missing
package or a damaged file gets one line."""

import struct
from dataclasses import replace

import numpy as np
import pytest

from dr_render.assembly import assemble
from dr_render.assembly.animals import artist, zeroad
from dr_render.assembly.animals import feet as paws
from dr_render.spec import SpecError, load_spec

LINE = np.stack([np.linspace(0.0, 200.0, 2000), np.zeros(2000)], axis=1)
TIMES = np.arange(-1, 301) / 30.0


def _state(t, axis, angle):
    """A bone state: translation t, rotation by ``angle`` about unit ``axis`` as x y z w."""
    s = np.sin(angle / 2)
    return [*t, *(np.asarray(axis) * s), np.cos(angle / 2)]


def _pmd(positions, bones, weights, faces, bind) -> bytes:
    """A PMD version 4 file with one UV set, written from the format's layout."""
    out = [b"PSMD", struct.pack("<3I", 4, 0, len(positions)), struct.pack("<I", 1)]
    for p, b, w in zip(positions, bones, weights):
        out.append(struct.pack("<3f3f2f4B4f", *p, 0, 1, 0, 0.5, 0.5, *b, *w))
    out.append(struct.pack("<I", len(faces)) + b"".join(struct.pack("<3H", *f) for f in faces))
    out.append(struct.pack("<I", len(bind)) + b"".join(struct.pack("<7f", *s) for s in bind))
    out.append(struct.pack("<I", 0))  # no prop points
    return b"".join(out)


def test_pmd_and_psa_read_and_skin_as_their_layout_says():
    bind = [_state((0, 0, 0), (0, 0, 1), 0.0), _state((0, 1, 0), (0, 0, 1), 0.0)]
    positions = [(1, 0, 0), (1, 1, 0), (0, 1, 0)]
    data = _pmd(positions, [(0, 255, 255, 255), (1, 255, 255, 255), (0, 1, 255, 255)],
                [(1, 0, 0, 0), (1, 0, 0, 0), (0.5, 0.5, 0, 0)], [(0, 1, 2)], bind)
    mesh = zeroad.read_pmd(data)
    assert np.allclose(mesh.positions, positions) and mesh.faces.tolist() == [[0, 1, 2]]
    assert mesh.weights[0].tolist() == [1, 0, 0, 0]  # unused slots weigh nothing
    # One frame: bone 1 turned a quarter about z (about its own head at y = 1), bone 0 still.
    frames = [bind[0], _state((0, 1, 0), (0, 0, 1), np.pi / 2)]
    psa = b"PSSA" + struct.pack("<3I", 1, 0, 4) + b"walk" + struct.pack("<fII", 40.0, 2, 1) + \
        b"".join(struct.pack("<7f", *s) for s in frames)
    clip = zeroad.read_psa(psa)
    assert clip.frame_s == pytest.approx(0.04) and clip.poses.shape == (1, 2, 4, 4)
    skinned = zeroad.skin(mesh, clip.poses)[0]
    assert np.allclose(skinned[0], (1, 0, 0))  # bone 0's: unmoved
    assert np.allclose(skinned[1], (0, 2, 0), atol=1e-6)  # (1, 1) about (0, 1) by +90 degrees
    assert np.allclose(skinned[2], (0, 1, 0), atol=1e-6)  # on the pivot: unmoved by either


@pytest.mark.parametrize("damage", ["magic", "truncated", "index"])
def test_a_damaged_model_gets_one_line(damage):
    bind = [_state((0, 0, 0), (0, 0, 1), 0.0)]
    data = _pmd([(0, 0, 0)] * 3, [(0, 255, 255, 255)] * 3, [(1, 0, 0, 0)] * 3, [(0, 1, 2)], bind)
    data = {"magic": b"XXXX" + data[4:], "truncated": data[:60],
            "index": _pmd([(0, 0, 0)] * 3, [(3, 255, 255, 255)] * 3, [(1, 0, 0, 0)] * 3, [(0, 1, 2)], bind)}[damage]
    with pytest.raises(zeroad.ZeroADError) as err:
        zeroad.read_pmd(data, "art/meshes/x.pmd")
    assert "art/meshes/x.pmd" in str(err.value) and "\n" not in str(err.value)


def _need_archive():
    if zeroad.archive_path() is None:
        pytest.fail("0 A.D.'s art is missing: install.sh installs Debian's 0ad-data")


@pytest.mark.parametrize("category", sorted(artist.SPECIES))
def test_every_artist_animal_keeps_its_shape_and_walks_with_its_feet_still(category):
    """The archive's walks skinned with our reading keep edge lengths (a wrong quaternion order
    tears the mesh; evening the strides stretches the legs a little), and carried at the clip's measured ground speed along a straight path the
    vertices touching the floor move far less than the body (a wrong facing or speed makes them
    skate)."""
    _need_archive()
    for species in artist.SPECIES[category]:
        p = artist.performer(species)
        mesh = zeroad.load_mesh(p.actor.mesh)
        skinned = zeroad.skin(mesh, zeroad.load_clip(p.actor.clips.get("walk", p.actor.clips.get("run"))).poses)
        edges = np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]])
        for rest, walk in ((mesh.positions, skinned), (p.rest, p.walk)):  # as read; as played, strides evened
            rest_len = np.linalg.norm(np.diff(rest[edges], axis=1)[:, 0], axis=1)
            walk_len = np.linalg.norm(np.diff(walk[:, edges], axis=2)[:, :, 0], axis=2)
            assert np.median(np.abs(walk_len - rest_len) / np.maximum(rest_len, 1e-9)) < 0.06, species.actor
        actor, materials, record, asset = _build(category, species)
        frames, h = actor.vertex_frames, record["height_m"]
        assert species.height_m[0] - 1e-6 <= h <= species.height_m[1] + 1e-6
        assert -1e-6 < frames[:, :, 2].min() < 0.005  # on the floor, not in it
        walking = np.ones(len(TIMES), bool)
        for a, b in record["stops_s"]:
            walking &= ~((TIMES > a - 0.05) & (TIMES < b + 0.05))
        slide = np.median(_sole_slides(actor, p, h, walking))
        assert slide < 0.1, f"{species.actor}: feet slide {slide:.2f} of a step"
        soles = frames[walking][:, p.feet.soles, 2]
        assert (np.percentile(soles, 10, axis=0) < 0.01 * h).all(), f"{species.actor}: feet float"
        assert asset.licence == "CC BY-SA 3.0" and "Wildfire Games" in asset.attribution
        assert all(m.texture.member.endswith(".dds") for m in materials) and record["source"] == "0ad"
        assert len(materials) == 1 + len(record["props"]) == int(actor.rest.face_material.max()) + 1


def _sole_slides(actor, performer, height, frames_in):
    """How far each sole moves over the floor from frame to frame while it rests on it (within
    1.5% of the height of the floor in two frames running) over the frames ``frames_in``, as a
    share of the body's own step that frame."""
    soles = actor.vertex_frames[:, performer.feet.soles]
    down = (soles[:, :, 2] < 0.015 * height) & frames_in[:, None]
    both = down[1:] & down[:-1]
    step = np.linalg.norm(np.diff(actor.root_path[:, :2], axis=0), axis=1)
    slide = np.linalg.norm(np.diff(soles[:, :, :2], axis=0), axis=2) / np.maximum(step, 1e-9)[:, None]
    return slide[both]


def test_without_planting_the_clips_feet_drift():
    """The check above can fail: 0 A.D.'s cow carried at its walk's ground speed but with its
    legs left as the clip has them slides its feet a third of a step a frame."""
    _need_archive()
    species = artist.SPECIES["cow"][0]
    original = artist.paws.plant
    artist.paws.plant = lambda vertices, *_, **__: vertices
    try:
        actor, _, record, _ = _build("cow", species)
    finally:
        artist.paws.plant = original
    walking = np.ones(len(TIMES), bool)
    for a, b in record["stops_s"]:
        walking &= ~((TIMES > a - 0.05) & (TIMES < b + 0.05))
    assert np.median(_sole_slides(actor, artist.performer(species), record["height_m"], walking)) > 0.2


def test_planting_holds_a_touching_sole_and_shears_only_the_leg():
    """A two-vertex leg (a sole, a hip at the leg's top) drifting forwards while its foot touches:
    the sole is held where it was in the middle of the touch, the hip keeps its path, the shear
    is carried across the swing and capped at MAX_SHEAR of the height."""
    n, h = 20, 1.0
    vertices = np.zeros((n, 2, 3))
    vertices[:, 0, 0] = 0.01 * np.arange(n)  # the sole drifts 1 cm a frame
    vertices[:, 1] = [0.0, 0.0, h]
    vertices[:, 1, 0] = 0.01 * np.arange(n)
    feet = paws.Feet(np.array([0]), np.array([[1.0, 0.0]]))
    touch = np.zeros((n, 1), bool)
    touch[2:9] = True  # middle frame 5
    planted = paws.plant(vertices, feet, touch, h)
    assert np.allclose(planted[2:9, 0, 0], 0.05) and np.allclose(planted[:, 0, 1:], 0.0)
    assert np.allclose(planted[:, 1], vertices[:, 1])
    assert np.allclose(planted[9:, 0, 0] - vertices[9:, 0, 0], 0.05 - 0.08)  # held after the last touch
    long = np.zeros((200, 2, 3))
    long[:, 0, 0] = 0.01 * np.arange(200)
    capped = paws.plant(long, feet, np.ones((200, 1), bool), h)
    assert np.abs(capped[:, 0, 0] - long[:, 0, 0]).max() == pytest.approx(paws.MAX_SHEAR * h)
    dipping = vertices.copy()
    dipping[3, 0, 2] = -0.02  # a toe in the floor
    assert paws.plant(dipping, feet, touch, h)[:, :, 2].min() >= 0.0


@pytest.mark.parametrize("category", sorted(c for c, options in artist.SPECIES.items() if options[0].trot))
def test_species_with_a_faster_clip_break_into_it_with_their_feet_still(category):
    """Over a few seeds some stretches between stops are trotted: the body moves at the trot's
    recorded speed there (measured on the root path), well above the walk's, and the trot's feet
    hold as the walk's do; the blends in and out stay clear of the stops."""
    _need_archive()
    species = artist.SPECIES[category][0]
    slides, trotted = [], 0
    for seed in range(12):
        actor, _, record, asset = _build(category, species, seed)
        assert record["trot_clip"] == species.trot and "trot" in asset.name
        assert record["trot_mps"] > 1.2 * record["speed_mps"]
        speed = np.linalg.norm(np.diff(actor.root_path[:, :2], axis=0), axis=1) * 30.0
        trotting = np.zeros(len(TIMES), bool)
        straight = (actor.root_path[:, 0] > 1.0) & (actor.root_path[:, 0] < LINE[-1, 0] - 1.0)  # not turning back
        for a, b in record["trots_s"]:
            assert all(b + 0.6 <= c or d + 0.6 <= a for c, d in record["stops_s"])
            inside = (TIMES > a + 0.65) & (TIMES < b - 0.65) & straight
            assert np.allclose(speed[inside[1:]], record["trot_mps"], rtol=0.01)
            trotting |= inside
            trotted += 1
        slides.append(_sole_slides(actor, artist.performer(species), record["height_m"], trotting))
    assert trotted >= 2
    slide = np.median(np.concatenate(slides))
    assert slide < 0.1, f"{species.actor}: feet slide {slide:.2f} of a step while trotting"


def test_a_hop_surges_and_lands_with_its_feet_still():
    """The rabbit hops: its body goes fast while it pushes off and flies and slow while it lands
    (the step per frame varies more than twofold along a straight line), and its feet keep still
    on the floor through the landings. Carried at one speed as a walk, its feet slide: the check
    can fail."""
    _need_archive()
    species = artist.SPECIES["rabbit"][0]
    assert species.hops
    tails = {}
    for hop in (True, False):
        kind = replace(species, hops=hop)
        actor, _, record, _ = _build("rabbit", kind)
        walking = np.ones(len(TIMES), bool)
        for a, b in record["stops_s"]:
            walking &= ~((TIMES > a - 0.7) & (TIMES < b + 0.7))
        tails[hop] = np.percentile(_sole_slides(actor, artist.performer(kind), record["height_m"], walking), 75)
        if hop:
            straight = (actor.root_path[:, 0] > 1.0) & (actor.root_path[:, 0] < LINE[-1, 0] - 1.0)
            step = np.linalg.norm(np.diff(actor.root_path[:, :2], axis=0), axis=1)[(walking & straight)[1:]]
            assert np.percentile(step, 90) > 2 * np.percentile(step, 10)
    assert tails[True] < 0.05 and tails[False] > 0.3, tails


def _build(category, species, seed=1):
    original = artist.SPECIES[category]
    artist.SPECIES[category] = (species,)
    try:
        return artist.build_actor(category, np.random.default_rng(seed), category, 7, TIMES, LINE)
    finally:
        artist.SPECIES[category] = original


def test_an_artist_animal_faces_where_it_walks():
    """Its head leads: walking a straight line, the highest vertices (ears, poll) stay ahead of
    the root along the way it goes."""
    _need_archive()
    actor, _, record, _ = _build("horse", artist.SPECIES["horse"][0])
    way = actor.root_path[-1, :2] - actor.root_path[0, :2]
    ahead = (actor.vertex_frames[:, :, :2] - actor.root_path[:, None, :2]) @ (way / np.linalg.norm(way))
    # The horse's front half (ahead of the root) holds its head: the highest vertices.
    top = np.argsort(actor.rest.vertices[:, 2])[-20:]
    assert (ahead[:, top] > 0).mean() > 0.9, "the head trails: the model walks backwards"


def test_stops_play_the_actors_idle_and_feeding_clips_that_stand():
    """Each stop plays one of the clips the actor file lists for standing (idle, feeding), and
    only those that stand: the mastiff's lying and sitting idles are left out. A grazing cow
    lowers its head, not its rear."""
    _need_archive()
    assert [n for n, _, _ in artist.performer(artist.SPECIES["dog"][0]).stops] == ["mastiff_idle_shake"]
    cow = artist.performer(artist.SPECIES["cow"][0])
    assert {n for n, _, _ in cow.stops} == {"bovidae_idle_a", "bovidae_idle_b", "bovidae_idle_c", "bovidae_idle_d",
                                          "bovidae_feeding"}
    times = np.arange(900) / 30.0
    actor, _, record, asset = artist.build_actor("cow", np.random.default_rng(0), "cow", 7, times, LINE)
    assert len(record["stop_clips"]) == len(record["stops_s"]) >= 3 and len(set(record["stop_clips"])) >= 2
    assert "feeding" in asset.name
    x = actor.rest.vertices[:, 0]
    front, back = x > np.quantile(x, 2 / 3), x < np.quantile(x, 1 / 3)
    walking = np.ones(len(times), bool)
    for a, b in record["stops_s"]:
        walking &= ~((times > a - 0.7) & (times < b + 0.7))
    z = actor.vertex_frames[:, :, 2]
    for (a, b), clip in zip(record["stops_s"], record["stop_clips"]):
        middle = (times > a + 1.0) & (times < b - 1.0)
        if clip == "bovidae_feeding" and middle.any():
            assert z[middle][:, front].mean() < 0.8 * z[walking][:, front].mean()  # the head goes down
            assert z[middle][:, back].mean() > 0.9 * z[walking][:, back].mean()  # the rear stays up
            break
    else:
        pytest.fail(f"no feeding stop in {record['stop_clips']}: draw another seed")


def test_the_horse_wears_its_mane_and_tail_on_its_own_skeleton():
    _need_archive()
    for coat in range(len(artist.zeroad.load_actor("art/actors/fauna/horse.xml").coats)):
        p = artist.performer(artist.SPECIES["horse"][0], coat)
        assert [x.mesh.rsplit("/", 1)[-1].split(".")[0] for x in p.props] == ["hair_mane_01", "hair_tail_01"]
        mane, body = p.part == 1, p.part == 0
        # The mane rides the neck: over the walk it stays within a few percent of the height of the body's top.
        assert mane.any() and body.any()
        gap = p.walk[:, np.unique(p.faces[mane]), 2].max(axis=1) - p.walk[:, np.unique(p.faces[body]), 2].max(axis=1)
        assert np.abs(gap).max() < 0.1 * p.height, gap


def test_sources_choose_artist_or_procedural_and_are_recorded():
    _need_archive()
    spec = replace(load_spec("room_0"), animal_share=1.0, animals=("horse", "cat"))
    scene = assemble(spec, 3, 10, 30.0, n_actors=2)
    by_category = {r["category"]: r["source"] for r in scene.params["actors"]}
    assert by_category.get("horse", "0ad") == "0ad" and by_category.get("cat", "procedural") == "procedural"
    if "horse" in by_category:
        assert any(a.licence == "CC BY-SA 3.0" for a in scene.assets)
    cc0 = assemble(replace(spec, animal_sources=("procedural",)), 3, 10, 30.0, n_actors=2)
    assert {r["source"] for r in cc0.params["actors"]} == {"procedural"}
    assert not any(a.licence == "CC BY-SA 3.0" for a in cc0.assets)
    with pytest.raises(SpecError, match="animal sources"):
        from dr_render.spec import check_animal_sources
        check_animal_sources(["0ad", "blender"], "test")


def test_without_the_package_defaults_fall_back_and_0ad_alone_says_what_to_install(monkeypatch, tmp_path):
    monkeypatch.setattr(zeroad, "ARCHIVE", tmp_path / "missing.zip")
    spec = replace(load_spec("room_0"), animal_share=1.0, animals=("horse",))
    scene = assemble(spec, 3, 10, 30.0, n_actors=1)
    assert [r["source"] for r in scene.params["actors"]] == ["procedural"]
    with pytest.raises(zeroad.ZeroADError) as err:
        assemble(replace(spec, animal_sources=("0ad",)), 3, 10, 30.0, n_actors=1)
    assert "0ad-data" in str(err.value) and "install.sh" in str(err.value) and "\n" not in str(err.value)
