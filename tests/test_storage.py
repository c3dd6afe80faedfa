"""What a sequence stores and how precisely (issue 28): store sets, the precisions' stated
error bounds, sources of derived kinds kept only until the sequence is complete, readers that
compute what is not stored, and validate's skips."""

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from dr_render.data.readers import DrRenderReader
from dr_render.io.exr import read_exr, write_exr
from dr_render.io.layout import FILE_KINDS, WORK_FOLDER
from dr_render.repair import repair_sequence
from dr_render.io.sequence import Sequence, SequenceError
from dr_render.settings import settings_for
from dr_render.io.storage import (CAMERA_MODES, FLOAT_KINDS, PRECISIONS, STORE_SETS, StorageError, absolute_error,
                                  relative_error, sequence_layout, stored_kinds, work_kinds)
from dr_render.validate import SKIPPED, TOO_FEW, validate_sequence
from helpers import CLI_TINY


def test_store_names_sets_or_kinds_and_refuses_unknown_ones():
    assert stored_kinds("full") == tuple(k for k in FILE_KINDS if k not in ("rgb_camera", "rgb_camera_exr"))
    assert stored_kinds("flow_fwd, occlusion_fwd") == ("depth", "flow_fwd", "occlusion_fwd")  # the mask needs depth
    assert work_kinds(stored_kinds("dr") + ("rgb_camera",)) == ("rgb_exr", "scene_flow_fwd", "scene_flow_bwd")
    assert work_kinds(stored_kinds("full")) == ()
    assert [sequence_layout(".", "dr", mode).stored[len(STORE_SETS["dr"]):] for mode in CAMERA_MODES] == [
        ("rgb_camera",), ("rgb_camera", "rgb_camera_exr"), ()]  # what each --camera mode adds to any set
    with pytest.raises(StorageError, match="unknown kinds dpth.*full, dr, stereo, flow"):
        stored_kinds("depth,dpth")
    assert settings_for("preview").precision == "float24"
    assert settings_for("preview", store="dr").precision == "half"  # the released dataset's, unless asked
    assert settings_for("preview", store="dr", precision="float32").precision == "float32"
    with pytest.raises(StorageError, match="precision must be one of float32, float24, half"):
        settings_for("preview", precision="float8")
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", "--scene", "room_0", "--seed", "0",
                             "--store", "everything"], capture_output=True, text=True, timeout=120)
    assert result.returncode != 0 and "give a set (full, dr, stereo, flow)" in result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize("precision", list(PRECISIONS))
def test_each_precision_keeps_its_stated_bound(tmp_path, precision):
    """Values with every mantissa bit in use (depth, flow and scene flow ranges), written and
    read back: |read - value| <= bound * |value|, and lossless float32 gives the bytes back."""
    rng = np.random.default_rng(0)
    values = {"depth": rng.uniform(0.2, 40.0, (48, 64)), "flow": rng.normal(0.0, 30.0, (48, 64)),
              "scene_flow": rng.normal(0.0, 0.02, (48, 64))}
    for name, value in values.items():
        value = value.astype(np.float32)
        write_exr(tmp_path / f"{name}.exr", {"Z": value}, precision=precision)
        back = read_exr(tmp_path / f"{name}.exr")
        bound = relative_error(precision)
        assert np.all(np.abs(back - value) <= bound * np.abs(value) + absolute_error(precision)), (name, precision)
        if precision == "float32":
            assert np.array_equal(back, value)
        else:  # the bound is tight: rounding uses it
            assert np.abs(back - value).max() > 0.25 * bound * np.abs(value).max()


@pytest.fixture(scope="module")
def dr_sequence(tmp_path_factory) -> Sequence:
    """The CLI's tiny sequence with the released dataset's kinds (``dr``) at half precision,
    camera effects on (their linear RGB is not stored: it is kept only until the end)."""
    out = tmp_path_factory.mktemp("dr_set") / "seq"
    cmd = [sys.executable, "-m", "dr_render.cli", *CLI_TINY, "--store", "dr", "--out", str(out)]  # half: dr's default
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return Sequence(out)


def test_the_dr_set_stores_its_kinds_only_and_validates(dr_sequence):
    seq = dr_sequence
    on_disk = {p.name for p in (seq.root / "left").iterdir()}
    assert on_disk == {"rgb", "depth", "mask", "instance", "flow_fwd", "flow_bwd", "occlusion_fwd", "occlusion_bwd",
                       "tracks", "rgb_camera"}
    assert not list((seq.root / "left" / "rgb").glob("*.exr"))  # the linear RGB went with the work folder
    assert not (seq.root / WORK_FOLDER).exists()
    meta = seq.metadata
    assert set(meta["files"]) == set(STORE_SETS["dr"]) | {"rgb_camera"}
    assert meta["storage"] == {"store": "dr", "precision": "half", "max_relative_error": 2.0**-11, "max_absolute_error": 2.0**-25,
                               "derived_by_readers": ["disparity"]}
    results = validate_sequence(seq.root)
    assert all(r.passed for r in results), [r for r in results if not r.passed]
    skipped = {r.check: r.detail for r in results if r.detail.startswith(SKIPPED)}
    assert set(skipped) == {"scene_flow", "occlusion_stereo", "occlusion_fwd", "occlusion_bwd", "normals", "semantic"}
    assert "scene_flow_fwd" in skipped["occlusion_fwd"]
    ran = {r.check for r in results if TOO_FEW not in r.detail} - set(skipped)
    assert {"static_flow_fwd", "actor_tracks_fwd", "stereo_left", "sgbm", "ids", "cameras"} <= ran


