"""Zip archives read in place (Sweet Home 3D's libraries and jar, 0 A.D.'s public.zip): each
is opened once per process, since reading a library's directory of members costs 10-20 ms
and a furnished scene reads the same few libraries a hundred times. Read-only, single-threaded
use; worker processes start by spawn and open their own."""

from __future__ import annotations

import zipfile
from functools import lru_cache


@lru_cache(maxsize=32)
def open_archive(path: str) -> zipfile.ZipFile:
    return zipfile.ZipFile(path)


def read_member(archive: str, member: str) -> bytes:
    return open_archive(str(archive)).read(member)
