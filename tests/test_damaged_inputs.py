"""Damaged copies of every kind of file a user hands us (issue 24): BVH and DeepMimic clips,
AMASS motions, SMPL-X models, Replica PLY scans and their class lists, job files, scene specs
and trajectory presets, each truncated, emptied, overwritten in part or whole, given NaN or
infinite numbers, or given arrays of the wrong shape. Every case is read fine or ends in one
of our errors naming the file; none raises anything else, and the good copy is not touched.
Bounded by hypothesis to well under a minute."""

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from plyfile import PlyData, PlyElement

from dr_render.assembly.people import byo, motion_capture
from dr_render.assembly.rooms import replica
from dr_render.assembly.people.human_body import package_folder
from dr_render.batch import load_job
from dr_render.errors import DrRenderError
from dr_render.paths import SCENES_DIR, TRAJECTORIES_DIR
from dr_render.spec import load_spec
from dr_render.trajectory import load_preset

RNG = np.random.default_rng(3)


def _npz(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


def _short_bvh(path: Path, frames: int = 12) -> Path:
    """The first frames of a CMU clip (the whole 2 MB file takes half a second to read)."""
    text = (motion_capture.CMU_BVH_FOLDER / "01_01.bvh").read_text()
    head, motion = text.split("Frame Time:")
    rows = motion.splitlines()
    head = re.sub(r"Frames:\s*\d+", f"Frames: {frames}", head)
    path.write_text(head + "Frame Time:" + rows[0] + "\n" + "\n".join(rows[1:1 + frames]) + "\n")
    return path


def _scan(root: Path) -> Path:
    """A tiny Replica-style scan: a floor and a table top as quads, with semantics."""
    xs, ys = np.meshgrid(np.linspace(0, 3, 4), np.linspace(0, 2, 3))
    floor = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    vertices = np.concatenate([floor, floor * [0.2, 0.2, 0] + [1.2, 0.8, 0.7]])
    quads = np.array([[r * 4 + c, r * 4 + c + 1, (r + 1) * 4 + c + 1, (r + 1) * 4 + c] for r in range(2) for c in range(3)])
    quads = np.concatenate([quads, quads + len(floor)])
    vdata = np.empty(len(vertices), [("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")])
    vdata["x"], vdata["y"], vdata["z"] = vertices.T
    for c in ("red", "green", "blue"):
        vdata[c] = 128
    faces = np.empty(len(quads), [("vertex_indices", "i4", (4,))])
    faces["vertex_indices"] = quads
    semantic = np.empty(len(quads), [("vertex_indices", "i4", (4,)), ("object_id", "i4")])
    semantic["vertex_indices"], semantic["object_id"] = quads, np.repeat([1, 2], len(quads) // 2)
    (root / "habitat").mkdir(parents=True)
    PlyData([PlyElement.describe(vdata, "vertex"), PlyElement.describe(faces, "face")],
            byte_order="<").write(root / "mesh.ply")
    PlyData([PlyElement.describe(vdata, "vertex"), PlyElement.describe(semantic, "face")],
            byte_order="<").write(root / "habitat" / "mesh_semantic.ply")
    (root / "habitat" / "info_semantic.json").write_text(json.dumps({"objects": [{"id": 1, "class_name": "floor"},
                                                                                 {"id": 2, "class_name": "table"}]}))
    return root


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    """kind -> (the good file, how to read a copy at a path)."""
    root = tmp_path_factory.mktemp("good")
    walk = package_folder("pybullet_data") / "data" / "motions" / "humanoid3d_walk.txt"
    amass = _npz(root / "clip.npz", poses=RNG.normal(0, 0.2, (12, 165)), trans=RNG.normal(0, 0.1, (12, 3)),
                 betas=RNG.normal(0, 1, 10), mocap_frame_rate=30.0, gender="neutral")
    n, j = 12, 55
    smplx = _npz(root / "SMPLX_TEST.npz", v_template=RNG.normal(0, 0.3, (n, 3)), f=RNG.integers(0, n, (8, 3)),
                 J_regressor=np.full((j, n), 1.0 / n), weights=np.full((n, j), 1.0 / j),
                 shapedirs=RNG.normal(0, 0.01, (n, 3, 10)), kintree_table=np.array([[-1] + [0] * (j - 1), range(j)]))
    job = root / "job.toml"
    job.write_text('name = "t"\nout = "out"\n[render]\nresolution = "64x48"\nsamples = 4\n'
                   '[splits.train]\nsequences = 2\nframes = 2\nscenes = ["room_0"]\n')
    scan = _scan(root / "scan")

    def in_scan(name: str):
        def read(path: Path):
            folder = path.parent / "scan"
            shutil.copytree(scan, folder)
            shutil.copy(path, folder / name)
            return replica.read_replica(folder)
        return read

    return {
        "bvh": (_short_bvh(root / "clip.bvh"), lambda p: motion_capture.read_bvh(p, "user")),
        "deepmimic": (walk, motion_capture.read_deepmimic),
        "amass": (amass, byo.read_amass),
        "smplx": (smplx, byo.read_smplx_model),
        "ply": (scan / "mesh.ply", in_scan("mesh.ply")),
        "semantic_ply": (scan / "habitat" / "mesh_semantic.ply", in_scan("habitat/mesh_semantic.ply")),
        "semantic_json": (scan / "habitat" / "info_semantic.json", in_scan("habitat/info_semantic.json")),
        "job": (job, load_job),
        "spec": (SCENES_DIR / "room_0.toml", lambda p: load_spec(p.stem, p.parent)),
        "trajectory": (TRAJECTORIES_DIR / "handheld.toml", lambda p: load_preset(p.stem, p.parent)),
    }


NUMBER = re.compile(rb"(?<![\w.])-?\d+\.?\d*(?:[eE][-+]?\d+)?")


def _damaged(data: bytes, how: str, at: float, size: int, seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    a = int(at * len(data))
    if how == "truncated":
        return data[:a]
    if how == "empty":
        return b""
    if how == "random block":
        return data[:a] + rng.integers(0, 256, size, dtype=np.uint8).tobytes() + data[a + size:]
    if how == "zeroed block":
        return data[:a] + bytes(size) + data[a + size:]
    if how == "random bytes":
        return rng.integers(0, 256, max(len(data), 1), dtype=np.uint8).tobytes()
    numbers = list(NUMBER.finditer(data))  # "nan", "inf": a number in the text replaced
    if not numbers:
        return data
    m = numbers[int(at * (len(numbers) - 1))]
    return data[:m.start()] + (b"nan" if how == "nan" else b"-inf") + data[m.end():]


def _damaged_npz(path: Path, out: Path, how: str, at: float, seed: int) -> None:
    """An npz with one array given NaN, cut to the wrong shape, or left out."""
    arrays = dict(np.load(path))
    key = sorted(arrays)[int(at * (len(arrays) - 1))]
    value = np.array(arrays[key])
    if how == "nan" and value.dtype.kind == "f" and value.size:
        value.flat[np.random.default_rng(seed).integers(value.size)] = np.nan
    elif how == "wrong shape":
        value = value.reshape(-1)[: max(value.size // 2, 1)] if value.size > 1 else np.zeros((2, 2))
    elif how == "missing":
        arrays.pop(key)
        np.savez(out, **arrays)
        return
    np.savez(out, **{**arrays, key: value})


KINDS = ("bvh", "deepmimic", "amass", "smplx", "ply", "semantic_ply", "semantic_json", "job", "spec", "trajectory")
DAMAGE = ("truncated", "empty", "random block", "zeroed block", "random bytes", "nan", "inf", "wrong shape", "missing")


def test_every_damaged_input_file_is_read_or_named(originals, tmp_path_factory):
    outcomes = {}
    before = {k: Path(p).read_bytes() for k, (p, _) in originals.items()}

    @settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                       HealthCheck.too_slow])
    @given(st.sampled_from(KINDS), st.sampled_from(DAMAGE), st.floats(0, 1), st.integers(1, 256), st.integers(0, 2**16))
    def check(kind, how, at, size, seed):
        good, read = originals[kind]
        folder = tmp_path_factory.mktemp("damaged")
        copy = folder / Path(good).name
        if kind in ("amass", "smplx") and how in ("nan", "wrong shape", "missing"):
            _damaged_npz(Path(good), copy, how, at, seed)
        elif how in ("wrong shape", "missing"):
            return
        else:
            copy.write_bytes(_damaged(Path(good).read_bytes(), how, at, size, seed))
        try:
            read(copy)
            outcomes[(kind, "read")] = outcomes.get((kind, "read"), 0) + 1
        except DrRenderError as exc:
            assert copy.name in str(exc), (kind, how, str(exc))
            outcomes[(kind, "named")] = outcomes.get((kind, "named"), 0) + 1
        finally:
            shutil.rmtree(folder)

    check()
    assert {k: Path(p).read_bytes() for k, (p, _) in originals.items()} == before, "a good file was changed"
    assert all((kind, "named") in outcomes for kind in KINDS), outcomes  # every kind met a damage it refused
