"""People sitting down on sofas and armchairs (issue 23): the pelvis meets the seat, no body
passes through furniture, the feet stay put while seated, and the visit fits a walk."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dr_render.assembly import actors, frame_times, meshes
from dr_render.assembly.rooms.room import build_room
from dr_render.motion_metrics import walking_frames
from dr_render.seeding import rng_for
from dr_render.spec import load_spec

FPS = 30.0
TIMES = frame_times(300, FPS)


@pytest.fixture(scope="module")
def sitters():
    """People cast into two rooms with sofas, every one who can sitting first: (room, actor, record)."""
    out = []
    share, actors.SIT_SHARE = actors.SIT_SHARE, 1.0
    try:
        for name, seed in (("frl_apartment_0", 1), ("hotel_0", 1)):
            room = build_room(load_spec(name), rng_for(seed, f"{name}/room"))
            for person in range(2):
                actor, _, record, _ = actors.build_person(np.random.default_rng(person), "person_1", 1, room.occupancy,
                                                          TIMES, None, seats=room.seats)
                out.append((room, actor, record))
    finally:
        actors.SIT_SHARE = share
    return out


def _seated(actor) -> np.ndarray:
    top = actor.vertex_frames[:, :, 2].max(axis=1)
    return top < 0.88 * top.max()


def _sit_act(record) -> dict | None:
    return next((a for a in record["acts"] if a["clip"].startswith("sit on ")), None)


def _surface_above(seat):
    """Highest point of the seat's surface within 1.5 cm of floor points (N, 2) (-inf where
    none): a KD-tree over points on its triangles, apart from the height field sitting.py uses."""
    points = meshes.surface_points(seat.surface, 0.01)
    tree = cKDTree(points[:, :2])
    z = np.append(points[:, 2], -np.inf)  # a missing neighbour has the index len(points)

    def top(xy: np.ndarray) -> np.ndarray:
        return z[tree.query(xy, k=256, distance_upper_bound=0.015)[1]].max(axis=1)
    return top


def test_most_people_who_can_sit_do_and_say_so(sitters):
    sat = [record for _, _, record in sitters if _sit_act(record)]
    assert len(sat) >= 3, [r["acts"][:1] for _, _, r in sitters]
    for _, actor, record in sitters:
        act = _sit_act(record)
        if act is None:
            continue
        seated = _seated(actor)
        assert seated.any() and not seated[0] and not seated[-1]  # down, and up again, within 10 s
        frames = np.flatnonzero(seated) - 1  # vertex frame k is frame k - 1
        assert act["start_s"] < TIMES[frames[0] + 1] and TIMES[frames[-1] + 1] < act["end_s"]
        assert any("sitting" in m for m in record["motion"])


def test_the_pelvis_meets_the_seat_and_no_body_is_inside_it(sitters):
    for room, actor, record in sitters:
        act = _sit_act(record)
        if act is None:
            continue
        seat = next(s for s in room.seats if act["clip"] == f"sit on {s.name}")
        box = seat.box
        gaps = []
        surface = _surface_above(seat)
        for k in np.flatnonzero(_seated(actor))[::10]:
            v = actor.vertex_frames[k]
            over = (v[:, 0] > box[0]) & (v[:, 0] < box[2]) & (v[:, 1] > box[1]) & (v[:, 1] < box[3])
            below = surface(v[over, :2]) - v[over, 2]
            if not np.isfinite(below).any():
                continue  # still standing in front of it
            assert below.max() < 0.02, f"{record['name']}: a vertex {below.max():.3f} m inside {seat.name}"
            gaps.append(-below[np.isfinite(below)].max())
        middle = len(gaps) // 2  # well after sitting down and before getting up
        assert gaps[middle] < 0.02, f"the buttocks hover {gaps[middle]:.3f} m over the seat"


def test_legs_stay_out_of_other_furniture_and_feet_stay_put_while_seated(sitters):
    for room, actor, record in sitters:
        act = _sit_act(record)
        if act is None:
            continue
        seat = next(s for s in room.seats if act["clip"] == f"sit on {s.name}")
        box = seat.box
        low = actor.vertex_frames[:, :, 2] < 0.35  # feet and shins: what would walk into furniture
        xy = actor.vertex_frames[:, :, :2][low]
        on_seat = (xy[:, 0] > box[0] - 0.02) & (xy[:, 0] < box[2] + 0.02) & (xy[:, 1] > box[1] - 0.02) \
            & (xy[:, 1] < box[3] + 0.02)
        assert room.occupancy.clearance_at(xy[~on_seat]).min() > 0.0, f"{record['name']} walks into furniture"
        seated = np.flatnonzero(_seated(actor))
        soles = actor.vertex_frames[seated][:, actor.vertex_frames[seated[0], :, 2] < 0.02]
        assert np.abs(soles - soles[0]).max() < 0.01  # planted while sitting


def test_walking_before_and_after_a_visit_stays_in_free_space(sitters):
    for room, actor, record in sitters:
        walking = walking_frames(TIMES, record["acts"], 0.0)
        centre = actor.vertex_frames[walking][:, :, :2].mean(axis=1)
        assert room.occupancy.clearance_at(centre).min() >= 0.25
