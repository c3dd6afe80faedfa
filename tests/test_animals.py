"""Animals (issue 6): every category builds, walks with planted feet through free space,
mixes into the cast, and its deformation shows in the rendered flow."""

from dataclasses import replace

import numpy as np
import pytest
from helpers import TINY, locate_on_triangles, plan_cast

from dr_render.assembly.animals import procedural
from dr_render.assembly import assemble
from dr_render.spec import load_spec

LOOP = np.stack([2 + 1.2 * np.cos(np.linspace(0, 2 * np.pi, 400, endpoint=False)),
                 2 + 0.9 * np.sin(np.linspace(0, 2 * np.pi, 400, endpoint=False))], axis=1)
TIMES = np.arange(-1, 301) / 30.0


def test_the_paper_categories_are_all_there():
    from dr_render.spec import ANIMAL_CATEGORIES

    assert tuple(procedural.CATEGORIES) == ANIMAL_CATEGORIES  # the spec's list is what we build
    assert len(procedural.CATEGORIES) >= 13
    assert {"dog", "cat", "horse", "sheep", "cow", "pig", "goat", "deer", "chimp", "bear", "fox", "rabbit",
            "bird"} <= set(procedural.CATEGORIES)


@pytest.mark.parametrize("name", sorted(procedural.CATEGORIES))
def test_every_category_builds_and_walks_with_planted_feet(name):
    category = procedural.CATEGORIES[name]
    bodies = [procedural.build_animal(category, np.random.default_rng(s)) for s in (0, 0, 1, 2)]
    assert np.array_equal(bodies[0].mesh.vertices, bodies[1].mesh.vertices)  # deterministic
    assert len({round(b.leg_length_m, 4) for b in bodies[1:]}) == 3  # sizes vary by seed
    for seed, body in zip((1, 2), bodies[2:]):
        assert np.allclose(body.weights.sum(axis=1), 1.0)
        assert body.mesh.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
        rng = np.random.default_rng(seed)
        show = procedural.animate(body, LOOP, TIMES, rng)
        frames = procedural.skin(body.mesh.vertices, body.weights, body.skeleton, show.rotations, show.root)
        assert np.isfinite(frames).all()
        assert frames[:, :, 2].min() > -0.01  # nothing sinks into the floor
        for leg, ids in enumerate(body.foot_vertices):
            stance = show.stance[:, leg]
            assert 0.3 < stance.mean() < 0.95
            lowest = frames[stance][:, ids, 2].min(axis=1)
            assert np.percentile(np.abs(lowest), 90) < 0.02, f"{name} leg {leg}: foot off the floor"
            assert np.abs(lowest).max() < 0.07
            both = stance[1:] & stance[:-1]
            centre = frames[:, ids, :2].mean(axis=1)
            slide = np.linalg.norm(np.diff(centre, axis=0), axis=1)[both]
            assert np.percentile(slide, 90) < 0.006, f"{name} leg {leg}: planted foot slides"
        assert np.linalg.norm(np.diff(show.floor_xy, axis=0), axis=1).sum() > 0.5  # it gets somewhere


def test_gaits_have_their_footfall_patterns():
    rng = np.random.default_rng(0)
    dog = procedural.build_animal(procedural.CATEGORIES["dog"], rng)
    seen = set()
    for seed in range(8):
        show = procedural.animate(dog, LOOP, TIMES, np.random.default_rng(seed))
        moving = np.ones(len(TIMES), bool)
        for a, b in show.stops:
            moving &= ~((TIMES > a - 1) & (TIMES < b + 1))
        st = show.stance[moving]
        fl, fr, hl, hr = st.T
        if show.gait == "trot":  # diagonal pairs move together
            assert (fl == hr).mean() > 0.9 and (fr == hl).mean() > 0.9 and (fl != fr).mean() > 0.7
        else:  # lateral-sequence walk: three or two feet down, never a diagonal pair alone in the air
            assert st.sum(axis=1).min() >= 2 and st.mean() > 0.55
        seen.add(show.gait)
    assert seen == {"walk", "trot"}


def test_the_cast_mixes_people_and_animals_in_free_space():
    spec = replace(load_spec("apartment_0"), animal_share=0.5)
    categories, people = set(), 0
    for seed in range(4):
        scene = assemble(spec, seed, 30, 30.0, n_actors=2)
        for actor in scene.actors:
            assert scene.occupancy.clearance_at(actor.root_path[:, :2]).min() >= 0.35
            if actor.category == "person":
                people += 1
            else:
                categories.add(actor.category)
        ids = [a.instance_id for a in scene.actors]
        assert len(set(ids)) == len(ids)
    assert people and len(categories) >= 2
    only_people = assemble(replace(spec, animal_share=0.0), 1, 10, 30.0, n_actors=3)
    assert {a.category for a in only_people.actors} == {"person"}
    pool = assemble(replace(spec, animal_share=1.0, animals=("cat", "fox")), 2, 10, 30.0, n_actors=3)
    assert {a.category for a in pool.actors} <= {"cat", "fox"}


