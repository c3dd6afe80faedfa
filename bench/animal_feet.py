"""How well the artist animals' feet hold: per 0 A.D. species (docs/ANIMALS.md), walking a
straight line for 10 s at a few seeds, the walking speed; how far each sole moves over the
floor while it rests (within 1.5% of the height of its resting height, two frames running), as
a share of the body's step; how high above the floor the soles rest (10th percentile of their
height while walking); and how far the planting shears the feet (90th percentile over frames
and feet).

Usage: .venv/bin/python bench/animal_feet.py [--seeds 0 1 2] [--species horse deer ...]
"""

from __future__ import annotations

import argparse

import numpy as np

from dr_render.assembly.animals import artist
from dr_render.assembly.animals import feet as paws

LINE = np.stack([np.linspace(0.0, 200.0, 2000), np.zeros(2000)], axis=1)
TIMES = np.arange(-1, 301) / 30.0


def walk(category: str, species: artist.Species, seed: int, planted: bool = True):
    """One animal of ``species`` walking LINE (planting switched off when not ``planted``)."""
    original, plant = artist.SPECIES[category], paws.plant
    artist.SPECIES[category] = (species,)
    if not planted:
        paws.plant = lambda vertices, *_, **__: vertices
    try:
        return artist.build_actor(category, np.random.default_rng(seed), category, 7, TIMES, LINE)
    finally:
        artist.SPECIES[category], paws.plant = original, plant


def figures(category: str, species: artist.Species, seeds: list[int]) -> dict[str, float]:
    p = artist.performer(species)
    slides, rest, shear, speed = [], [], [], []
    for seed in seeds:
        runs = {planted: walk(category, species, seed, planted) for planted in (True, False)}
        actor, _, record, _ = runs[True]
        h = record["height_m"]
        walking = np.ones(len(TIMES), bool)
        for a, b in record["stops_s"]:
            walking &= ~((TIMES > a - 0.65) & (TIMES < b + 0.65))
        soles = actor.vertex_frames[:, p.feet.soles]
        resting = np.percentile(soles[walking, :, 2], 10, axis=0)
        down = (soles[:, :, 2] < resting + 0.015 * h) & walking[:, None]
        step = np.linalg.norm(np.diff(actor.root_path[:, :2], axis=0), axis=1)
        moved = np.linalg.norm(np.diff(soles[:, :, :2], axis=0), axis=2) / np.maximum(step, 1e-9)[:, None]
        slides.append(moved[down[1:] & down[:-1]])
        rest.append(resting / h)
        unplanted = runs[False][0].vertex_frames[:, p.feet.soles]
        shear.append(np.linalg.norm(soles[:, :, :2] - unplanted[:, :, :2], axis=2).ravel() / h)
        speed.append(record["speed_mps"])
    slide = np.concatenate(slides)
    return {"speed_mps": float(np.median(speed)), "slide": float(np.median(slide)),
            "slide_p75": float(np.percentile(slide, 75)), "rest_pct": float(100 * np.max(rest)),
            "shear_pct": float(100 * np.percentile(np.concatenate(shear), 90))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--species", nargs="+", help="0 A.D. actor names (default: every species of the pool)")
    args = parser.parse_args()
    pool = [(c, s) for c, options in artist.SPECIES.items() for s in options
            if not args.species or s.actor in args.species]
    print("| category | species | speed m/s | slide / step (median, 75%) | soles rest at (% of height) | shear, 90th percentile (% of height) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for category, species in pool:
        f = figures(category, species, args.seeds)
        print(f"| {category} | {species.actor} | {f['speed_mps']:.2f} | {f['slide']:.2f}, {f['slide_p75']:.2f} | "
              f"{f['rest_pct']:.1f} | {f['shear_pct']:.1f} |")


if __name__ == "__main__":
    main()
