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
