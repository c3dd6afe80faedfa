"""Skin (issue 45): lips of their own colour, flushed cheeks, ears and knuckles as a tint of the
skin's colour per vertex, placed on the same skin for every body, and rendered by Cycles."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dr_render.assembly.people import clothing, human_body, skin


@pytest.fixture(scope="module")
def shapes():
    out = []
    for seed in range(3):
        rng = np.random.default_rng(seed)
        out.append(human_body.build_shape(human_body.sample_shape_params(rng)))
    return out


def _landmark(shape, group):
    return shape.vertices[human_body.load_base_mesh().vertex_groups[group]]


def test_lips_are_redder_and_darker_and_the_forehead_and_back_keep_the_skin_s_colour(shapes):
    for shape in shapes:
        tint = skin.skin_tint(shape, 0.083)
        verts = shape.vertices
        teeth = np.concatenate([_landmark(shape, "helper-upper-teeth"), _landmark(shape, "helper-lower-teeth")])
        front = verts[:, 0] > teeth[:, 0].max()
        lips = front & (np.abs(verts[:, 1]) < 0.01) & (np.abs(verts[:, 2] - teeth[:, 2].mean()) < 0.004)
        assert lips.sum() >= 4
        assert (tint[lips, 1] < -0.25).all() and (tint[lips, 0] > tint[lips, 1] + 0.15).all()  # red stays most
        eyes = np.concatenate([_landmark(shape, "joint-l-eye"), _landmark(shape, "joint-r-eye")])
        forehead = front & (verts[:, 2] > eyes[:, 2].max() + 0.03)
        assert np.abs(tint[forehead]).max() < 0.01
        back = verts[:, 0] < verts[:, 0].mean() - 0.05
        assert np.abs(tint[back & (verts[:, 2] < 1.3)]).max() < 0.01
        knuckle = _landmark(shape, "joint-l-finger-3-2").mean(axis=0)
        near = np.argsort(np.linalg.norm(verts - knuckle, axis=1))[8:13]  # the skin round the joint's cube
        assert (tint[near, 1] < -0.02).all(), tint[near]
        cheeks = [np.argmin(np.linalg.norm(verts - (eye + [0.0, 0.012 * np.sign(eye[1]), -0.035]), axis=1))
                  for eye in (_landmark(shape, "joint-l-eye").mean(0), _landmark(shape, "joint-r-eye").mean(0))]
        assert np.allclose(tint[cheeks[0]], tint[cheeks[1]], atol=0.02) and tint[cheeks[0], 1] < -0.03


def test_the_dressed_mesh_carries_the_tint_on_its_skin_only():
    rng = np.random.default_rng(5)
    params = human_body.sample_shape_params(rng)
    body = clothing.dress(human_body.build_shape(params), clothing.sample_outfit(rng, params))
    mesh = body.mesh
    tinted = np.unique(mesh.faces[np.abs(mesh.tint[mesh.faces]).max(axis=(1, 2)) > 0.05].ravel())
    slots = set(np.asarray(clothing.SLOTS)[mesh.face_material[np.isin(mesh.faces, tinted).any(axis=1)]])
    assert "skin" in slots
    assert not slots & {"top", "bottom", "outer", "strands"}, slots


def test_cycles_multiplies_the_skin_s_colour_by_one_plus_the_tint_and_a_mesh_without_one_keeps_it(tmp_path):
    """Two walls side by side, one skin material: the left one's vertices tinted as lips are, the
    right one without a tint (one Blender mesh holds both: the right reads zeros, not black)."""
    from helpers import TINY, fixed_camera, wall_scene

    from dr_render.assembly import meshes
    from dr_render.assembly.types import Material, StaticObject
    from dr_render.cameras import Intrinsics
    from dr_render.io.sequence import Sequence
    from dr_render.pipeline import SequencePlan, render_sequence

    base = wall_scene(2.0)
    left = meshes.box([-20, 2.0, -20], [0, 2.1, 20])
    left = replace(left, tint=np.tile(skin.LIPS, (len(left.vertices), 1)))
    right = meshes.box([0, 2.0, -20], [20, 2.1, 20])
    tone = Material("skin", "skin", (0.55, 0.34, 0.24), (0.5, 0.3, 0.2), 0.45, 0.01)
    scene = replace(base, objects=(StaticObject("a", "wall", 1, left, ("skin",)),
                                   StaticObject("b", "wall", 2, right, ("skin",))),
                    materials={**base.materials, "skin": tone})
    intrinsics = Intrinsics.from_hfov(64, 48, 40.0)
    render_sequence(SequencePlan(scene, fixed_camera(intrinsics), {}), replace(TINY, n_frames=1, width=64, height=48),
                    tmp_path / "seq", progress=False)
    rgb = Sequence(tmp_path / "seq").load("left", "rgb_png", 0).astype(float)
    a, b = rgb[8:-8, 4:24].reshape(-1, 3).mean(axis=0), rgb[8:-8, 40:60].reshape(-1, 3).mean(axis=0)
    assert b.mean() > 30  # untinted: the skin's own colour, not black
    assert a[1] / a[0] < 0.92 * b[1] / b[0]  # tinted: redder (sRGB halves the ratio in linear light)
    assert a.mean() < b.mean()  # and darker
