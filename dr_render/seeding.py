"""Independent random streams per pipeline stage, so that changing one stage
(e.g. how furniture is placed) does not reshuffle another (e.g. the camera path); and the bytes
that identify computed geometry in a sequence's digests."""

import hashlib

import numpy as np


def rng_for(seed: int, stream: str) -> np.random.Generator:
    """A generator determined by the sequence seed and the name of the stage that draws from it."""
    digest = hashlib.sha256(stream.encode()).digest()
    key = int.from_bytes(digest[:8], "little")
    return np.random.default_rng(np.random.SeedSequence([seed, key]))


DIGEST_DECIMALS = 6  # micrometres, millionths of a unit: far coarser than the last bits of float64


def rounded_bytes(values: np.ndarray, decimals: int = DIGEST_DECIMALS) -> bytes:
    """The bytes of ``values`` rounded to ``decimals`` places: what a digest of computed geometry
    hashes, so that a sequence resumed on a machine whose CPU (its vector units, its maths
    library) leaves other last bits in the same computation is still known as the same sequence."""
    rounded = np.round(np.asarray(values, dtype=np.float64), decimals) + 0.0  # + 0.0: -0.0 (a tiny negative) is 0.0
    return np.ascontiguousarray(rounded).tobytes()
