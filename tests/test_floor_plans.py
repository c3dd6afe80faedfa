"""Floor plans: walls with openings stay exact planes, an annex joins through a doorway that
people can walk through, doors and windows are kept clear, specs with an annex validate."""

import cv2
import numpy as np
import pytest

from dr_render.assembly import assemble
from dr_render.spec import SpecError, known_scenes, load_spec, parse_spec


def scenes_with_annex(count=4):
    out = []
    for name in known_scenes():
        for seed in range(4):
            scene = assemble(load_spec(name), seed, 2, 30.0)
            if scene.params["room"]["annex"]:
                out.append(scene)
                if len(out) == count:
                    return out
    return out


def test_every_wall_object_lies_on_its_reference_plane():
    for name in ("apartment_0", "office_1", "room_2"):
        for seed in (0, 1, 2):
            scene = assemble(load_spec(name), seed, 2, 30.0)
            objects = {o.instance_id: o for o in scene.objects}
            assert len(scene.reference_planes) >= 6
            for plane in scene.reference_planes:
                if objects[plane.instance_id].category != "wall":
                    continue  # floor and ceiling slabs: only their inner face can be seen
                v = objects[plane.instance_id].mesh.vertices
                assert np.abs(v @ np.array(plane.normal) - plane.offset_m).max() < 1e-9, objects[plane.instance_id].name


def test_an_annex_joins_the_main_room_through_a_walkable_doorway():
    found = scenes_with_annex()
    assert len(found) >= 3, "specs with an annex draw one in most seeds"
    for scene in found:
        room = scene.params["room"]
        occ = scene.occupancy
        y0, y1 = room["annex"]["doorway_y_m"]
        passage = np.array([room["width_m"] + 0.06, (y0 + y1) / 2])
        assert occ.clearance_at(passage) > 0.3, scene.name
        walkable = (occ.clearance_m > 0.2).astype(np.uint8)
        n, labels = cv2.connectedComponents(walkable)
        cell = lambda xy: labels[int(xy[1] / occ.cell_m), int(xy[0] / occ.cell_m)]  # noqa: E731
        assert cell(passage) > 0
        assert scene.room_bounds[1][0] > room["width_m"] + room["annex"]["width_m"]
        names = {o.name for o in scene.objects}
        assert {"annex_floor", "annex_wall_east", "annex_ceiling"} <= names and "annex_wall_west" not in names


def _footprint(obj):
    v = obj.mesh.vertices
    return v[:, 0].min(), v[:, 1].min(), v[:, 0].max(), v[:, 1].max()


def test_doors_and_windows_are_framed_inside_the_walls_and_kept_clear():
    for name in known_scenes()[:8]:
        scene = assemble(load_spec(name), 5, 2, 30.0)
        doors = [o for o in scene.objects if o.category == "door"]
        windows = [o for o in scene.objects if o.category == "window"]
        assert windows or doors, name
        # Everything standing in the way; fixtures on the ceiling hang above the doors' clearance.
        furniture = [o for o in scene.objects if o.category not in ("floor", "ceiling", "wall", "window", "door", "prop")
                     and o.mesh.vertices[:, 2].min() < 2.0]
        for door in doors:
            x0, y0, x1, y1 = _footprint(door)
            for piece in furniture:
                a0, b0, a1, b1 = _footprint(piece)
                # 0.9 m in front of a door stays free: grow the door's footprint into the room
                grown = (x0 - 0.9 * (x1 - x0 < 0.2), y0 - 0.9 * (y1 - y0 < 0.2), x1 + 0.9 * (x1 - x0 < 0.2),
                         y1 + 0.9 * (y1 - y0 < 0.2))
                overlap_x = min(a1, grown[2]) - max(a0, grown[0])
                overlap_y = min(b1, grown[3]) - max(b0, grown[1])
                assert overlap_x <= 0.02 or overlap_y <= 0.02, f"{name}: {piece.name} blocks {door.name}"
        for window in windows:
            z = window.mesh.vertices[:, 2]
            assert 0.7 < z.min() and z.max() < scene.room_bounds[1][2], name


def test_an_annex_spec_is_validated():
    base = {"name": "x", "room": {"width_m": [4, 5], "depth_m": [4, 5], "height_m": [2.5, 2.6]}}
    spec = parse_spec({**base, "annex": {"width_m": [2, 3], "depth_m": [2, 3], "furniture": {"table": [1, 1]}}}, "x.toml")
    assert spec.annex.furniture == {"table": (1, 1)} and spec.annex.probability == 1.0
    with pytest.raises(SpecError, match=r"\[annex\]: unknown keys \['widht_m'\]"):
        parse_spec({**base, "annex": {"widht_m": [2, 3]}}, "x.toml")
    with pytest.raises(SpecError, match=r"annex.furniture"):
        parse_spec({**base, "annex": {"width_m": [2, 3], "depth_m": [2, 3], "furniture": {"sofaa": [1, 1]}}}, "x.toml")


def test_walls_block_the_line_of_sight_and_doorways_let_it_through():
    scene = scenes_with_annex(1)[0]
    room, occ = scene.params["room"], scene.occupancy
    w, (y0, y1) = room["width_m"], room["annex"]["doorway_y_m"]
    annex_x = w + 0.12 + room["annex"]["width_m"] / 2
    through_door = occ.sees(np.array([w - 1.0, (y0 + y1) / 2]), np.array([annex_x, (y0 + y1) / 2]))
    behind_wall = occ.sees(np.array([w - 1.0, y1 + 0.5]), np.array([annex_x, y1 + 0.3]))
    assert through_door and not behind_wall
    assert occ.sees(np.array([0.5, 0.5]), np.array([w - 0.5, room["depth_m"] - 0.5]))  # across the main room
