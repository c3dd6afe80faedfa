"""A phone camera's images (issue 26): sensor noise as the model says, auto exposure that lags,
one image pipeline for both views with independent noise, and ground truth that does not
change when the camera effects are on."""

import json
from dataclasses import replace

import numpy as np
import pytest

from dr_render.camera_effects import (ISO_RANGE, RECORD_NAME, SHUTTER_LIMIT_S, SHUTTER_MIN_S, cast_matrix, develop,
                                      exposure_track, phone_exposure, sample_camera, sensor, tone)
from dr_render.data import StereoVideoDataset
from dr_render.data.readers import DataError, open_sequences

FLAT = replace(sample_camera(0, 0.0), iso=800.0, full_well_e=6000.0, read_noise_e=3.0, ae_drift_ev=0.0,
               ae_bias_ev=0.0, sharpen=0.0, jpeg_quality=0, wb_cct_k=6504.0)


@pytest.mark.parametrize("level", [0.02, 0.18, 0.6])
def test_sensor_noise_follows_the_shot_and_read_noise_model(level):
    """On a flat grey field the signal keeps its mean and its variance is x / e + (r / e)^2
    (e electrons per unit signal at the ISO, r the read noise in electrons), within 3%."""
    rng = np.random.default_rng(0)
    out = sensor(np.full((400, 400, 3), level, np.float32), FLAT, rng)
    e = FLAT.electrons_per_unit
    expected = level / e + (FLAT.read_noise_e / e) ** 2
    assert abs(out.mean() - level) < 0.01 * level + 1e-4
    assert abs(out.var() / expected - 1) < 0.03, (out.var(), expected)
    high = replace(FLAT, iso=3200.0)  # four times the gain: a quarter of the electrons per unit
    louder = sensor(np.full((400, 400, 3), level, np.float32), high, rng)
    e = high.electrons_per_unit
    expected = level / e + (high.read_noise_e / e) ** 2
    if level > 4 * np.sqrt(expected):  # where clipping at black does not cut the noise
        assert abs(louder.var() / expected - 1) < 0.03, (louder.var(), expected)
    assert louder.var() > 3.5 * out.var()


def test_the_developed_image_carries_the_noise_through_the_tone_curve():
    """The 8-bit camera image of a flat grey wall: its spread is the sensor's, scaled by the slope
    of the pipeline (cast, tone curve, sRGB) at that grey, measured by finite differences."""
    grey = np.full((300, 300, 3), 0.12, np.float32)
    image = develop(grey, FLAT, 0.0, 6504.0, np.random.default_rng(1)).astype(np.float64)

    def pipeline(x):
        return tone(np.array(x, np.float64) * (cast_matrix(6504.0) @ np.ones(3))[1], FLAT.tone_white) * 255

    slope = (pipeline(0.1201) - pipeline(0.1199)) / 0.0002
    e = FLAT.electrons_per_unit
    expected_sd = slope * np.sqrt(0.12 / e + (FLAT.read_noise_e / e) ** 2)
    measured = image[..., 1].std()
    assert abs(measured / np.sqrt(expected_sd ** 2 + 1 / 12) - 1) < 0.1, (measured, expected_sd)  # + rounding


def test_auto_exposure_follows_a_change_of_brightness_with_its_lag():
    """A room that turns four times brighter at frame 30: the exposure settles at two stops less,
    63% of the way there after the lag's time constant, not at once."""
    fps = 30.0
    camera = replace(FLAT, ae_lag_s=0.5)
    metered = np.r_[np.full(30, 0.05), np.full(90, 0.2)]
    ev = exposure_track(camera, metered, fps)
    before, after = np.log2(0.18 / 0.05), np.log2(0.18 / 0.2)
    assert np.allclose(ev[:30], before) and abs(ev[-1] - after) < 0.01
    k = 30 + int(round(0.5 * fps))
    assert abs((before - ev[k]) / (before - after) - (1 - np.exp(-1))) < 0.03
    assert ev[30] > before - 0.2 * (before - after)  # one frame later it has barely moved


def test_both_views_share_the_pipeline_and_have_their_own_noise():
    grey = np.full((64, 64, 3), 0.2, np.float32)
    same = [develop(grey, FLAT, 0.0, 6000.0, np.random.default_rng(5)) for _ in range(2)]
    assert np.array_equal(*same)
    left, right = (develop(grey, FLAT, 0.0, 6000.0, np.random.default_rng(s)) for s in (5, 6))
    assert not np.array_equal(left, right)
    assert abs(left.astype(float).mean() - right.astype(float).mean()) < 0.5  # same exposure, same white
    warm = develop(grey, FLAT, 0.0, 4500.0, np.random.default_rng(5)).reshape(-1, 3).mean(axis=0)
    neutral = left.reshape(-1, 3).mean(axis=0)
    assert warm[0] > neutral[0] + 5 and warm[2] < neutral[2] - 10  # a warmer white: a warm cast


