"""One reading layer for the files users hand us (motion clips, bodies, scans, job and scene
files): whatever a damaged or malformed file makes a parser raise becomes one error that names
the file, what it should have been and what to do, never a traceback from deep in a parser."""

from __future__ import annotations

import pickle
import re
import struct
import tokenize
import zipfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import DrRenderError


class UnreadableFile(DrRenderError, ValueError):
    """An input file that cannot be parsed as what it should be."""


# What parsers raise on bytes they cannot make sense of: truncation (EOF, index past the end),
# bad text (Unicode, float conversion), bad containers (zip, zlib, pickle headers, the .npy
# header numpy reads as a Python literal), bad structure (missing keys, wrong types and
# shapes), numbers too large (overflow). Bugs of our own raise others.
PARSE_ERRORS = (OSError, ValueError, KeyError, IndexError, TypeError, AttributeError, EOFError, OverflowError,
                struct.error, zipfile.BadZipFile, zlib.error, pickle.UnpicklingError, UnicodeError, SyntaxError,
                tokenize.TokenError)


@contextmanager
def reading(path: str | Path, what: str, fix: str = "", also: tuple[type[Exception], ...] = ()) -> Iterator[None]:
    """Parse ``path`` inside this block: a parse failure (PARSE_ERRORS, and ``also``: a parser
    library's own error types) becomes ``UnreadableFile`` saying ``<path>: not a readable
    <what> (<cause>); <fix>``; our own errors pass unchanged."""
    try:
        yield
    except DrRenderError:
        raise
    except (*PARSE_ERRORS, *also) as exc:
        cause = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        cause = " ".join(re.sub(r"\x1b\[[0-9;]*m", "", cause).split())  # one line: no colour codes or line breaks
        raise UnreadableFile(f"{path}: not a readable {what} ({cause[:200]})" + (f"; {fix}" if fix else "")) from None


def checked_array(path: str | Path, name: str, value, shape: tuple, dtype=float) -> np.ndarray:
    """``value`` as an array of ``shape`` (None: any length there), finite; else an error
    naming the file and the array. Catches what parses cleanly but cannot be right."""
    array = np.asarray(value)
    if array.ndim != len(shape) or any(want is not None and got != want for got, want in zip(array.shape, shape)):
        wanted = "x".join("N" if s is None else str(s) for s in shape) or "a scalar"
        raise UnreadableFile(f"{path}: '{name}' has shape {array.shape}, expected {wanted}")
    if array.dtype.kind not in "biuf":
        raise UnreadableFile(f"{path}: '{name}' holds {array.dtype} values, expected numbers")
    array = array.astype(dtype)
    if not np.all(np.isfinite(array)):
        raise UnreadableFile(f"{path}: '{name}' holds NaN or infinite values")
    return array
