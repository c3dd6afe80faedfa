"""The disk cache of derived data (dr_render/io/disk_cache.py): a value computed once is read back
by later calls, an edit of the code or of an input file computes it again, a damaged entry is
computed again, and the catalogue's models read from it equal those parsed from the archive."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

from dr_render.io import disk_cache
from dr_render.assembly.rooms import catalog


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DR_RENDER_CACHE", str(tmp_path / "cache"))
    disk_cache._code_digest.cache_clear()
    return tmp_path / "cache"


def _counting(value):
    calls = []

    def compute():
        calls.append(1)
        return value
    return compute, calls


def test_a_value_is_computed_once_and_again_when_code_or_input_changes(cache, tmp_path):
    code, data = tmp_path / "code.py", tmp_path / "data.txt"
    code.write_text("x = 1\n")
    data.write_text("a")
    compute, calls = _counting({"v": np.arange(3)})
    key = disk_cache.file_stamp(data)
    for _ in range(2):
        got = disk_cache.cached("t", key, compute, (str(code),))
        assert np.array_equal(got["v"], np.arange(3))
    assert len(calls) == 1
    code.write_text("x = 2\n")
    disk_cache._code_digest.cache_clear()
    disk_cache.cached("t", key, compute, (str(code),))
    assert len(calls) == 2
    data.write_text("ab")  # another size: another key
    disk_cache.cached("t", disk_cache.file_stamp(data), compute, (str(code),))
    assert len(calls) == 3
    assert not list(cache.rglob("*.tmp"))  # written by rename, nothing left half-done


def test_a_damaged_entry_is_computed_again_and_off_turns_it_off(cache, tmp_path, monkeypatch):
    code = tmp_path / "code.py"
    code.write_text("")
    compute, calls = _counting(list(range(100)))
    assert disk_cache.cached("t", ("k",), compute, (str(code),)) == list(range(100))
    (entry,) = cache.rglob("*.pickle")
    entry.write_bytes(entry.read_bytes()[:40])  # truncated, as by a crash of another writer
    assert disk_cache.cached("t", ("k",), compute, (str(code),)) == list(range(100))
    assert len(calls) == 2
    monkeypatch.setenv("DR_RENDER_CACHE", "off")
    disk_cache.cached("t", ("k",), compute, (str(code),))
    assert len(calls) == 3


def test_an_unwritable_cache_folder_still_gives_the_value(tmp_path, monkeypatch):
    if os.geteuid() == 0:
        blocked = tmp_path / "file"
        blocked.write_text("")  # a file where the folder should be: even root cannot create in it
        monkeypatch.setenv("DR_RENDER_CACHE", str(blocked / "cache"))
    else:
        (tmp_path / "ro").mkdir(mode=0o500)
        monkeypatch.setenv("DR_RENDER_CACHE", str(tmp_path / "ro" / "cache"))
    code = tmp_path / "code.py"
    code.write_text("")
    assert disk_cache.cached("t", ("k",), lambda: 3, (str(code),)) == 3


KINDS = ("sofa", "plant", "prop")


def test_catalogue_models_from_the_cache_equal_those_parsed_from_the_archive(cache):
    """Two fresh processes: the first parses the models and fills the cache, the second reads them."""
    entries = [(catalog.entries_for(kind) or [None])[0] for kind in KINDS]
    if not all(entries):
        pytest.fail("no Sweet Home 3D libraries found: install.sh installs Debian's sweethome3d-furniture")
    code = ("import pickle, sys; from dr_render.assembly.rooms import catalog; "
            f"sys.stdout.buffer.write(pickle.dumps([catalog.load_model(catalog.entries_for(k)[0]) for k in {KINDS!r}]))")
    env = {**os.environ, "DR_RENDER_CACHE": str(cache)}
    runs = [pickle.loads(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, env=env,
                                        timeout=300).stdout) for _ in range(2)]
    assert len(list((cache / "catalog-models").glob("*.pickle"))) == len(entries)
    for first, second, entry in zip(*runs, entries):
        direct = catalog._load_model(entry)
        for model in (first, second):
            assert model.entry == entry and model.materials == direct.materials
            for field in ("vertices", "faces", "face_material", "uv"):
                assert np.array_equal(getattr(model, field), getattr(direct, field)), field
