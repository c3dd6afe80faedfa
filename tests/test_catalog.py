"""Sweet Home 3D furniture: the OBJ/MTL reader, a library written by the test in the
.sh3f layout, and the installed catalogue furnishing the named scenes."""

import zipfile

import numpy as np
import pytest

from helpers import furnished_scenes

from dr_render.assembly.rooms.catalog import KIND_PATTERNS, entries_for, load_catalog, load_model, read_library
from dr_render.assembly.rooms.obj import parse_mtl, parse_obj
from dr_render.spec import known_scenes

OBJ = """mtllib m.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.5 0.5
usemtl red
f 1/1 2/2 3/3 4/4
usemtl tex
f -4/5 -2/3 -1/4
"""
MTL = """newmtl red
Kd 0.8 0.1 0.1
Ns 96
newmtl tex
Kd 1 1 1
d 0.5
map_Kd -s 1 1 1 Wood.JPG
"""


def test_obj_reader_triangulates_splits_uv_seams_and_resolves_relative_indices():
    mesh = parse_obj(OBJ, parse_mtl(MTL))
    assert mesh.faces.shape == (3, 3)  # the quad fanned into two triangles, plus one
    assert [m.name for m in mesh.materials][1:] == ["red", "tex"] and mesh.face_material.tolist() == [1, 1, 2]
    assert len(mesh.vertices) == 5  # vertex 1 carries two texture coordinates: split
    corners = mesh.vertices[mesh.faces[2]]
    assert np.allclose(corners, [[0, 0, 0], [1, 1, 0], [0, 1, 0]])
    assert np.allclose(mesh.uv[mesh.faces[2]], [[0.5, 0.5], [1, 1], [0, 1]])
    tex = mesh.materials[2]
    assert tex.texture == "Wood.JPG" and tex.opacity == 0.5 and mesh.materials[1].diffuse == (0.8, 0.1, 0.1)



def test_trimesh_loses_the_texture_names_the_catalogue_needs(tmp_path):
    """Why the catalogue keeps its own OBJ reader (dr_render/assembly/rooms/obj.py): trimesh reads
    the same files' shapes, but a texture that lies in the catalogue's archive, not beside the
    MTL, leaves no name behind, and the renderer loads textures from the archives by name."""
    import trimesh

    (tmp_path / "m.obj").write_text(OBJ)
    (tmp_path / "m.mtl").write_text(MTL)
    scene = trimesh.load(tmp_path / "m.obj", force="scene", process=False)
    theirs = [g for g in scene.geometry.values()]
    assert sum(len(g.faces) for g in theirs) == 3  # the shape they read as ours does
    names = [getattr(g.visual.material, "image", None) for g in theirs if hasattr(g.visual, "material")]
    assert all(name is None for name in names)
    assert "Wood.JPG" not in repr([vars(g.visual.material) for g in theirs if hasattr(g.visual, "material")])
    assert parse_obj(OBJ, parse_mtl(MTL)).materials[2].texture == "Wood.JPG"

PROPS = """# test library
license=Public domain
id#1=test#sofa
name#1=Sofa
category#1=Living room
tags#1=Seat, Couch
model#1=/lib/sofa/sofa.obj
width#1=200
depth#1=90
height#1=80
creator#1=Someone \\u00e9
doorOrWindow#1=false
id#2=test#door
name#2=Door
category#2=Doors and windows
model#2=/lib/door/door.obj
width#2=90
depth#2=10
height#2=210
doorOrWindow#2=true
"""
# A 2 x 1 x 3 block (OBJ units, y up) with a tall back part at -z and a texture named in
# other letter case than the archive's file.
SOFA = """mtllib sofa.mtl
v -1 0 -1.5
v 1 0 -1.5
v 1 1 -1.5
v -1 1 -1.5
v -1 0 1.5
v 1 0 1.5
v 1 0.3 1.5
v -1 0.3 1.5
vt 0 0
usemtl fabric
f 1/1 2/1 3/1 4/1
f 5/1 6/1 7/1 8/1
"""


@pytest.fixture()
def library(tmp_path):
    path = tmp_path / "Test.sh3f"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("PluginFurnitureCatalog.properties", PROPS)
        z.writestr("lib/sofa/sofa.obj", SOFA)
        z.writestr("lib/sofa/sofa.mtl", "newmtl fabric\nKd 0.2 0.3 0.4\nmap_Kd fabric.png\n")
        z.writestr("lib/sofa/Fabric.PNG", b"not really a png")
        z.writestr("lib/door/door.obj", SOFA)
    return path


def test_a_library_is_read_at_catalogue_sizes_facing_the_room(library):
    entries = read_library(library)
    assert [e.name for e in entries] == ["Sofa"]  # doors and windows are left out
    entry = entries[0]
    assert entry.size_m == (2.0, 0.9, 0.8) and entry.licence == "Public domain" and entry.creator == "Someone é"
    model = load_model(entry)
    assert np.allclose(model.vertices.min(axis=0), [-1.0, -0.45, 0.0])
    assert np.allclose(model.vertices.max(axis=0), [1.0, 0.45, 0.8])
    tall = model.vertices[model.vertices[:, 2] > 0.5]
    assert np.allclose(tall[:, 1], -0.45)  # the back (OBJ -z) ends up at -y, against the wall
    assert model.materials[0].texture == "lib/sofa/Fabric.PNG"  # matched regardless of case
    rx, lx = model.vertices[[1, 0], 0]  # OBJ +x is the model's right seen from the front: local -x
    assert rx < lx


