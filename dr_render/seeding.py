"""Independent random streams per pipeline stage, so that changing one stage
(e.g. how furniture is placed) does not reshuffle another (e.g. the camera path)."""

import hashlib

import numpy as np


def rng_for(seed: int, stream: str) -> np.random.Generator:
    """A generator determined by the sequence seed and the name of the stage that draws from it."""
    digest = hashlib.sha256(stream.encode()).digest()
    key = int.from_bytes(digest[:8], "little")
    return np.random.default_rng(np.random.SeedSequence([seed, key]))
