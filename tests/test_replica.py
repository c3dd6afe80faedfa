"""Bring-your-own Replica: a small scan written by the test in Replica's PLY layout is read,
re-centred and split into instances, and renders with our actors through the CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest
from plyfile import PlyData, PlyElement

from dr_render.assembly.rooms.replica import ReplicaError, read_replica
from dr_render.io.sequence import Sequence
from dr_render.validate import validate_sequence

OFFSET = np.array([-2.0, -1.5, -1.2])  # Replica scans are not at the origin


def _grid(corner, du, dv, n_u, n_v):
    """Vertices and quads of a planar patch corner + i du/n_u + j dv/n_v."""
    corner, du, dv = (np.asarray(a, float) for a in (corner, du, dv))
    i, j = np.meshgrid(np.arange(n_u + 1), np.arange(n_v + 1), indexing="ij")
    vertices = corner + i[..., None] / n_u * du + j[..., None] / n_v * dv
    idx = np.arange((n_u + 1) * (n_v + 1)).reshape(n_u + 1, n_v + 1)
    quads = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    return vertices.reshape(-1, 3), quads


def _box_patches(lo, hi, step):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    dx, dy, dz = hi - lo
    n = lambda d: max(int(round(d / step)), 1)  # noqa: E731
    return [(lo, (dx, 0, 0), (0, dy, 0), n(dx), n(dy)), ((lo[0], lo[1], hi[2]), (dx, 0, 0), (0, dy, 0), n(dx), n(dy)),
            (lo, (dx, 0, 0), (0, 0, dz), n(dx), n(dz)), ((lo[0], hi[1], lo[2]), (dx, 0, 0), (0, 0, dz), n(dx), n(dz)),
            (lo, (0, dy, 0), (0, 0, dz), n(dy), n(dz)), ((hi[0], lo[1], lo[2]), (0, dy, 0), (0, 0, dz), n(dy), n(dz))]


def write_replica(root, with_semantics=True):
    """A 4 x 3 x 2.5 m room (floor, ceiling and walls id 1-3) with a table (id 4), as quads."""
    parts = [(1, _grid((0, 0, 0), (4, 0, 0), (0, 3, 0), 80, 60)), (2, _grid((0, 0, 2.5), (4, 0, 0), (0, 3, 0), 8, 6))]
    for corner, du in (((0, 0, 0), (4, 0, 0)), ((0, 3, 0), (4, 0, 0)), ((0, 0, 0), (0, 3, 0)), ((4, 0, 0), (0, 3, 0))):
        parts.append((3, _grid(corner, du, (0, 0, 2.5), 40, 25)))
    parts += [(4, _grid(*p)) for p in _box_patches((2.6, 1.8, 0.0), (3.4, 2.4, 0.75), 0.05)]
    vertices, quads, ids, offset = [], [], [], 0
    for object_id, (v, q) in parts:
        vertices.append(v)
        quads.append(q + offset)
        ids.append(np.full(len(q), object_id))
        offset += len(v)
    vertices, quads, ids = np.concatenate(vertices) + OFFSET, np.concatenate(quads), np.concatenate(ids)
    rng = np.random.default_rng(0)
    vdata = np.empty(len(vertices), [("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")])
    vdata["x"], vdata["y"], vdata["z"] = vertices.T
    for c in ("red", "green", "blue"):
        vdata[c] = rng.integers(60, 220, len(vertices))  # a speckled scan: texture for the stereo checks
    fdata = np.empty(len(quads), [("vertex_indices", "i4", (4,))])
    fdata["vertex_indices"] = quads
    root.mkdir(parents=True, exist_ok=True)
    PlyData([PlyElement.describe(vdata, "vertex"), PlyElement.describe(fdata, "face")], byte_order="<").write(root / "mesh.ply")
    if with_semantics:
        (root / "habitat").mkdir()
        sdata = np.empty(len(quads), [("vertex_indices", "i4", (4,)), ("object_id", "i4")])
        sdata["vertex_indices"], sdata["object_id"] = quads[::-1], ids[::-1]  # another face order than mesh.ply
        PlyData([PlyElement.describe(vdata, "vertex"), PlyElement.describe(sdata, "face")],
                byte_order="<").write(root / "habitat" / "mesh_semantic.ply")
        classes = {1: "floor", 2: "ceiling", 3: "wall", 4: "table"}
        info = {"objects": [{"id": i, "class_name": c} for i, c in classes.items()]}
        (root / "habitat" / "info_semantic.json").write_text(json.dumps(info))
    return root


def test_a_replica_scan_is_recentred_and_split_into_instances(tmp_path):
    objects, materials, occupancy, size, asset = read_replica(write_replica(tmp_path / "room_x"))
    assert size == pytest.approx((4.0, 3.0, 2.5), abs=1e-5)
    by_category = {o.category: o for o in objects}
    assert set(by_category) == {"floor", "ceiling", "wall", "table"}
    assert len({o.instance_id for o in objects}) == len(objects) and min(o.instance_id for o in objects) >= 1
    table = by_category["table"].mesh.vertices
    assert table.min(axis=0) == pytest.approx([2.6, 1.8, 0.0], abs=1e-5)
    assert by_category["floor"].mesh.colors.shape == (len(by_category["floor"].mesh.vertices), 3)
    assert occupancy.clearance_at(np.array([3.0, 2.1])) == 0.0  # under the table
    assert occupancy.clearance_at(np.array([1.2, 1.2])) >= 0.8  # open floor
    assert "not redistributable" in asset.licence and materials["replica_scan"].kind == "vertex_color"


def test_without_semantics_the_scan_is_one_instance_and_bad_folders_are_named(tmp_path):
    objects, *_ = read_replica(write_replica(tmp_path / "plain", with_semantics=False))
    assert len(objects) == 1
    with pytest.raises(ReplicaError, match="no mesh.ply"):
        read_replica(tmp_path)


@pytest.mark.render
def test_actors_render_inside_a_replica_scan(tmp_path):
    root = write_replica(tmp_path / "room_x")
    out = tmp_path / "seq"
    cmd = [sys.executable, "-m", "dr_render.cli", "--scene", "room_x", "--seed", "1", "--replica-root", str(root),
           "--frames", "2", "--resolution", "96x72", "--samples", "16", "--threads", "2", "--quiet", "--out", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    seq = Sequence(out)
    assert seq.metadata["sampled"]["replica_root"] == str(root.resolve())
    categories = {r["name"]: r["category"] for r in seq.metadata["instances"]}
    assert categories["table_4"] == "table" and "person" in categories.values()
    assert any(seq.load(v, "mask", f).any() for v in ("left", "right") for f in (0, 1)), "the actors are in view"
    failed = [r for r in validate_sequence(out) if not r.passed]
    assert not failed, failed