def test_the_installed_catalogue_has_every_kind():
    if not load_catalog():
        pytest.fail("no Sweet Home 3D libraries found: install.sh installs Debian's sweethome3d-furniture")
    for kind in KIND_PATTERNS:
        assert entries_for(kind), kind


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scenes_credit_their_models(seed):
    """Every scene uses catalogue models and names their licences and creators (overlaps and
    support are checked for everything in tests/test_interiors.py)."""
    simplified = []
    for name, scene in zip(known_scenes(), furnished_scenes(seed)):
        catalogued = [a for a in scene.assets if a.source.startswith("sweethome3d-furniture")]
        assert catalogued and all(a.licence for a in catalogued), name
        assert all(a.attribution for a in catalogued if "Attribution" in a.licence), name
        simplified += [a.name for a in catalogued if "simplified from" in a.name]
    assert simplified  # adapted models say so in their credit


@pytest.mark.render
def test_image_textures_are_mapped_through_the_uvs(tmp_path):
    """A quad filling the view, textured with an image red on its left half and blue on its
    right, renders red on the left of the frame and blue on the right, from a zip member."""
    from dataclasses import replace

    import cv2
    from helpers import TINY, fixed_camera, wall_scene

    from dr_render.assembly.types import Material, Mesh, StaticObject, TextureRef
    from dr_render.cameras import Intrinsics
    from dr_render.pipeline import SequencePlan, render_sequence
    from dr_render.io.sequence import Sequence

    image = np.zeros((8, 16, 3), np.uint8)
    image[:, :8] = (0, 0, 255)   # BGR red, left half (u < 0.5)
    image[:, 8:] = (255, 0, 0)   # blue, right half
    ok, png = cv2.imencode(".png", image)
    with zipfile.ZipFile(tmp_path / "tex.sh3f", "w") as z:
        z.writestr("lib/t/tex.png", png.tobytes())
    quad = Mesh(np.array([[-3, 1.9, -3], [3, 1.9, -3], [3, 1.9, 3], [-3, 1.9, 3]], float),
                np.array([[0, 1, 2], [0, 2, 3]]), np.zeros(2, np.int64),
                uv=np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float))
    base = wall_scene(2.0)
    textured = Material("tex", "image", (1, 1, 1), (1, 1, 1), 0.9, texture=TextureRef(str(tmp_path / "tex.sh3f"), "lib/t/tex.png"))
    scene = replace(base, objects=base.objects + (StaticObject("poster", "prop", 2, quad, ("tex",)),),
                    materials={**base.materials, "tex": textured})
    settings = replace(TINY, n_frames=1)
    render_sequence(SequencePlan(scene, fixed_camera(Intrinsics.from_hfov(64, 48, 90.0)), {}), settings, tmp_path / "seq",
                    progress=False)
    rgb = Sequence(tmp_path / "seq").load("left", "rgb_exr", 0)
    left, right = rgb[:, :24].mean(axis=(0, 1)), rgb[:, 40:].mean(axis=(0, 1))
    assert left[0] > 4 * left[2] and right[2] > 4 * right[0], (left, right)


def test_simplified_models_keep_their_surface_texture_coordinates_and_seams():
    # A dense sphere in two materials (upper and lower half), texture coordinates a planar
    # projection: decimated, its vertices must stay on the sphere, keep the projection's
    # coordinates, and the two halves must still meet (the sphere stays closed: no open edge).
    from dr_render.assembly.meshes import uv_sphere
    from dr_render.assembly.rooms.simplify import simplify_mesh

    sphere = uv_sphere([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], n_rings=60, n_sides=120)
    v, f = sphere.vertices, sphere.faces
    material = (v[f].mean(axis=1)[:, 2] > 0).astype(np.int64)
    uv = 0.5 + 0.5 * v[:, :2]
    v2, f2, m2, uv2 = simplify_mesh(v, f, material, uv, max_faces=2000)
    assert len(f2) < 0.5 * len(f) and set(np.unique(m2)) == {0, 1}
    assert np.abs(np.linalg.norm(v2, axis=1) - 1.0).max() < 0.01
    assert np.abs(uv2 - (0.5 + 0.5 * v2[:, :2])).max() < 0.05
    edges = np.sort(np.concatenate([f2[:, [0, 1]], f2[:, [1, 2]], f2[:, [2, 0]]]), axis=1)
    assert np.all(np.unique(edges, axis=0, return_counts=True)[1] == 2)
    assert simplify_mesh(v, f, material, uv, max_faces=len(f))[1] is f  # within budget: untouched


def test_catalogue_models_are_simplified_to_their_size_and_keep_their_box():
    from dr_render.assembly.rooms.simplify import face_budget

    for kind in ("prop", "prop_kitchen", "plant", "clutter"):
        for entry in entries_for(kind):
            model = load_model(entry)
            assert np.allclose(np.ptp(model.vertices, axis=0), entry.size_m, atol=1e-9)
            assert np.isclose(model.vertices[:, 2].min(), 0.0, atol=1e-12)
            assert len(model.faces) <= max(3 * face_budget(entry.size_m), 30_000), entry.name