def test_the_shutter_follows_the_rooms_brightness_and_the_gain_takes_the_rest():
    """The exposure program: shutter within 1/500 s and the sequence's handheld limit, ISO in
    range; a brighter room gets shorter shutters and a lower ISO; one stop darker doubles the
    exposure (shutter times gain) wherever neither is clipped; the same seed, the same choice."""
    seeds = range(300)
    by_ev = {ev: [phone_exposure(seed, ev) for seed in seeds] for ev in (-2.0, 0.0, 1.0, 3.0)}
    for chosen in by_ev.values():
        assert all(SHUTTER_MIN_S <= e.shutter_s <= SHUTTER_LIMIT_S[1] + 1e-12 for e in chosen)
        assert all(ISO_RANGE[0] <= e.iso <= ISO_RANGE[1] for e in chosen)
    shutters = [np.median([e.shutter_s for e in by_ev[ev]]) for ev in (-2.0, 0.0, 3.0)]
    isos = [np.median([e.iso for e in by_ev[ev]]) for ev in (-2.0, 0.0, 3.0)]
    assert shutters[0] < 0.5 * shutters[1] and shutters[1] <= shutters[2]  # dim rooms: the longest exposures
    assert isos[0] <= isos[1] < isos[2] / 4  # ... and the gain beyond them
    assert 1 / 500 <= min(e.shutter_s for e in by_ev[-2.0]) < 1 / 300 and max(e.shutter_s for e in by_ev[3.0]) > 1 / 35
    doubled = [b.shutter_s * b.iso / (a.shutter_s * a.iso) for a, b in zip(by_ev[0.0], by_ev[1.0])
               if ISO_RANGE[0] < a.iso and b.iso < ISO_RANGE[1] and SHUTTER_MIN_S < a.shutter_s]
    assert len(doubled) > 200 and np.allclose(doubled, 2.0, rtol=2e-3)  # ISO is rounded to 0.1
    assert phone_exposure(7, 0.5) == phone_exposure(7, 0.5) and phone_exposure(7, 0.5) != phone_exposure(8, 0.5)


def test_ground_truth_is_byte_identical_with_the_camera_effects_on_and_off(cli_sequence, clean_cli_sequence):
    """The CLI's sequence (camera effects on, the default) and the same render with ``--camera
    clean`` (and Cycles rebuilding its scene each call): every ground-truth file is the same
    bytes; only the phone sequence has camera images (and camera.json), and the dataset API
    serves either kind."""
    clean, phone = clean_cli_sequence, cli_sequence
    n = phone.n_frames
    compared = 0
    for frame in range(n):
        kinds = clean.layout.kinds_for_frame(frame, n)
        assert set(phone.layout.kinds_for_frame(frame, n)) - set(kinds) == {"rgb_camera"}
        for view in ("left", "right"):
            for kind in set(kinds) - {"rgb_exr", "rgb_png"}:  # images: to float rounding (test_cli_and_resume)
                a, b = phone.layout.path(view, kind, frame), clean.layout.path(view, kind, frame)
                assert a.read_bytes() == b.read_bytes(), f"{view} {kind} {frame} differs"
                compared += 1
            assert phone.layout.path(view, "rgb_camera", frame).is_file()
            assert not clean.layout.path(view, "rgb_camera", frame).exists()
    assert compared > 20 and (phone.root / RECORD_NAME).is_file() and not (clean.root / RECORD_NAME).exists()
    camera = open_sequences(phone.root, images="camera")[0].frame(1)["img"]
    assert np.array_equal(camera[0], phone.load("left", "rgb_camera", 1))
    assert not np.array_equal(camera[0], phone.load("left", "rgb_png", 1))
    assert StereoVideoDataset(phone.root, sample_len=2, images="camera")[0]["img"].shape[:2] == (2, 2)
    with pytest.raises(DataError, match="--camera phone"):
        open_sequences(clean.root, images="camera")


@pytest.fixture(scope="module")
def ball_runs(tmp_path_factory):
    """A red ball (an actor) crossing a grey wall, filmed still, in each camera mode."""
    from helpers import TINY, fixed_camera, moving_ball_scene

    from dr_render.cameras import Intrinsics
    from dr_render.io.sequence import Sequence
    from dr_render.pipeline import SequencePlan, render_sequence

    settings = replace(TINY, width=128, height=96, n_frames=3, samples=32)
    intr = Intrinsics.from_hfov(128, 96, 60.0)
    scene = replace(moving_ball_scene(np.array([-0.1, 3.0, 0.0]), np.array([0.25, 0.0, 0.0]), 0.35), seed=171)
    runs = {}
    for mode in ("phone", "phone-exr", "clean"):
        out = tmp_path_factory.mktemp(mode)
        render_sequence(SequencePlan(scene, fixed_camera(intr, n_frames=3), {}),
                        replace(settings, camera_effects=mode), out, progress=False, preview=False)
        runs[mode] = Sequence(out)
    return runs


