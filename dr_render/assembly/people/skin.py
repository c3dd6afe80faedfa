"""Where skin is redder or darker than the rest of it: lips of their own colour, flushed cheeks,
the nose's tip, ears and knuckles, as a tint per vertex of the base mesh.

A tint is an offset of the skin material's colour (the renderer multiplies by 1 + tint), so a
mesh without one shows the skin as drawn. Each region falls off smoothly from its centre (a
Gaussian of the distance, scaled by the head's size), placed by the base mesh's helpers and
joints in the rest shape, so it sits on the same skin for every body and moves with it. Tints
are multiplicative: the same redness darkens a dark skin's lips in proportion, as it does a light
one's. No draw: a person's tint follows from the shape alone.
"""

from __future__ import annotations

import numpy as np

from . import human_body as hb

# Offsets of linear RGB (1 + offset multiplies the skin's colour) at each region's centre.
LIPS = (-0.12, -0.38, -0.32)
FLUSH = (0.04, -0.09, -0.07)  # cheeks, nose tip, ears
KNUCKLES = (0.03, -0.08, -0.06)
HEAD_M = 0.083  # the cranium radius the sizes below are for
LIPS_HALF_WIDTH_M, LIPS_HALF_HEIGHT_M = 0.023, 0.0085
CHEEK_RADIUS_M, NOSE_RADIUS_M, EAR_RADIUS_M, KNUCKLE_RADIUS_M = 0.022, 0.011, 0.022, 0.007
FINGER_KNUCKLES = tuple(f"joint-{side}-finger-{finger}-{joint}" for side in "lr" for finger in range(1, 6)
                        for joint in (2, 3, 4))


def skin_tint(shape: hb.BodyShape, head_radius_m: float) -> np.ndarray:
    """(V, 3) per base-mesh vertex of ``shape``: the offset of the skin's colour there."""
    verts = shape.vertices
    groups = hb.load_base_mesh().vertex_groups
    k = head_radius_m / HEAD_M

    def at(group: str) -> np.ndarray:
        return verts[groups[group]].mean(axis=0)

    def falloff(centre: np.ndarray, radius_m: float) -> np.ndarray:
        return np.exp(-0.5 * (np.linalg.norm(verts - centre, axis=1) / radius_m) ** 2)

    eyes = np.array([at("joint-l-eye"), at("joint-r-eye")])
    teeth = verts[np.concatenate([groups["helper-upper-teeth"], groups["helper-lower-teeth"]])]
    mouth = np.array([teeth[:, 0].max(), eyes[:, 1].mean(), teeth[:, 2].mean()])
    lips = np.exp(-0.5 * (((verts[:, 1] - mouth[1]) / (k * LIPS_HALF_WIDTH_M)) ** 4
                          + ((verts[:, 2] - mouth[2]) / (k * LIPS_HALF_HEIGHT_M)) ** 4))
    lips *= verts[:, 0] > mouth[0] - 0.004 * k  # the front of the mouth, not the chin's underside
    face = [falloff(eye + k * np.array([0.0, 0.012 * np.sign(eye[1]), -0.035]), k * CHEEK_RADIUS_M) for eye in eyes]
    body = verts[groups["body"]]
    midline = body[(np.abs(body[:, 1]) < 0.01 * k) & (body[:, 2] > mouth[2]) & (body[:, 2] < eyes[:, 2].mean())]
    face.append(falloff(midline[np.argmax(midline[:, 0])], k * NOSE_RADIUS_M))  # the nose's tip: foremost there
    level = body[(np.abs(body[:, 2] - eyes[:, 2].mean()) < 0.03 * k) & (body[:, 0] < eyes[:, 0].mean() - 0.04 * k)]
    for side in (1.0, -1.0):
        widest = level[np.argmax(side * level[:, 1])]
        face.append(falloff(widest, k * EAR_RADIUS_M))
    flush = np.max(face, axis=0)
    knuckles = np.max([falloff(at(j), KNUCKLE_RADIUS_M) for j in FINGER_KNUCKLES], axis=0)
    tint = np.asarray(FLUSH) * flush[:, None] + np.asarray(KNUCKLES) * knuckles[:, None]
    return np.where(lips[:, None] > 0.05, lips[:, None] * np.asarray(LIPS) + (1 - lips[:, None]) * tint, tint)
