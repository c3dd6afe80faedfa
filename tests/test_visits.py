"""People visiting furniture (issue 23): sitting down on sofas and armchairs (the pelvis meets
the seat), reaching onto counters and tables (the hand on a clear spot of the top); no body
passes through furniture, the feet stay put during the visit, and the visit fits a walk."""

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


def _cast(use: str, rooms: tuple[tuple[str, int], ...]):
    """People cast into ``rooms``, every one who can making a visit of ``use`` first: (room, actor, record)."""
    out = []
    shares, actors.VISIT_SHARES = actors.VISIT_SHARES, ((use, 1.0),)
    try:
        for name, seed in rooms:
            room = build_room(load_spec(name), rng_for(seed, f"{name}/room"))
            for person in range(2):
                actor, _, record, _ = actors.build_person(np.random.default_rng(person), "person_1", 1, room.occupancy,
                                                          TIMES, None, places=room.places)
                out.append((room, actor, record))
    finally:
        actors.VISIT_SHARES = shares
    return out


@pytest.fixture(scope="module")
def sitters():
    # apartment_0 seed 2: its sofa's second sitter once put the shins 5 cm into the next piece
    return _cast("sit", (("frl_apartment_0", 0), ("frl_apartment_2", 0), ("apartment_0", 2)))


@pytest.fixture(scope="module")
def reachers():
    return _cast("reach", (("frl_apartment_0", 2), ("office_1", 0)))


def _seated(actor) -> np.ndarray:
    top = actor.vertex_frames[:, :, 2].max(axis=1)
    return top < 0.88 * top.max()


def _visit(record, verb: str = "sit on") -> dict | None:
    return next((a for a in record["acts"] if a["clip"].startswith(f"{verb} ")), None)


def _visits_in(cast, verb: str = "sit on"):
    """(room, actor, record, act, place) of everyone in ``cast`` who made a visit of ``verb``."""
    for room, actor, record in cast:
        act = _visit(record, verb)
        if act is not None:
            yield room, actor, record, act, next(p for p in room.places if act["clip"] == f"{verb} {p.name}")


def _surface_above(place):
    """Highest point of the piece's surface within 1.5 cm of floor points (N, 2) (-inf where
    none): a KD-tree over points on its triangles, apart from the height field visits.py uses."""
    points = meshes.surface_points(place.surface, 0.01)
    tree = cKDTree(points[:, :2])
    z = np.append(points[:, 2], -np.inf)  # a missing neighbour has the index len(points)

    def top(xy: np.ndarray) -> np.ndarray:
        return z[tree.query(xy, k=256, distance_upper_bound=0.015)[1]].max(axis=1)
    return top


def test_most_people_who_can_sit_do_and_say_so(sitters):
    sat = [record for _, _, record in sitters if _visit(record)]
    assert len(sat) >= 3, [r["acts"][:1] for _, _, r in sitters]
    for _, actor, record in sitters:
        act = _visit(record)
        if act is None:
            continue
        seated = _seated(actor)
        assert seated.any() and not seated[0] and not seated[-1]  # down, and up again, within 10 s
        frames = np.flatnonzero(seated) - 1  # vertex frame k is frame k - 1
        assert act["start_s"] < TIMES[frames[0] + 1] and TIMES[frames[-1] + 1] < act["end_s"]
        assert any("(visit): sit on" in m for m in record["motion"])


def test_the_pelvis_meets_the_seat_and_no_body_is_inside_it(sitters):
    for room, actor, record, act, seat in _visits_in(sitters):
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
    for room, actor, record, act, seat in _visits_in(sitters):
        box = seat.box
        low = actor.vertex_frames[:, :, 2] < 0.35  # feet and shins: what would walk into furniture
        xy = actor.vertex_frames[:, :, :2][low]
        on_seat = (xy[:, 0] > box[0] - 0.02) & (xy[:, 0] < box[2] + 0.02) & (xy[:, 1] > box[1] - 0.02) \
            & (xy[:, 1] < box[3] + 0.02)
        assert room.occupancy.clearance_at(xy[~on_seat]).min() > 0.0, f"{record['name']} walks into furniture"
        seated = np.flatnonzero(_seated(actor))
        soles = actor.vertex_frames[seated][:, actor.vertex_frames[seated[0], :, 2] < 0.02]
        assert np.abs(soles - soles[0]).max() < 0.01  # planted while sitting


