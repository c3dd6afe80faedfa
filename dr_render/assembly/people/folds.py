"""Folds where the body bends: cloth gathers on the inside of a bent elbow, knee or hip.

In every frame a fitted garment's vertices near a joint move along their normals by ripples
``WAVELENGTH_M`` apart down the limb, deeper the further the joint is bent from its rest pose
(full depth at 90 degrees) and deepest on the inside of the bend (the crook of the elbow, the
back of the knee, the groin when sitting), fading within ``WINDOW_M`` of the joint. Vertex
data like the rest of the person: flow, scene flow and tracks include the folds exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .human_body import Skeleton, summed_normals

# (child bone, parent bone): the joint at the child's head.
JOINTS = (("LeftForeArm", "LeftArm"), ("RightForeArm", "RightArm"), ("LeftLeg", "LeftUpLeg"),
          ("RightLeg", "RightUpLeg"), ("LeftUpLeg", "Hips"), ("RightUpLeg", "Hips"))
DEPTH_M = 0.008  # of a fold at full bend, on the inside
WAVELENGTH_M = 0.03
WINDOW_M = 0.07  # the folds fade as exp(-(s / WINDOW_M)^2) with the distance s from the joint
OUTSIDE_SHARE = 0.25  # of the depth on the outside of the bend
STRAIGHT_RAD = 0.02  # a joint bent less than this from its rest pose lies smooth


@dataclass(frozen=True, eq=False)
class FoldMap:
    """Which vertices fold about which joint: their indices, the joint (index into ``JOINTS``),
    the distance down the child bone from the joint, a phase round the limb, and the faces round
    them (for their normals)."""

    vertices: np.ndarray
    joint: np.ndarray
    along: np.ndarray
    phase: np.ndarray
    faces: np.ndarray


def _axis(skeleton: Skeleton, bone: str) -> np.ndarray:
    b = skeleton.index(bone)
    d = skeleton.tails[b] - skeleton.heads[b]
    return d / np.linalg.norm(d)


def fold_map(vertices: np.ndarray, faces: np.ndarray, folding: np.ndarray, skeleton: Skeleton) -> FoldMap:
    """The fold map of the ``folding`` vertices (a mask) of a rest mesh."""
    centres = np.array([skeleton.heads[skeleton.index(c)] for c, _ in JOINTS])
    distance = np.linalg.norm(vertices[:, None] - centres[None], axis=2)
    joint = distance.argmin(axis=1)
    keep = np.flatnonzero(folding & (distance.min(axis=1) < 2.5 * WINDOW_M))
    joint = joint[keep]
    along, phase = np.empty(len(keep)), np.empty(len(keep))
    for k, (child, _) in enumerate(JOINTS):
        mine = joint == k
        axis = _axis(skeleton, child)
        rel = vertices[keep[mine]] - centres[k]
        along[mine] = rel @ axis
        side = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
        side /= np.linalg.norm(side)
        phase[mine] = 1.5 * np.arctan2(rel @ np.cross(axis, side), rel @ side)  # ripples slant round the limb
    around = faces[np.isin(faces, keep).any(axis=1)]
    return FoldMap(keep, joint, along, phase, around)


def apply(fold: FoldMap, posed: np.ndarray, rotations: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """``posed`` (T, V, 3) with the folds of every frame added (a new array)."""
    out = posed.copy()
    child = np.array([skeleton.index(c) for c, _ in JOINTS])
    parent = np.array([skeleton.index(p) for _, p in JOINTS])
    axes = np.array([_axis(skeleton, c) for c, _ in JOINTS])
    bent = np.einsum("tjab,jb->tja", rotations[:, child], axes)  # the child bone as posed
    kept = np.einsum("tjab,jb->tja", rotations[:, parent], axes)  # as its parent would carry it from rest
    angle = np.arccos(np.clip(np.einsum("tja,tja->tj", bent, kept), -1.0, 1.0))
    bend = np.clip((angle - STRAIGHT_RAD) / (np.pi / 2), 0.0, 1.0)
    inside = bent - kept
    inside /= np.maximum(np.linalg.norm(inside, axis=2, keepdims=True), 1e-9)
    ripple = (0.5 + 0.5 * np.sin(2 * np.pi * fold.along / WAVELENGTH_M + fold.phase)) \
        * np.exp(-(fold.along / WINDOW_M) ** 2)  # out from the garment's place only: never into the skin
    for t in range(len(posed)):
        normals = summed_normals(posed[t], fold.faces)[fold.vertices]
        facing = np.clip(np.einsum("ij,ij->i", normals, inside[t, fold.joint]), 0.0, 1.0)
        depth = DEPTH_M * bend[t, fold.joint] * (OUTSIDE_SHARE + (1 - OUTSIDE_SHARE) * facing) * ripple
        out[t, fold.vertices] += normals * depth[:, None]
    return out
