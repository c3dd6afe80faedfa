"""Derived data kept on disk between processes: the catalogue's models parsed and simplified,
the body shape targets parsed. Every render process, batch worker and test process used to
parse the same archives again, about 10 s of a furnished scene's 15 s assembly.

An entry is keyed by what it is computed from (the caller's key, with the size and time of
the files it reads) and by the source of the code that computes it, so an edited parser
never reads a stale entry. Entries are written atomically (workers fill the cache at once);
one that cannot be read is computed again. ``DR_RENDER_CACHE`` names the folder (default
``$XDG_CACHE_HOME/dr-render``, else ``~/.cache/dr-render``); ``DR_RENDER_CACHE=off`` turns it
off. A folder that cannot be written leaves every value computed in place."""

from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Callable, TypeVar

T = TypeVar("T")


def cache_dir() -> Path | None:
    """The cache folder, or None when ``DR_RENDER_CACHE=off``."""
    named = os.environ.get("DR_RENDER_CACHE")
    if named == "off":
        return None
    if named:
        return Path(named)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "dr-render"


@lru_cache(maxsize=None)
def _code_digest(paths: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).read_bytes())
    return h.hexdigest()


def file_stamp(path: str | os.PathLike) -> tuple[str, int, int]:
    """What identifies a file's version in a key: its path, size and modification time."""
    st = os.stat(path)
    return str(path), st.st_size, st.st_mtime_ns


def cached(namespace: str, key: tuple, compute: Callable[[], T], code: tuple[str, ...]) -> T:
    """``compute()``, or the value it gave for ``key`` under ``code`` (source files) before."""
    root = cache_dir()
    if root is None:
        return compute()
    digest = hashlib.sha256(repr((key, _code_digest(tuple(code)))).encode()).hexdigest()
    path = root / namespace / f"{digest}.pickle"
    try:
        with open(path, "rb") as fh:
            return pickle.load(fh)
    except Exception:  # missing, truncated or written by another Python: computed again
        pass
    value = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    except OSError:
        return value  # a read-only disk: the value is still returned
    try:
        with os.fdopen(fd, "wb") as fh:
            pickle.dump(value, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
    except OSError:
        Path(tmp).unlink(missing_ok=True)  # a full disk
    return value