def test_walking_before_and_after_a_visit_stays_in_free_space(sitters, reachers):
    for room, actor, record in sitters + reachers:
        walking = walking_frames(TIMES, record["acts"], 0.0)
        centre = actor.vertex_frames[walking][:, :, :2].mean(axis=1)
        assert room.occupancy.clearance_at(centre).min() >= 0.25


def test_a_reaching_hand_rests_on_a_clear_spot_of_the_top_and_nothing_goes_into_the_piece(reachers):
    reached = 0
    for room, actor, record, act, place in _visits_in(reachers, "reach onto"):
        reached += 1
        surface = _surface_above(place)
        box = place.box
        frames = np.flatnonzero((TIMES > act["start_s"]) & (TIMES < act["end_s"]))
        closest = []
        for k in frames[::5]:
            v = actor.vertex_frames[k]
            over = (v[:, 0] > box[0]) & (v[:, 0] < box[2]) & (v[:, 1] > box[1]) & (v[:, 1] < box[3])
            below = surface(v[over, :2]) - v[over, 2]
            assert not over.any() or below.max() < 0.02, f"{record['name']}: {below.max():.3f} m inside {place.name}"
            closest.append(-below[np.isfinite(below)].max() if np.isfinite(below).any() else np.inf)
        assert min(closest) < 0.04, f"the hand stays {min(closest):.3f} m above {place.name}"
        low = actor.vertex_frames[frames][:, :, 2] < 0.35
        xy = actor.vertex_frames[frames][:, :, :2][low]
        assert room.occupancy.clearance_at(xy).min() > 0.0, f"{record['name']} steps into furniture"
    assert reached >= 2


def test_the_floor_map_knows_how_high_each_piece_rises(sitters, reachers):
    """Over every seat and top people visit, the floor map's height is the piece's own, cell by
    cell (under a sofa's seat the seat, behind it its back, on a top its props; shelves on the wall
    above do not count): what is above it is clear of it there, what is below is inside it, and at
    the floor the map is the floor's."""
    checked = 0
    for room, _, _ in sitters[::2] + reachers[::2]:  # each room once
        occupancy = room.occupancy
        for place in room.places:
            points = meshes.surface_points(place.surface, 0.01)
            rows, cols, inside = occupancy.cells(points[:, :2])
            own = np.full(occupancy.clearance_m.shape, -np.inf)
            np.maximum.at(own, (rows[inside], cols[inside]), points[inside, 2])
            x0, y0, x1, y1 = place.box + [0.1, 0.1, -0.1, -0.1]  # clear of what hangs on the wall behind it
            xs, ys = np.meshgrid(np.arange(x0, x1, occupancy.cell_m), np.arange(y0, y1, occupancy.cell_m))
            xy = np.column_stack([xs.ravel(), ys.ravel()])
            rows, cols, _ = occupancy.cells(xy)
            top, own = occupancy.top_m[rows, cols], own[rows, cols]
            over = np.isfinite(own)
            gap = np.abs(top - own)[over]  # the map samples surfaces every 2.5 cm, the test every 1 cm
            assert np.median(gap) < 0.005 and np.percentile(gap, 90) < 0.015, place.name
            assert (top - own)[over].max() < 0.02, place.name  # nothing but the piece and what is on it
            assert (occupancy.clearance_at(xy) == 0).all()
            assert (occupancy.clearance_above(np.column_stack([xy, top + 0.025])) > 0).all()
            assert (occupancy.clearance_above(np.column_stack([xy, top - 0.01])) == 0).all()
            checked += 1
        floor = occupancy.free_cells_xy(0.0)
        assert np.array_equal(occupancy.clearance_above(np.column_stack([floor, np.zeros(len(floor))])),
                              occupancy.clearance_at(floor))
    assert checked >= 4
