"""Camera path presets: property checks over a sweep of scenes and seeds (no rendering)."""

import numpy as np
import pytest

from dr_render.assembly import assemble
from dr_render.cameras import invert_rigid
from dr_render.spec import load_spec
from dr_render.trajectory import (MIN_ACTOR_VISIBILITY, TrajectoryError, _band_limited, known_presets, load_preset,
                                  path_dynamics, preset_candidates, sample_camera_path)
from dr_render.seeding import rng_for

SCENES = ("apartment_0", "hotel_0", "office_3", "room_1", "frl_apartment_2")
SEEDS = range(4)
N_FRAMES = 90


@pytest.fixture(scope="module")
def scenes():
    return {(name, seed): assemble(load_spec(name), seed, N_FRAMES, 30.0) for name in SCENES for seed in SEEDS}


@pytest.mark.parametrize("preset_name", ["handheld", "static", "ar_glasses", "orbit"])
def test_paths_obey_the_preset_over_a_seed_sweep(preset_name, scenes):
    preset = load_preset(preset_name)
    baselines, fovs, misses = [], [], []
    for (name, seed), scene in scenes.items():
        try:
            path, params = sample_camera_path(scene, seed, 160, 90, preset)
        except TrajectoryError as exc:  # a preset may not fit a room; `auto` then falls back to another
            misses.append(str(exc))
            continue
        centres = path.left_cam2world[:, :3, 3]
        # Height about 1.25 m: within the preset's range up to bob and shake.
        assert preset.height_m[0] - 0.05 <= centres[:, 2].min() and centres[:, 2].max() <= preset.height_m[1] + 0.05
        dyn = path_dynamics(centres, 30.0)
        assert dyn["speed"] <= preset.max_speed_mps and dyn["accel"] <= preset.max_accel_mps2
        assert dyn["jerk"] <= preset.max_jerk_mps3
        # Orientation is smooth too: no frame-to-frame jumps of the view direction.
        forward = path.left_cam2world[:, :3, 2]
        turn = np.degrees(np.arccos(np.clip((forward[1:] * forward[:-1]).sum(axis=1), -1, 1))) * 30.0
        assert turn.max() < 90.0, f"{name} seed {seed}: turns at {turn.max():.0f} deg/s"
        for view in ("left", "right"):
            xy = np.stack([path.cam2world(view, f)[:2, 3] for f in range(-1, N_FRAMES + 1)])
            assert scene.occupancy.clearance_at(xy).min() >= preset.clearance_m, (name, seed, view)
        for actor in scene.actors:
            gap = np.linalg.norm(centres[:, :2] - actor.root_path[:, :2], axis=1).min()
            assert gap >= preset.actor_distance_m, (name, seed, actor.name)
        assert min(params["actor_visibility"].values(), default=1.0) >= MIN_ACTOR_VISIBILITY
        # Exactly rectified: same orientation, right centre at +baseline along the left x axis.
        for f in (-1, 0, N_FRAMES // 2, N_FRAMES):
            left, right = path.cam2world("left", f), path.cam2world("right", f)
            assert np.array_equal(left[:3, :3], right[:3, :3])
            assert np.allclose(invert_rigid(left) @ right[:, 3], [path.baseline_m, 0, 0, 1], atol=1e-12)
        assert preset.hfov_deg[0] <= params["hfov_deg"] <= preset.hfov_deg[1]
        assert params["hfov_deg"] == pytest.approx(path.intrinsics.hfov_deg)
        baselines.append(path.baseline_m)
        fovs.append(params["hfov_deg"])
    # An orbit needs a free arc around the action, which furnished rooms often lack (auto then
    # falls back to another preset); the other presets fit almost every room.
    allowed = len(scenes) // 5 if preset_name == "orbit" else len(scenes) // 10
    assert len(misses) <= allowed, misses
    assert 0.04 <= min(baselines) and max(baselines) <= 0.30
    assert max(fovs) - min(fovs) > 0.1 * (preset.hfov_deg[1] - preset.hfov_deg[0])


def test_baselines_cover_the_range_uniformly():
    scene = assemble(load_spec("room_0"), 0, 10, 30.0)
    baselines = [sample_camera_path(scene, seed, 64, 48, load_preset("static"))[0].baseline_m for seed in range(60)]
    assert 0.04 <= min(baselines) < 0.07 and 0.27 < max(baselines) <= 0.30
    counts, _ = np.histogram(baselines, bins=3, range=(0.04, 0.30))
    assert counts.min() >= 10, counts  # roughly uniform: 20 per third expected


def test_auto_finds_a_path_for_every_scene_and_seed(scenes):
    from dr_render.trajectory import sample_rig_path

    for (_name, seed), scene in scenes.items():
        path, params = sample_rig_path(scene, seed, 160, 90, "auto")
        assert params["preset"] in known_presets() and path.n_frames == N_FRAMES


def test_shake_has_a_hand_like_spectrum_not_white_noise():
    times = np.arange(600) / 30.0
    signal = _band_limited(rng_for(1, "test"), times, (0.3, 3.0), 6)
    power = np.abs(np.fft.rfft(signal)) ** 2
    freqs = np.fft.rfftfreq(len(times), 1 / 30.0)
    assert signal.std() == pytest.approx(1.0, rel=0.25)
    assert power[freqs > 3.5].sum() < 0.01 * power.sum()  # white noise would put ~75% up there
    assert power[freqs < 1.5].sum() > 0.4 * power.sum()  # 1/f: most of it low


def test_auto_choice_is_seeded_and_covers_every_preset():
    firsts = [preset_candidates("auto", seed)[0].name for seed in range(60)]
    assert firsts == [preset_candidates("auto", seed)[0].name for seed in range(60)]
    assert set(firsts) == set(known_presets())
    assert sorted(p.name for p in preset_candidates("auto", 3)) == known_presets()
    assert [p.name for p in preset_candidates("orbit", 3)] == ["orbit"]


def test_presets_fail_clearly():
    with pytest.raises(TrajectoryError, match="known presets: ar_glasses, handheld, orbit, static"):
        load_preset("drone")


def test_camera_path_error_says_why(scenes):
    scene = scenes[("room_1", 0)]
    preset = load_preset("handheld")
    tight = type(preset)(**{**preset.__dict__, "max_speed_mps": 1e-6})
    with pytest.raises(TrajectoryError, match="too jerky"):
        sample_camera_path(scene, 0, 64, 48, tight, attempts=5)


def _casts_filmed(monkeypatch, films, fewer: bool, sampled: int = 3):
    """What ``pipeline._film`` tries and returns when the camera can film only the casts
    ``films`` names ((blocking, actors) pairs); the scene is a stand-in: only its cast matters."""
    from types import SimpleNamespace

    from dr_render import pipeline
    from dr_render.settings import settings_for

    tried = []

    def scene_for(blocking, max_actors):
        tried.append((blocking, sampled if max_actors is None else min(sampled, max_actors)))
        return SimpleNamespace(name="room", actors=tuple(range(tried[-1][1])), blocking=blocking)

    def path_for(scene, seed, width, height, trajectory):
        if (scene.blocking, len(scene.actors)) not in films:
            raise TrajectoryError("no handheld camera path found; no orbit camera path found")
        return "path", {"preset": "handheld"}

    monkeypatch.setattr(pipeline, "sample_rig_path", path_for)
    try:
        scene, _, _, blocking = pipeline._film(scene_for, 7, settings_for("preview"), 0, fewer)
    except TrajectoryError as exc:
        return tried, str(exc)
    return tried, (blocking, len(scene.actors))


def test_a_cast_no_camera_path_can_film_is_blocked_again_then_filmed_with_fewer_actors(monkeypatch):
    """Issue 46: a seed whose cast leaves no camera path is not lost. First other blockings of
    the same cast (sub-seeds), then, for a cast the spec sampled, one actor fewer; a count the
    user asked for is kept and the error says what to do."""
    from dr_render.pipeline import REBLOCKS

    assert REBLOCKS == 2
    assert _casts_filmed(monkeypatch, {(0, 3)}, True) == ([(0, 3)], (0, 3))  # films today: unchanged
    assert _casts_filmed(monkeypatch, {(2, 3)}, True) == ([(0, 3), (1, 3), (2, 3)], (2, 3))
    assert _casts_filmed(monkeypatch, {(1, 2)}, True) == ([(0, 3), (1, 3), (2, 3), (0, 2), (1, 2)], (1, 2))
    tried, error = _casts_filmed(monkeypatch, set(), True)
    assert tried == [(b, n) for n in (3, 2, 1) for b in range(3)] and "9 casts tried" in error
    tried, error = _casts_filmed(monkeypatch, {(0, 2)}, False)  # --actors 3: never fewer
    assert tried == [(0, 3), (1, 3), (2, 3)] and "ask for fewer actors (--actors)" in error
    assert _casts_filmed(monkeypatch, set(), True, sampled=0)[0] == [(0, 0)]  # no cast: nothing to block again


def test_a_seed_whose_cast_no_orbit_can_film_is_filmed_with_another_blocking_and_replans_to_it():
    """A real case: frl_apartment_1 seed 4 on the orbit preset (20 frames) leaves no orbit that
    keeps clear of its first cast, and used to end in TrajectoryError. Now it is filmed with the
    cast's second blocking: the same room and count, other actors; planned again from what
    metadata records (its count and blocking, as ``plan_from_metadata`` does), it is the same
    scene, bit for bit."""
    from dataclasses import replace as replaced

    from dr_render.assembly import scene_digest
    from dr_render.pipeline import plan_sequence, prepare_people
    from dr_render.settings import settings_for

    settings = settings_for("preview", n_frames=20, width=64, height=48, trajectory="orbit")
    plan = plan_sequence("frl_apartment_1", 4, settings)
    assert plan.sampled["reblocked"] == 1 and plan.sampled["camera"]["preset"] == "orbit"
    spec = load_spec("frl_apartment_1")
    first = assemble(replaced(spec, people=prepare_people(spec.people)), 4, 20, settings.fps)
    with pytest.raises(TrajectoryError):
        sample_camera_path(first, 4, 64, 48, load_preset("orbit"))
    assert [o.mesh.vertices.tobytes() for o in first.objects] == \
        [o.mesh.vertices.tobytes() for o in plan.scene.objects]  # the same room
    assert len(first.actors) == len(plan.scene.actors)
    assert not np.allclose(first.actors[0].vertex_frames[0][:10], plan.scene.actors[0].vertex_frames[0][:10])
    again = plan_sequence("frl_apartment_1", 4, settings, n_actors=plan.sampled["n_actors"], blocking=1)
    assert scene_digest(again.scene) == scene_digest(plan.scene)