@pytest.mark.render
def test_motion_blur_is_the_flow_times_the_shutter_and_leaves_the_ground_truth(ball_runs):
    """A red ball (an actor: a deforming mesh) crossing a grey wall at 0.25 m a frame, filmed
    still, with the phone's shutter (seed 171: 0.82 of a frame, its handheld limit) and without. The blurred row
    through the ball is the sharp row smeared by a box whose length, fitted independently, is
    the ground-truth flow times the shutter fraction (within 15%); ground truth is identical."""
    runs = ball_runs
    fraction = runs["phone"].metadata["status"]["shutter_s"] * 30.0
    assert fraction > 0.6
    blurred, sharp = (runs[m].load("left", "rgb_exr", 1)[..., 0] - runs[m].load("left", "rgb_exr", 1)[..., 1]
                      for m in ("phone", "clean"))  # red minus green: the ball on the grey wall
    mask = runs["clean"].load("left", "mask", 1)
    flow = runs["clean"].load("left", "flow_fwd", 1)
    assert np.allclose(flow[mask][:, 1], 0, atol=0.05) and flow[mask][:, 0].mean() > 8  # sideways, > 8 px a frame
    lengths = np.linspace(0.0, 20.0, 201)
    ratios = []
    for row in np.flatnonzero(mask.sum(axis=1) > 0.8 * mask.sum(axis=1).max()):  # rows through the ball's middle
        fine = np.interp(np.arange(0, 128, 0.1), np.arange(128), sharp[row])  # the sharp row at 0.1 px

        def smeared(length):
            """The sharp row convolved with a box of ``length`` px, sampled at the pixels."""
            box = np.ones(max(1, int(round(length / 0.1))))
            return np.convolve(fine, box / box.sum(), mode="same")[::10]

        fitted = lengths[np.argmin([np.sum((smeared(L) - blurred[row]) ** 2) for L in lengths])]
        ratios.append(fitted / (float(flow[row][mask[row]][:, 0].mean()) * fraction))
    # Measured 0.87-0.93 (median 0.90) here: Cycles' blur comes out a tenth shorter than the nominal
    # shutter; without blur the fit reads 0, with a whole frame's shutter it would read 1.28.
    assert len(ratios) >= 5 and abs(np.median(ratios) - 1) < 0.15, ratios
    for frame in range(3):
        for view in ("left", "right"):
            for kind in runs["clean"].layout.kinds_for_frame(frame, 3):
                if kind not in ("rgb_exr", "rgb_png"):
                    a, b = (runs[m].layout.path(view, kind, frame).read_bytes() for m in ("phone", "clean"))
                    assert a == b, (view, kind, frame)


@pytest.mark.render
def test_phone_exr_keeps_the_noisy_linear_signal_the_camera_image_is_finished_from(ball_runs):
    """``--camera phone-exr``: the same camera PNGs as ``phone``, and per view and frame a half-float
    EXR whose mean is the rendered linear image exposed by the frame's recorded exposure and
    white-balanced (the noise averages out), computed here from camera.json."""
    phone, raw = ball_runs["phone"], ball_runs["phone-exr"]
    assert "rgb_camera_exr" not in phone.layout.stored and "rgb_camera_exr" in raw.layout.stored
    frames = json.loads((raw.root / RECORD_NAME).read_text())["frames"]
    for frame in range(3):
        for view in ("left", "right"):
            assert (raw.layout.path(view, "rgb_camera", frame).read_bytes()
                    == phone.layout.path(view, "rgb_camera", frame).read_bytes())
            signal = raw.load(view, "rgb_camera_exr", frame)
            assert signal.shape == (96, 128, 3) and signal.dtype == np.float32
            expected = (raw.load(view, "rgb_exr", frame) * 2.0 ** frames[frame]["exposure_ev"]
                        ) @ cast_matrix(round(frames[frame]["white_cct_k"], 1)).T
            well = np.all((expected > 0.03) & (expected < 0.8), axis=2)  # away from the clipping at 0 and 1
            assert well.sum() > 2000
            assert np.allclose(signal[well].mean(axis=0), expected[well].mean(axis=0), rtol=0.02)
            assert np.abs(signal[well] - expected[well]).mean() > 1e-3  # it is noisy
