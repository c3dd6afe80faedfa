"""What each garment is made of and how it looks: fabric, print and colours, drawn per person.

Colours come from what people wear (denim blues, black, greys, navy, white, beige, browns,
muted greens and reds, a few bright ones), by garment type; prints (stripes, pinstripes, checks,
plaid, dots, florals, a graphic on a T-shirt's chest) at true size on the garment's own texture
coordinates. Colours are sRGB here, as recorded in ``metadata.json``; materials take them linear.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...srgb import srgb_to_linear
from ..types import Material

# sRGB palettes (hex) by what they dress.
PALETTES = {
    "denim": ("1f3a5f", "2e4a6b", "3d5a80", "5b7aa0", "26303d", "2b2b30", "6f8bb0"),
    "neutral": ("1a1a1a", "2b2b2b", "4a4a4a", "7a7a7a", "b0b0b0", "1f2a44", "2c3e5c", "eeeeea", "e8e2d4",
                "c8b89a", "a89a70", "6b4a2f", "8b6a4a"),
    "muted": ("4f5d3f", "6b7a5a", "5a5a3a", "7a2e2e", "5e1f2a", "c29a3a", "8a5a6a", "4a6a7a", "9a6a4a"),
    "bright": ("d43a2a", "2a6fd4", "f2c230", "2aa05a", "e86a9a", "f07a2a", "7a4ad4"),
    "leather": ("1a1410", "3b2418", "5a3620", "8a5a34", "2b2b2b"),
    "sole": ("f0f0ec", "e8e0d0", "1e1e1e", "6a4a30"),
}
# Of each garment layer's colours: the share from each palette.
COLOUR_MIX = {
    "top": (("neutral", 0.5), ("muted", 0.32), ("bright", 0.18)),
    "outer": (("neutral", 0.55), ("muted", 0.35), ("bright", 0.1)),
    "bottom": (("neutral", 0.65), ("muted", 0.25), ("bright", 0.1)),
    "shoes": (("neutral", 0.75), ("muted", 0.1), ("bright", 0.15)),
}
# Prints each garment type may carry, with their shares (the rest is solid).
PRINTS = {
    "t-shirt": (("stripes", 0.18), ("graphic", 0.22), ("dots", 0.05)),
    "shirt": (("checks", 0.25), ("plaid", 0.15), ("stripes", 0.2), ("dots", 0.05)),
    "sweater": (("stripes", 0.25), ("plaid", 0.05)),
    "hoodie": (("graphic", 0.25),),
    "dress": (("florals", 0.3), ("dots", 0.15), ("stripes", 0.1), ("checks", 0.05)),
    "jacket": (("plaid", 0.1),),
    "cardigan": (("stripes", 0.15),),
    "skirt": (("plaid", 0.25), ("florals", 0.2), ("dots", 0.1), ("stripes", 0.05)),
    "trousers": (("checks", 0.15), ("pinstripes", 0.15)),
    "shorts": (("checks", 0.2), ("pinstripes", 0.1), ("florals", 0.1)),
}
REPEAT_M = {"stripes": (0.012, 0.05), "pinstripes": (0.008, 0.02), "checks": (0.015, 0.05), "plaid": (0.06, 0.14),
            "dots": (0.02, 0.05),
            "florals": (0.05, 0.1), "graphic": (0.16, 0.24)}
# Roughness of each fabric (the sheen of knits and fleece is the backend's).
ROUGHNESS = {"jersey": 0.85, "cotton": 0.8, "denim": 0.85, "wool": 0.95, "fleece": 0.95, "leather": 0.45,
             "synthetic": 0.5}
SKIN_DISTANCE = 0.3  # the least sum of sRGB differences between a garment's colour and its wearer's skin


@dataclass(frozen=True)
class Look:
    """A garment's fabric, print and colours (sRGB): ``ink`` is the print's second colour."""

    fabric: str
    pattern: str
    colour: tuple[float, float, float]
    ink: tuple[float, float, float]
    repeat_m: float


def _hex(code: str) -> tuple[float, float, float]:
    return tuple(int(code[k:k + 2], 16) / 255.0 for k in (0, 2, 4))


def _pick(rng: np.random.Generator, palette: str) -> tuple[float, float, float]:
    colour = np.array(_hex(str(rng.choice(PALETTES[palette])))) * rng.uniform(0.9, 1.08)
    return tuple(round(float(c), 4) for c in np.clip(colour, 0.0, 1.0))


def _share(rng: np.random.Generator, options: tuple[tuple[str, float], ...], rest: str) -> str:
    draw, total = rng.random(), 0.0
    for name, share in options:
        total += share
        if draw < total:
            return name
    return rest


def sample_look(rng: np.random.Generator, garment: str, layer: str, fabrics: tuple[str, ...],
                skin: tuple[float, float, float]) -> Look:
    """A garment's look; its colour kept off the wearer's ``skin`` (sRGB), which would read as bare skin."""
    fabric = str(rng.choice(fabrics))
    pattern = _share(rng, PRINTS.get(garment, ()), "solid")
    palette = "denim" if fabric == "denim" else "leather" if fabric == "leather" else None
    for _ in range(10):
        colour = _pick(rng, palette or _share(rng, COLOUR_MIX[layer], "neutral"))
        if np.abs(np.subtract(colour, skin)).sum() > SKIN_DISTANCE:
            break
    ink = _pick(rng, _share(rng, (("neutral", 0.6), ("muted", 0.25)), "bright"))
    for _ in range(8):  # a print needs its two colours apart
        if np.abs(np.subtract(ink, colour)).sum() > 0.45:
            break
        ink = _pick(rng, _share(rng, (("neutral", 0.6), ("muted", 0.25)), "bright"))
    repeat = round(float(rng.uniform(*REPEAT_M[pattern])), 4) if pattern != "solid" else 0.0
    return Look(fabric, pattern, colour, ink, repeat)


def sole_colour(rng: np.random.Generator) -> tuple[float, float, float]:
    return _pick(rng, "sole")


def linear(colour: tuple[float, float, float]) -> tuple[float, float, float]:
    return tuple(float(c) for c in srgb_to_linear(np.asarray(colour, float)))


def material(name: str, look: Look, trim: str) -> Material:
    """The garment's material: its fabric's kind, the print in the secondary colour."""
    base = linear(look.colour)
    secondary = linear(look.ink) if look.pattern != "solid" else tuple(0.7 * c for c in base)
    return Material(name, look.fabric, base, secondary, ROUGHNESS[look.fabric], look.repeat_m or 0.05,
                    motif=look.pattern, trim=trim)
