"""Damaged files and bad input end in one line naming the problem, never a traceback (issue 24,
the cases a new user ran into); a damaged frame found on resume is rendered again; a full or
read-only output disk is said in one line and loses nothing."""

import json
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest

from dr_render.io.layout import SequenceLayout

TINY = ["--frames", "2", "--resolution", "64x48", "--samples", "2", "--threads", "2", "--quiet", "--actors", "1"]


def _cli(*args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dr_render.cli", *args], capture_output=True, text=True, timeout=timeout)


def _one_line_error(result: subprocess.CompletedProcess, *needles: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stderr[-2000:])
    assert "Traceback" not in result.stderr, result.stderr[-2000:]
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith("dr-render: error:") and all(n in line for n in needles), line


RENDERED = ("--scene", "room_1", "--seed", "2", "--camera", "phone-exr")


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """Every file kind, the phone camera's EXR among them."""
    out = tmp_path_factory.mktemp("seq") / "room_1_seed2"
    result = _cli(*RENDERED, "--out", str(out), *TINY)
    assert result.returncode == 0, result.stderr[-2000:]
    return out


@pytest.mark.render
def test_validate_names_damaged_files_and_goes_on_to_the_next_sequence(rendered, tmp_path):
    root = tmp_path / "dataset"
    for name in ("a_truncated_depth", "b_truncated_metadata", "c_whole"):
        shutil.copytree(rendered, root / name)
    depth = SequenceLayout(root / "a_truncated_depth").path("left", "depth", 0)
    depth.write_bytes(depth.read_bytes()[:1000])
    meta = root / "b_truncated_metadata" / "metadata.json"
    meta.write_text(meta.read_text()[:200])
    result = _cli("validate", str(root))
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr[-2000:]
    report = json.loads((root / "validation.json").read_text())
    by_sequence = {}
    for row in report["results"] if isinstance(report, dict) else report:
        by_sequence.setdefault(row["sequence"], []).append(row)
    a, b, c = by_sequence["a_truncated_depth"], by_sequence["b_truncated_metadata"], by_sequence["c_whole"]
    assert [r["check"] for r in a] == ["completeness"] and "left/depth/000000.exr" in a[0]["detail"], a
    assert [r["check"] for r in b] == ["completeness"] and "metadata.json" in b[0]["detail"], b
    assert c[0]["check"] == "completeness" and c[0]["passed"] and len(c) > 10, c[:2]  # checked in full


@pytest.mark.render
def test_a_rerun_renders_a_damaged_frame_again(rendered, tmp_path):
    seq = tmp_path / "seq"
    shutil.copytree(rendered, seq)
    png = SequenceLayout(seq).path("left", "rgb_png", 1)
    good = cv2.imread(str(png))
    png.write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    result = _cli(*RENDERED, "--out", str(seq), *TINY)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "(1 rendered, 1 already done)" in result.stdout, result.stdout
    again = cv2.imread(str(png))
    assert again is not None and again.shape == good.shape and np.abs(again.astype(int) - good).mean() < 3


def test_bad_arguments_end_in_one_line(tmp_path):
    not_a_folder = tmp_path / "file.txt"
    not_a_folder.write_text("x")
    fake = tmp_path / "fake.glb"
    fake.write_bytes(b"glTF" + bytes(40))
    _one_line_error(_cli("--scene", "room_0", "--seed", "-1", *TINY), "--seed must be 0 or more")
    _one_line_error(_cli("--scene", "room_0", "--seed", "1", "--out", str(not_a_folder), *TINY), "is a file, not a folder")
    _one_line_error(_cli("--scene", "room_0", "--seed", "1", "--character", str(fake), "--animal-share", "0",
                         "--out", str(tmp_path / "o"), *TINY), "fake.glb", "not a readable glTF")


def test_a_damaged_act_clip_and_an_export_onto_a_file_end_in_one_line_before_anything_renders(tmp_path):
    broken = tmp_path / "broken.bvh"
    broken.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition")  # cut off
    _one_line_error(_cli("--scene", "room_0", "--seed", "1", "--motion", str(broken), "--out", str(tmp_path / "o"),
                         *TINY), "broken.bvh", "not a readable BVH file")
    assert not (tmp_path / "o").exists()
    job = tmp_path / "job.toml"
    job.write_text(f'name = "t"\nout = "{tmp_path / "j"}"\n[render]\nmotions = ["{broken}"]\n'
                   '[splits.train]\nsequences = 1\nframes = 2\nscenes = ["room_0"]\n')
    _one_line_error(_cli("batch", str(job), "--quiet", "--no-estimate"), "motions", "broken.bvh")
    a_file = tmp_path / "dataset.txt"
    a_file.write_text("x")
    _one_line_error(_cli("export", "--format", "dynamic-replica", str(tmp_path), str(a_file)), "dataset.txt",
                    "is a file, not a folder")


def test_a_cast_that_cannot_fit_says_so():
    from dr_render.assembly.actors import CastError, place_cast
    from dr_render.assembly.types import OccupancyGrid

    cramped = OccupancyGrid((0.0, 0.0), 0.05, np.full((8, 8), 0.1, np.float32))  # 40 cm of floor, little clearance
    with pytest.raises(CastError, match="could not place 2 actors.*fewer"):
        place_cast(cramped, 2, np.arange(-1, 3) / 30.0, 10, np.random.default_rng(0))


@pytest.mark.render
@pytest.mark.parametrize("damage", ["truncated", "empty", "random bytes", "zeroed block"])
def test_every_file_kind_damaged_is_named_by_validate(rendered, tmp_path, damage):
    """Each kind of file of a frame, damaged in one of four ways, makes completeness fail with the
    file named; no check raises. (A zeroed block inside an EXR can be invisible: OpenEXR keeps a
    chunk uncompressed when compression does not pay, and has no checksum; PNG and NPZ do.)"""
    from dr_render.io.layout import FILE_KINDS
    from dr_render.validate import validate_sequence

    rng = np.random.default_rng(1)
    for kind, (_, ext) in FILE_KINDS.items():
        if damage == "zeroed block" and ext == "exr":
            continue
        seq = tmp_path / kind
        shutil.copytree(rendered, seq)
        path = SequenceLayout(seq).path("left", kind, 1 if kind.endswith("_bwd") else 0)
        data = bytearray(path.read_bytes())
        if damage == "truncated":
            data = data[: len(data) // 2]
        elif damage == "empty":
            data = bytearray()
        elif damage == "random bytes":
            data = bytearray(rng.integers(0, 256, len(data), dtype=np.uint8).tobytes())
        else:
            data[len(data) // 2: len(data) // 2 + 64] = bytes(64)
        path.write_bytes(bytes(data))
        results = validate_sequence(seq)
        assert results[0].check == "completeness" and not results[0].passed, (kind, damage, results[0])
        assert str(path.relative_to(seq)) in results[0].detail, (kind, damage, results[0].detail)
        shutil.rmtree(seq)


@pytest.fixture
def small_disk(tmp_path):
    """A 160 kB tmpfs (needs root, as CI runs): a disk that fills up within a tiny render."""
    import os

    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    folder = tmp_path / "small"
    folder.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=160k", "tmpfs", str(folder)], check=True)
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


@pytest.mark.render
def test_a_full_or_read_only_disk_gets_one_line_and_the_rerun_finishes(small_disk):
    """The disk fills during the first frame: one line naming the folder, no temporary file
    left; with space again the same command finishes a complete sequence; a read-only disk
    gets one line too."""
    from dr_render.io.sequence import Sequence
    from dr_render.validate import check_completeness

    out = small_disk / "room_0_seed1"
    _one_line_error(_cli("--scene", "room_0", "--seed", "1", "--out", str(out), *TINY), str(out), "No space left on device")
    assert not list(out.rglob(".*.tmp*")), "half-written files left behind"
    subprocess.run(["mount", "-o", "remount,size=64m", str(small_disk)], check=True)
    result = _cli("--scene", "room_0", "--seed", "1", "--out", str(out), *TINY)
    assert result.returncode == 0, result.stderr[-2000:]
    assert all(r.passed for r in check_completeness(Sequence(out)))
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True)
    _one_line_error(_cli("--scene", "room_0", "--seed", "2", "--out", str(small_disk / "other"), *TINY),
                    str(small_disk), "Read-only file system")


class _ReachedRendering(Exception):
    pass


def test_fuzzed_render_arguments_end_in_one_line_or_a_plan(monkeypatch, capsys):
    """Random render arguments (numbers out of range, NaN, garbage text, unknown names) end in
    argparse's usage error, our one-line error, or reach planning with a known scene, never in
    a traceback; bounded to well under a minute (planning itself stops at the scene's spec:
    damaged people files have their own tests above)."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from dr_render import cli, pipeline
    from dr_render.spec import load_spec

    def planned(scene_name, seed, *_args, **_kwargs):
        load_spec(scene_name)  # an unknown scene is named here, with the known ones
        np.random.default_rng(seed)  # as assembly seeds its streams: a negative seed must not get this far
        raise _ReachedRendering

    monkeypatch.setattr(pipeline, "plan_sequence", planned)
    number = st.one_of(st.integers(-10**6, 10**6), st.sampled_from(["nan", "inf", "-1", "0", "1e9", "x", ""]))
    text = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12)
    values = {
        "--frames": number, "--samples": number, "--actors": st.integers(-3, 12),
        "--threads": number, "--animal-share": st.one_of(st.floats(allow_nan=True), text),
        "--resolution": st.one_of(st.sampled_from(["64x48", "0x0", "-64x48", "64", "1x100000", "axb"]), text),
        "--preset": st.one_of(st.sampled_from(["preview", "paper"]), text),
        "--trajectory": st.one_of(st.sampled_from(["auto", "static", "orbit"]), text),
        "--animals": st.one_of(st.sampled_from(["dog", "cat,horse", "unicorn", ""]), text),
        "--animal-sources": st.one_of(st.sampled_from(["0ad", "procedural", "0ad,0ad", "blender"]), text),
        "--device": st.one_of(st.sampled_from(["cpu", "gpu", "auto"]), text),
    }
    scene = st.one_of(st.sampled_from(["room_0", "hotel_0"]), text)
    seed = st.one_of(st.integers(0, 99), number)
    args = st.lists(st.sampled_from(sorted(values)), max_size=4, unique=True).flatmap(
        lambda flags: st.tuples(scene, seed, *[values[f] for f in flags]).map(
            lambda vs, flags=flags: ["--scene", vs[0], "--seed", str(vs[1]), "--frames", "1",
                                     *[x for f, v in zip(flags, vs[2:]) for x in (f, str(v))]]))
    outcomes = set()

    @settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(args)
    def check(argv):
        capsys.readouterr()  # this example's output only
        try:
            code = cli.main(argv)
        except _ReachedRendering:
            outcomes.add("planned")
            return
        except SystemExit as exc:  # argparse: usage and one error line
            assert exc.code == 2
            outcomes.add("usage")
            return
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and err[0].startswith("dr-render: error:"), (argv, code, err)
        outcomes.add("our error")

    check()
    assert outcomes == {"planned", "usage", "our error"}, outcomes  # the cases reach every kind of answer
