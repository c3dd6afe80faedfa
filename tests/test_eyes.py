"""Eyes (issue 45): the pupils point where the recorded gaze says, the eyeballs turn in their
sockets with the head, and fixations and saccades have people's timing."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial.transform import Rotation

from dr_render.assembly import frame_times
from dr_render.assembly.actors import posed_vertices
from dr_render.assembly.people import clothing, eyes

FPS = 30.0
TIMES = frame_times(150, FPS)  # a walk of five seconds: a few fixations
# Talking from 20 s to 40 s of a minute: the eyes held near the one spoken to.
TALKING_A_MINUTE = [{"start_s": 20.0, "end_s": 40.0, "clip": "talk (turned to the cast)"}]


@pytest.fixture(scope="module")
def person():
    """A walker whose eyes look about, and the same walk with the eyes left at rest."""
    from helpers import walking_stock_person

    body, show = walking_stock_person(7, TIMES, FPS)
    gaze = eyes.look(np.random.default_rng(2), TIMES, [])
    posed = posed_vertices(body, show.rotations, show.root, FPS, gaze=gaze.angles)
    still = posed_vertices(body, show.rotations, show.root, FPS)
    return body, show, gaze, posed, still


def _pupil_directions(body, vertices: np.ndarray, unturned: np.ndarray) -> np.ndarray:
    """(2, 3) unit directions from each eyeball's centre (the centroid of its ``unturned``
    vertices: a sphere's centre) to its pupil's centroid in ``vertices`` (left, right)."""
    rig = body.eyes
    pupil = np.unique(body.mesh.faces[body.mesh.face_material == clothing.SLOTS.index("pupil")])
    out = []
    for side in (1, -1):  # y positive is the body's left
        mine = rig.vertices[np.sign(rig.centres[:, 1]) == side]
        direction = vertices[np.intersect1d(mine, pupil)].mean(axis=0) - unturned[mine].mean(axis=0)
        out.append(direction / np.linalg.norm(direction))
    return np.array(out)


def test_the_pupils_point_where_the_recorded_gaze_says(person):
    body, show, gaze, posed, still = person
    head = body.skeleton.index("Head")
    rest_dir = _pupil_directions(body, body.mesh.vertices, body.mesh.vertices)
    assert np.all(rest_dir[:, 0] > 0.95)  # at rest the eyes look ahead (+x)
    for frame in range(0, len(TIMES), 7):
        in_head = _pupil_directions(body, posed[frame], still[frame]) @ show.rotations[frame, head]
        yaw, pitch = gaze.angles[frame]
        expected = Rotation.from_euler("ZY", [yaw, -pitch]).apply(rest_dir)  # turned left by yaw, then up by pitch
        assert np.degrees(np.arccos(np.clip((in_head * expected).sum(axis=1), -1, 1))).max() < 0.5, frame
    left_most, right_most = np.argmax(gaze.angles[:, 0]), np.argmin(gaze.angles[:, 0])
    assert gaze.angles[left_most, 0] - gaze.angles[right_most, 0] > np.radians(5)  # the eyes go somewhere


def test_the_eyeballs_turn_in_their_sockets_and_nothing_else_moves(person):
    body, _, _, posed, still = person
    rig = body.eyes
    others = np.setdiff1d(np.arange(len(body.mesh.vertices)), rig.vertices)
    assert np.array_equal(posed[:, others], still[:, others])
    # Each eyeball stays where it was: its vertices' centroid and spread are those of the unturned eye.
    for side in (1, -1):
        mine = rig.vertices[np.sign(rig.centres[:, 1]) == side]
        assert np.abs(posed[:, mine].mean(axis=1) - still[:, mine].mean(axis=1)).max() < 0.0015
        spread = np.linalg.norm(posed[:, mine] - posed[:, mine].mean(axis=1, keepdims=True), axis=2)
        rest_spread = np.linalg.norm(still[:, mine] - still[:, mine].mean(axis=1, keepdims=True), axis=2)
        assert np.allclose(np.sort(spread, axis=1), np.sort(rest_spread, axis=1), atol=1e-3)
    assert np.abs(posed[:, rig.vertices] - still[:, rig.vertices]).max() > 0.002  # the irises move by millimetres


def test_fixations_and_saccades_have_peoples_timing():
    times = frame_times(1800, FPS)
    talking, about = (times > 21.0) & (times < 39.0), (times < 19.0) | (times > 41.0)
    spread = {"talking": [], "about": []}
    for seed in range(6):
        gaze = eyes.look(np.random.default_rng(seed), times, TALKING_A_MINUTE)
        fixations = gaze.fixations
        starts = np.array([a for a, *_ in fixations])
        assert starts[0] == 0 and all(b + 1 == a for (_, b, *_), (a, *_) in zip(fixations, fixations[1:]))
        held = np.diff(starts) / FPS
        assert held.min() >= eyes.FIXATION_S[0] - 1 / FPS and held.max() <= eyes.FIXATION_S[1] + 1 / FPS
        assert 0.6 < np.median(held) < 1.4  # about a second a fixation
        speed = np.degrees(np.hypot(*np.diff(gaze.angles, axis=0).T)) * FPS  # degrees a second
        moving = speed > 30.0
        assert moving.mean() < 0.15  # still most of the time, quick when moving
        degrees = np.degrees(gaze.angles)
        assert np.abs(degrees[:, 0]).max() <= eyes.YAW_LIMIT_DEG + 1e-9
        low, high = eyes.PITCH_LIMIT_DEG
        assert low - 1e-9 <= degrees[:, 1].min() and degrees[:, 1].max() <= high + 1e-9
        spread["talking"].append(degrees[talking, 0])
        spread["about"].append(degrees[about, 0])
        for (a, b, yaw, pitch) in fixations[1:-1]:  # a fixation's record is where its eyes rest
            assert np.allclose(degrees[b], (yaw, pitch), atol=0.01)
        again = eyes.look(np.random.default_rng(seed), times, TALKING_A_MINUTE)
        assert np.array_equal(again.angles, gaze.angles) and again.record() == gaze.record()
    assert np.concatenate(spread["talking"]).std() < 0.6 * np.concatenate(spread["about"]).std()  # on the one spoken to


def test_a_planned_person_records_the_gaze_the_eyeballs_follow():
    """A cast's person: the record's fixations cover every frame, and from one fixation to the
    next the pupils turn against the head (the skull behind the face, aligned rigidly to the
    rest pose) by the angle between the directions the record gives."""
    from dataclasses import replace

    from helpers import TINY, plan_cast

    plan = plan_cast("room_0", 0, replace(TINY, n_frames=45), 1, animal_share=0.0)
    record, actor = plan.scene.params["actors"][0], plan.scene.actors[0]
    fixations = record["gaze"]
    assert fixations[0]["frames"][0] == -1 and fixations[-1]["frames"][1] == 45  # the path's frames -1 .. n
    assert all(a["frames"][1] + 1 == b["frames"][0] for a, b in zip(fixations, fixations[1:]))
    assert len(fixations) >= 2
    rest, faces = actor.rest.vertices, actor.rest.faces

    def slot(name: str) -> np.ndarray:
        return np.unique(faces[actor.rest.face_material == actor.materials.index(f"{actor.name}_{name}")])

    pupil, skin = slot("pupil"), slot("skin")
    left = pupil[rest[pupil, 1] > 0]
    # The left eyeball: the pupil's mesh component among the eyes' faces (the teeth share the sclera's colour).
    eye_faces = faces[np.isin(actor.rest.face_material,
                              [actor.materials.index(f"{actor.name}_{n}") for n in ("sclera", "iris", "pupil")])]
    edges = np.concatenate([eye_faces[:, [0, 1]], eye_faces[:, [1, 2]]])
    graph = coo_matrix((np.ones(len(edges)), edges.T), shape=(len(rest), len(rest)))
    component = connected_components(graph, directed=False)[1]
    eyeball = np.flatnonzero(component == component[left[0]])
    centre = rest[eyeball].mean(axis=0)  # a sphere's centre
    behind = rest[skin] - centre  # the skull behind the face: the head's own, which no expression moves
    around = skin[(np.linalg.norm(behind, axis=1) < 0.14) & (behind[:, 0] < -0.04) & (behind[:, 2] > -0.02)]
    turns, expected = [], []
    for first, then in zip(fixations, fixations[1:]):
        directions = []
        for fixation in (first, then):
            moved = actor.vertex_frames[fixation["frames"][1] + 1][around]  # the fixation's last frame
            u, _, vt = np.linalg.svd((rest[around] - rest[around].mean(axis=0)).T @ (moved - moved.mean(axis=0)))
            head = (u @ np.diag([1, 1, np.linalg.det(u @ vt)]) @ vt).T  # rest -> this frame
            at = head @ (centre - rest[around].mean(axis=0)) + moved.mean(axis=0)
            seen = head.T @ (actor.vertex_frames[fixation["frames"][1] + 1][left].mean(axis=0) - at)
            directions.append(seen / np.linalg.norm(seen))
        turns.append(np.degrees(np.arccos(np.clip(directions[0] @ directions[1], -1, 1))))
        yaw, pitch = np.radians([[f["yaw_deg"], f["pitch_deg"]] for f in (first, then)]).T
        ahead = np.column_stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
        expected.append(np.degrees(np.arccos(np.clip(ahead[0] @ ahead[1], -1, 1))))
    assert max(expected) > 3.0
    assert np.allclose(turns, expected, atol=1.0)


def test_the_upper_lids_follow_the_eyes_down_and_blinks_still_close_them():
    from dr_render.assembly.people import faces

    times = frame_times(600, FPS)
    performance = faces.perform(np.random.default_rng(3), times, TALKING_A_MINUTE)
    gaze = eyes.look(np.random.default_rng(4), times, TALKING_A_MINUTE)
    lowered = faces.with_lids_lowered(performance.weights, eyes.lids_lowered(gaze.angles))
    closure, slit = faces.UNITS.index("eye-left-closure"), faces.UNITS.index("eye-left-slit")
    down, level = gaze.angles[:, 1] < np.radians(-3), gaze.angles[:, 1] >= 0
    assert down.any() and level.any()
    assert np.all(lowered[:, closure] >= performance.weights[:, closure])  # lowered, never raised
    open_ = down & (performance.weights[:, closure] == 0)  # between blinks
    assert open_.sum() > 100 and np.all(lowered[open_, closure] > 0.045)  # 3 degrees down or more: 5% of the way
    assert np.array_equal(lowered[level], performance.weights[level])  # looking level or up: as they were
    blinks = list(performance.blinks)
    assert np.allclose(lowered[blinks, closure] + lowered[blinks, slit], 1.0)  # shut, never past the slit
    others = [u for u in range(len(faces.UNITS)) if "closure" not in faces.UNITS[u]]
    assert np.array_equal(lowered[:, others], performance.weights[:, others])
