"""Bring-your-own people (issue 5): rigged glTF / FBX characters with Mixamo bone names, BVH
acts with Mixamo names, SMPL-X bodies with AMASS motion, and clear refusals of bad files."""

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from dr_render.assembly import assemble, locomotion
from dr_render.assembly.people import byo, clothing, human_body, motion_capture, retarget
from dr_render.pipeline import prepare_people
from dr_render.spec import PeopleSources, SpecError, load_spec

SMPLX_PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15] + \
    [20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38] + [21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50, 21, 52, 53]


def _people_only(name: str):
    return replace(load_spec(name), animal_share=0.0)


@pytest.fixture(scope="module")
def character(tmp_path_factory):
    out = tmp_path_factory.mktemp("character")
    result = subprocess.run([sys.executable, str(Path(__file__).parent / "make_character.py"), str(out)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    return out


@pytest.mark.parametrize("name, tol", [("character.glb", 1e-5), ("character.fbx", 1e-4)])
def test_rigged_character_reads_back_its_rig_and_skin(character, name, tol):
    source = np.load(character / "character_source.npz")
    people = prepare_people(PeopleSources(characters=(str(character / name),)))  # FBX: converted by Blender first
    body, materials = byo.read_gltf_character(people.character_file(0), "guest")
    names = list(source["names"])
    assert set(names) <= set(body.skeleton.names)  # Mixamo names came back as the CMU ones
    floor = source["vertices"][:, 2].min()
    heads = np.array([body.skeleton.heads[body.skeleton.index(n)] for n in names])
    assert np.abs(heads - (source["heads"] - [0, 0, floor])).max() < tol
    dist, match = cKDTree(source["vertices"] - [0, 0, floor]).query(body.mesh.vertices)
    assert dist.max() < tol and len(np.unique(match)) == len(match)
    # Posed by the same walk frame, the file's skin (4 influences) agrees with the original.
    walk = retarget.retarget(locomotion.load_clip("deepmimic", "walk"), body.skeleton, 30.0).window(10, 11)
    ours = retarget.skin(body.mesh.vertices, body.weights, body.skeleton, walk.rotations, walk.root)[0]
    order = [names.index(n) for n in body.skeleton.names]
    reference = retarget.skin(source["vertices"][match] - [0, 0, floor], source["weights"][match][:, order],
                              body.skeleton, walk.rotations, walk.root)[0]
    assert np.percentile(np.linalg.norm(ours - reference, axis=1), 99) < 0.005
    assert materials[0].base_color == pytest.approx((0.2, 0.4, 0.6), abs=1e-3)
    if name.endswith(".fbx"):  # assembly itself never starts Blender
        with pytest.raises(byo.SourceError, match="converted to glTF before assembly"):
            byo.read_gltf_character(character / name, "guest")


def test_characters_join_the_cast_and_are_recorded(character):
    glb = str(character / "character.glb")
    scene = assemble(_people_only("room_0"), 2, 40, 30.0, n_actors=1, people=PeopleSources(characters=(glb,)))
    actor = scene.actors[0]
    assert len(actor.rest.vertices) == len(np.load(character / "character_source.npz")["vertices"])
    assert np.linalg.norm(np.diff(actor.root_path, axis=0), axis=1).sum() > 0.3  # it walks
    assert actor.vertex_frames[:, :, 2].min() > -0.005
    records = {a.source: a for a in scene.assets}
    assert glb in records and records[glb].licence == byo.USER_LICENCE
    assert not any("MakeHuman" in a.name for a in scene.assets)


def _mixamo_bvh(tmp_path: Path) -> Path:
    text = Path(motion_capture.CMU_BVH_FOLDER / "01_01.bvh").read_text()
    for old, new in (("Spine1", "Spine2"), ("JOINT Spine\n", "JOINT Spine1\n"), ("LowerBack", "Spine")):
        text = text.replace(old, new)
    for name in ("Hips", "Spine", "Neck", "Head", "Left", "Right"):
        text = text.replace(f"JOINT {name}", f"JOINT mixamorig:{name}").replace(f"ROOT {name}", f"ROOT mixamorig:{name}")
    path = tmp_path / "greeting.bvh"
    path.write_text(text)
    return path


def test_mixamo_named_bvh_retargets_like_the_cmu_original(tmp_path):
    path = _mixamo_bvh(tmp_path)
    assert "mixamorig:Spine2" in path.read_text()
    rng = np.random.default_rng(2)
    params = human_body.sample_shape_params(rng)
    body = clothing.dress(human_body.build_shape(params), clothing.sample_outfit(rng, params))
    ours = retarget.retarget(motion_capture.read_bvh(path, "user"), body.skeleton, 30.0)
    cmu = retarget.retarget(motion_capture.cmu_clip("01_01"), body.skeleton, 30.0)
    assert np.allclose(ours.rotations, cmu.rotations) and np.allclose(ours.root, cmu.root)
    scene = assemble(_people_only("room_0"), 4, 300, 30.0, n_actors=1, people=PeopleSources(motions=(str(path),)))
    acts = scene.params["actors"][0]["acts"]
    assert acts and {a["clip"] for a in acts} == {"greeting"}


def _synthetic_smplx(tmp_path: Path) -> tuple[Path, Path]:
    """A SMPL-X-format model made from a MakeHuman body (real SMPL-X files cannot ship), and an
    AMASS-format clip of random poses."""
    shape = human_body.build_shape(human_body.sample_shape_params(np.random.default_rng(5)))
    body_ids = human_body.load_base_mesh().vertex_groups["body"]
    verts = shape.vertices[body_ids]
    faces = human_body.compact(shape.vertices, human_body.group_triangles("body"))[1]
    names = list(byo.SMPLX_BODY_JOINTS) + [f"hand_{k}" for k in range(30)]
    target = []
    for j, name in enumerate(names):
        cmu = name if name in shape.skeleton.names else ("Head" if j < 25 else ("LeftHand" if j < 40 else "RightHand"))
        target.append(shape.skeleton.heads[shape.skeleton.index(cmu)])
    nearest = cKDTree(verts).query(np.array(target), k=8)[1]
    j_regressor = np.zeros((55, len(verts)))
    for j, rows in enumerate(nearest):
        j_regressor[j, rows] = 1.0 / 8
    cmu_to_smplx = {n: names.index(n) for n in names if n in shape.skeleton.names}
    fallback = {"LHipJoint": 0, "RHipJoint": 0, "Neck1": 12, "LThumb": 20, "LeftFingerBase": 20,
                "LeftHandFinger1": 20, "RThumb": 21, "RightFingerBase": 21, "RightHandFinger1": 21}
    weights = np.zeros((len(verts), 55))
    for b, bone in enumerate(shape.skeleton.names):
        weights[:, cmu_to_smplx.get(bone, fallback.get(bone, 0))] += shape.weights[body_ids, b]
    to_model = byo.Y_UP_TO_ACTOR.T  # actor -> SMPL model space (Y up, facing +Z)
    rng = np.random.default_rng(9)
    model = tmp_path / "SMPLX_TEST.npz"
    np.savez(model, v_template=verts @ to_model.T, f=faces, J_regressor=j_regressor, weights=weights,
             shapedirs=rng.normal(0, 0.005, (len(verts), 3, 10)), kintree_table=np.array([SMPLX_PARENTS, range(55)]))
    poses = rng.normal(0.0, 0.25, (24, 55, 3))
    poses[:, 0] = (Rotation.from_rotvec([np.pi / 2, 0, 0]) * Rotation.from_rotvec(rng.normal(0, 0.1, (24, 3)))).as_rotvec()
    clip = tmp_path / "amass_clip.npz"
    np.savez(clip, poses=poses.reshape(24, -1), trans=np.cumsum(rng.normal(0, 0.01, (24, 3)), axis=0),
             betas=rng.normal(0, 1, 10), mocap_frame_rate=30.0, gender="neutral")
    return model, clip


def _reference_lbs(model: byo.SmplxModel, betas, poses, trans) -> np.ndarray:
    """SMPL-X linear blend skinning written out the usual way (4x4 global joint transforms)."""
    v = model.v_template + model.shapedirs[:, :, :len(betas)] @ betas
    J = model.j_regressor @ v
    out = []
    for pose, t in zip(poses, trans):
        R = Rotation.from_rotvec(pose).as_matrix()
        G = np.zeros((len(J), 4, 4))
        for j, p in enumerate(model.parents):
            local = np.eye(4)
            local[:3, :3] = R[j]
            local[:3, 3] = J[j] - (J[p] if p >= 0 else 0.0)
            G[j] = local if p < 0 else G[p] @ local
        A = G.copy()
        A[:, :3, 3] -= np.einsum("jab,jb->ja", G[:, :3, :3], J)
        blended = np.einsum("vj,jab->vab", model.weights, A)
        out.append(np.einsum("vab,vb->va", blended[:, :3, :3], v) + blended[:, :3, 3] + t)
    return np.array(out)


def test_smplx_body_with_amass_motion_matches_reference_skinning(tmp_path):
    model_path, clip_path = _synthetic_smplx(tmp_path)
    model, clip = byo.read_smplx_model(model_path), byo.read_amass(clip_path)
    body, rest_joints = byo.smplx_body(model, clip.betas)
    motion = byo.amass_motion(clip, model, rest_joints, clip.fps)
    ours = retarget.skin(body.mesh.vertices, body.weights, body.skeleton, motion.rotations, motion.root)
    reference = _reference_lbs(model, clip.betas, clip.poses, clip.trans)
    assert np.abs(ours - reference).max() < 1e-6
    scene = assemble(_people_only("apartment_0"), 1, 60, 30.0, n_actors=1,
                     people=PeopleSources(smplx_model=str(model_path), amass=(str(clip_path),)))
    actor = scene.actors[0]
    assert len(actor.rest.vertices) == len(model.v_template)
    assert scene.occupancy.clearance_at(actor.vertex_frames[:, :, :2].mean(axis=1)).min() > 0.2
    soles = actor.rest.vertices[:, 2] < 0.02  # random poses may put a knee lower: the soles stand on the floor
    assert actor.vertex_frames[:, soles, 2].min() > -0.005


def test_bad_people_files_are_refused_with_the_reason(tmp_path):
    with pytest.raises(SpecError, match="no such file"):
        PeopleSources(characters=(str(tmp_path / "nobody.glb"),))
    (tmp_path / "mesh.obj").write_text("")
    with pytest.raises(SpecError, match="must be .glb, .gltf or .fbx"):
        PeopleSources(characters=(str(tmp_path / "mesh.obj"),))
    (tmp_path / "model.npz").write_bytes(b"")
    with pytest.raises(SpecError, match="need both"):
        PeopleSources(smplx_model=str(tmp_path / "model.npz"))
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", "--scene", "room_0", "--seed", "1", "--motion",
                             str(tmp_path / "walk.bvh")], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "walk.bvh: no such file" in result.stderr


def test_a_scene_spec_can_name_people_files(tmp_path, character):
    from dr_render.spec import parse_spec

    spec = load_spec("room_0")
    data = {"room": {"width_m": list(spec.width_m), "depth_m": list(spec.depth_m), "height_m": list(spec.height_m)},
            "people": {"characters": [str(character / "character.glb")], "motions": ["clips/wave.bvh"]}}
    (tmp_path / "clips").mkdir()
    (tmp_path / "clips" / "wave.bvh").write_text("HIERARCHY")
    parsed = parse_spec(data, str(tmp_path / "my_room.toml"))
    assert parsed.people.motions == (str(tmp_path / "clips" / "wave.bvh"),)  # relative to the spec file
    with pytest.raises(SpecError, match="unknown keys"):
        parse_spec({**data, "people": {"bodies": []}}, "x.toml")
