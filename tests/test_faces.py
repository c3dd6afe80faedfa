"""Faces (issue 45): blinks close the lids over the eyes, a talking mouth opens and closes, the
face's motion is what skinning the moved rest face gives, and blink rates are a person's."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from dr_render.assembly import frame_times
from dr_render.assembly.actors import posed_vertices
from dr_render.assembly.people import clothing, faces
from dr_render.assembly.people.retarget import skin

FPS = 30.0
TIMES = frame_times(240, FPS)
TALK = [{"start_s": 2.0, "end_s": 6.0, "clip": "talk (turned to the cast)"}]


@pytest.fixture(scope="module")
def person():
    from helpers import walking_stock_person

    body, show = walking_stock_person(4, TIMES, FPS)
    performance = faces.perform(np.random.default_rng(2), TIMES, TALK)
    posed = posed_vertices(body, show.rotations, show.root, FPS, face=performance.weights)
    return body, show, performance, posed


def _first_hit_slots(body, vertices: np.ndarray, slot: str) -> np.ndarray:
    """The slot of the first face hit by a ray from 5 cm in front of each eye's ``slot`` faces,
    straight at their centre (an independent look at what covers the eye)."""
    mesh = trimesh.Trimesh(vertices, body.mesh.faces, process=False)
    out = []
    for side in (1, -1):  # left eye, right eye (y positive is the body's left)
        mine = body.mesh.faces[body.mesh.face_material == clothing.SLOTS.index(slot)]
        centres = vertices[mine].mean(axis=1)
        centre = centres[np.sign(centres[:, 1] - vertices[body.mesh.faces[:, 0], 1].mean()) == side].mean(axis=0)
        eye_normal = mesh.face_normals[body.mesh.face_material == clothing.SLOTS.index(slot)].mean(axis=0)
        origin = centre + 0.05 * eye_normal / np.linalg.norm(eye_normal)
        index = mesh.ray.intersects_first([origin], [centre - origin])[0]
        assert index >= 0  # the ray hits the face
        out.append(clothing.SLOTS[body.mesh.face_material[index]])
    return np.array(out)


def test_a_blink_closes_the_lids_over_both_eyes_and_opens_them_again(person):
    body, _, performance, posed = person
    assert performance.blinks  # someone blinks within 8 seconds
    for frame in performance.blinks[:3]:
        assert set(_first_hit_slots(body, posed[frame], "pupil")) <= {"skin", "lashes"}, frame
        open_frame = frame + 10 if frame + 10 < len(TIMES) else frame - 10
        assert set(_first_hit_slots(body, posed[open_frame], "pupil")) == {"pupil"}, open_frame


def test_a_talking_mouth_opens_and_closes_and_is_shut_when_silent(person):
    body, _, performance, posed = person
    lower = body.face.vertices[np.argmin(body.face.offsets[faces.UNITS.index("mouth-open"), :, 2])]  # the chin's lip
    head = body.skeleton.index("Head")
    lip = np.linalg.norm(posed[:, lower] - posed[:, body.weights[:, head].argmax()], axis=1)
    talking = (TIMES > TALK[0]["start_s"] + 0.3) & (TIMES < TALK[0]["end_s"] - 0.3)
    assert np.ptp(lip[talking]) > 0.006  # opens by most of a centimetre and closes again
    assert np.diff(np.sign(np.diff(lip[talking]))).astype(bool).sum() >= 8  # syllable by syllable
    assert np.ptp(lip[TIMES > TALK[0]["end_s"] + 0.5]) < 0.002


def test_the_moving_face_is_the_skinned_rest_face_with_the_units_mixed_in(person):
    body, show, performance, posed = person
    frame = performance.blinks[0]
    rest = body.mesh.vertices.copy()
    rest[body.face.vertices] += np.einsum("u,ufc->fc", performance.weights[frame], body.face.offsets)
    moved = skin(rest, body.weights, body.skeleton, show.rotations[frame:frame + 1], show.root[frame:frame + 1])[0]
    still = skin(body.mesh.vertices, body.weights, body.skeleton, show.rotations[frame:frame + 1],
                 show.root[frame:frame + 1])[0]
    lift = posed[frame, body.garment < 0][:, 2] - still[body.garment < 0][:, 2]
    face = body.face.vertices
    assert np.allclose(posed[frame, face, :2], moved[face, :2], atol=1e-9)
    assert np.allclose(posed[frame, face, 2], moved[face, 2] + np.median(lift), atol=1e-9)
    assert np.abs(moved[face] - still[face]).max() > 0.005  # the lids have moved


def test_people_blink_10_to_20_times_a_minute_never_6_seconds_apart_and_it_is_recorded():
    times = frame_times(1800, FPS)
    rates = []
    for seed in range(20):
        performance = faces.perform(np.random.default_rng(seed), times, [])
        blinks = np.array(performance.blinks)
        gaps = np.diff(np.concatenate([[0], blinks, [len(times) - 1]])) / FPS
        assert gaps.max() < 6.0, seed
        closure = performance.weights[:, faces.UNITS.index("eye-left-closure")]
        assert np.all(closure[blinks] + performance.weights[blinks, faces.UNITS.index("eye-left-slit")] > 0.99)
        rates.append(len(blinks) / (times[-1] / 60.0))
        assert performance.record()["blinks"] == list(performance.blinks)
    assert 9.0 < min(rates) and max(rates) < 22.0 and max(rates) - min(rates) > 3.0
    again = faces.perform(np.random.default_rng(3), times, TALK)
    assert np.array_equal(again.weights, faces.perform(np.random.default_rng(3), times, TALK).weights)