def test_half_precision_stays_within_its_bound_of_the_default_render(dr_sequence, cli_sequence):
    """The same sequence rendered twice: at half precision and at the default float24, every
    float kind both store differs by no more than the two roundings allow."""
    bound = relative_error("half") + relative_error("float24")
    compared = 0
    for kind in set(FLOAT_KINDS) & set(dr_sequence.layout.stored):
        for frame in range(cli_sequence.n_frames):
            if not dr_sequence.has("left", kind, frame):
                continue
            for view in ("left", "right"):
                half, f24 = dr_sequence.load(view, kind, frame), cli_sequence.load(view, kind, frame)
                assert np.all(np.abs(half - f24) <= bound * np.abs(f24) + absolute_error("half")), (kind, view, frame)
                compared += 1
    assert compared == 2 * (3 + 2 + 2)  # depth on every frame, each flow on two


def test_readers_compute_what_is_not_stored_and_say_so(dr_sequence):
    seq = dr_sequence
    depth = seq.load("left", "depth", 1)
    disparity = seq.load("left", "disparity", 1)
    valid = depth > 0
    assert np.allclose(disparity[valid] * depth[valid], seq.K[0, 0] * seq.baseline_m, rtol=1e-6)
    assert np.all(disparity[~valid] == 0)
    with pytest.raises(SequenceError, match="normal is not stored .*--store full"):
        seq.load("left", "normal", 0)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        reader = DrRenderReader(seq.root)
    assert any("disparity is not stored; computed from depth" in str(w.message) for w in said)
    sample = reader.frame(1, with_flow=True)
    assert np.array_equal(sample["disp"][0], disparity) and sample["flow_fwd"].shape[-1] == 2


def test_a_damaged_frame_of_a_dr_sequence_is_repaired(dr_sequence, tmp_path):
    """The scene flow its flow masks were made from is gone with the work folder: repair renders
    the frame again, which brings it back until the masks and camera images are remade."""
    import shutil

    copy = tmp_path / "seq"
    shutil.copytree(dr_sequence.root, copy)
    seq = Sequence(copy)
    mask = seq.layout.path("left", "occlusion_fwd", 1)
    camera = seq.layout.path("right", "rgb_camera", 1)
    before = mask.read_bytes(), camera.read_bytes()
    mask.write_bytes(b"\x89PNG broken")
    assert repair_sequence(copy) == [1]
    assert (mask.read_bytes(), camera.read_bytes()) == before  # the same render gives the same files
    assert not (copy / WORK_FOLDER).exists()
    assert json.loads((copy / "metadata.json").read_text())["status"]["complete"]
    assert all(r.passed for r in validate_sequence(copy))


@pytest.mark.parametrize("store", ["stereo", "flow"])
def test_the_task_sets_validate(tmp_path, store):
    """A tiny render of each task's set (the person walking in room_0, seed 5): only its kinds
    are written, and validate passes on them, skipping what needs the others."""
    from dataclasses import replace

    from dr_render.pipeline import plan_sequence, render_sequence
    from helpers import TINY

    settings = replace(TINY, store=store, precision="")
    render_sequence(plan_sequence("room_0", 5, settings, n_actors=1), settings, tmp_path, progress=False, preview=False)
    seq = Sequence(tmp_path)
    assert {p.name for p in (tmp_path / "left").iterdir()} == {seq.layout.path("left", k, 1).parent.name
                                                                for k in STORE_SETS[store]}
    results = validate_sequence(tmp_path)
    assert all(r.passed for r in results), [r for r in results if not r.passed]
    checked = {r.check for r in results if not r.detail.startswith(SKIPPED)}
    assert ("stereo_left" in checked) and (("static_flow_fwd" in checked) == (store == "flow"))
    # The released layout is written from what is stored: flows only where there are some.
    import gzip

    from dr_render.export import export_dynamic_replica

    annotations = export_dynamic_replica(tmp_path, tmp_path.parent / f"{tmp_path.name}_export")
    records = json.loads(gzip.open(annotations).read())
    assert len(records) == 2 * 3 and all(r["trajectories"]["path"] is None for r in records)
    assert any(r["flow_forward"]["path"] for r in records) == (store == "flow")