@pytest.mark.render
@pytest.mark.parametrize("animals, source", [(None, "procedural"), (("deer",), "0ad"), (("rabbit",), "0ad")])
def test_animal_deformation_flow_matches_projected_vertex_motion(tmp_path, animals, source):
    """Flow on an animal is the projected motion of its skinned surface, for a procedural body
    and artist models whose legs the foot planting shears (the deer walking, the rabbit hopping)."""
    from dr_render.cameras import pixel_grid, project, unproject
    from dr_render.pipeline import render_sequence
    from dr_render.io.sequence import Sequence

    settings = replace(TINY, width=120, height=90, samples=4)
    plan = plan_cast("room_0", 3, settings, 1, animal_share=1.0, animals=animals)
    scene = plan.scene
    assert scene.params["actors"][0]["source"] == source
    render_sequence(plan, settings, tmp_path, progress=False)
    seq = Sequence(tmp_path)
    actor = scene.actors[0]
    rows = [r for r in seq.metadata["instances"] if r["id"] == actor.instance_id]
    assert rows == [{"id": actor.instance_id, "name": actor.name, "category": actor.category, "foreground": True}]
    checked = 0
    for view in ("left", "right"):
        mask = seq.load(view, "instance", 1) == actor.instance_id
        assert np.array_equal(mask, seq.load(view, "mask", 1) > 0)
        if mask.sum() < 10:
            continue
        points = unproject(seq.load(view, "depth", 1), seq.K, seq.cam2world(view, 1))[mask]
        face, bary, dist = locate_on_triangles(points, actor.vertex_frames[2][actor.rest.faces])
        good = dist < 1e-3
        moved = np.einsum("pk,pkj->pj", bary[good], actor.vertex_frames[3][actor.rest.faces[face[good]]])
        uv, _ = project(moved, seq.K, seq.world2cam(view, 2))
        flow = seq.load(view, "flow_fwd", 1)[mask][good]
        err = np.linalg.norm(flow - (uv - pixel_grid(settings.width, settings.height)[mask][good]), axis=1)
        assert err.mean() < 0.01, f"{view}: {err.mean():.4f} px"
        checked += 1
    assert checked >= 1


@pytest.mark.render
def test_every_category_renders_at_tiny_resolution(tmp_path):
    """All 13 categories in one room, one tiny frame seen from above a corner: each is drawn
    with its own instance id and category, in the foreground mask."""
    from dr_render.assembly import frame_times
    from dr_render.assembly.actors import sample_walk_loop
    from dr_render.cameras import Intrinsics, StereoCameraPath, look_at
    from dr_render.pipeline import SequencePlan, render_sequence
    from dr_render.io.sequence import Sequence

    settings = replace(TINY, width=96, height=72, n_frames=1, samples=2)
    room = assemble(load_spec("apartment_0"), 1, 1, 30.0, n_actors=0)
    actors, materials = [], dict(room.materials)
    for k, category in enumerate(procedural.CATEGORIES):
        rng = np.random.default_rng(k)
        loop = sample_walk_loop(room.occupancy, rng, clearance_m=0.4)
        actor, mats, _ = procedural.build_animal_actor(category, rng, category, len(room.objects) + 1 + k,
                                                    frame_times(1, 30.0), loop)
        actors.append(actor)
        materials.update({m.name: m for m in mats})
    scene = replace(room, actors=tuple(actors), materials=materials)
    (x0, y0, _), (x1, y1, z1) = scene.room_bounds
    eye, centre = np.array([x0 + 0.2, y0 + 0.2, z1 - 0.2]), np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    fx = 96 / 2 / np.tan(np.radians(50))
    path = StereoCameraPath(Intrinsics(96, 72, fx, fx, 47.5, 35.5), 0.1, 30.0, np.repeat(look_at(eye, centre)[None], 3, 0))
    render_sequence(SequencePlan(scene, path, {"scene": scene.params, "camera": {}, "n_actors": 13}), settings,
                    tmp_path, progress=False)
    seq = Sequence(tmp_path)
    rows = {r["id"]: r for r in seq.metadata["instances"]}
    assert {rows[a.instance_id]["category"] for a in actors} == set(procedural.CATEGORIES)
    assert all(rows[a.instance_id]["foreground"] for a in actors)
    seen = np.unique(seq.load("left", "instance", 0))
    visible = [a.category for a in actors if a.instance_id in seen]
    assert len(visible) >= 8, f"only {visible} in view"
    mask = seq.load("left", "mask", 0) > 0
    assert np.array_equal(mask, np.isin(seq.load("left", "instance", 0), [a.instance_id for a in actors]))


@pytest.mark.render
def test_validate_passes_on_a_rabbit_hopping_behind_a_table(tmp_path):
    """room_0 seed 5: a small rabbit 3.6 m away shows its back over a table and sinks behind it.
    validate's actor-flow check once failed there (0.10 against 0.04 at this size, forward only) as
    landing spots beside the table's edge sampled the table's white; the flow was right (the oracle above)."""
    from dr_render.pipeline import plan_sequence, render_sequence
    from dr_render.validate import TOO_FEW, validate_sequence

    settings = replace(TINY, width=240, height=135, n_frames=6, samples=4)
    plan = plan_sequence("room_0", 5, settings, animal_share=1.0, animals=("rabbit",))
    assert [a.category for a in plan.scene.actors][:1] == ["rabbit"]
    render_sequence(plan, settings, tmp_path, progress=False)
    results = validate_sequence(tmp_path)
    assert all(r.passed for r in results), [r for r in results if not r.passed]
    judged = {r.check: r.detail for r in results if r.check.startswith("actor_")}
    assert TOO_FEW not in judged["actor_flow_fwd"] + judged["actor_flow_bwd"]
    # Of its tracks, too few are seen over the table to judge from: the report says so.
    assert TOO_FEW in judged["actor_tracks_fwd"]
