"""Writes a rigged test character (a MakeHuman body on an armature with Mixamo bone names) as
GLB and FBX with Blender, and the body it was made from as .npz for the test to compare.

Usage: python tests/make_character.py OUT_DIR   (run in its own process: it imports bpy)
"""

import sys
from pathlib import Path

import numpy as np

from dr_render.assembly.people import clothing, human_body

CMU_TO_MIXAMO = {"LowerBack": "Spine", "Spine": "Spine1", "Spine1": "Spine2"}


def blender_xyz(actor_xyz: np.ndarray) -> np.ndarray:
    """Actor frame (forward, left, up) -> Blender world for a character facing -Y."""
    return np.stack([actor_xyz[:, 1], -actor_xyz[:, 0], actor_xyz[:, 2]], axis=1)


def main(out: Path) -> None:
    import bpy

    rng = np.random.default_rng(11)
    params = human_body.sample_shape_params(rng)
    body = clothing.dress(human_body.build_shape(params), clothing.sample_outfit(rng, params))
    sk = body.skeleton
    names = ["mixamorig:" + CMU_TO_MIXAMO.get(n, n) for n in sk.names]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    arm_data = bpy.data.armatures.new("rig")
    rig = bpy.data.objects.new("rig", arm_data)
    bpy.context.scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    heads, tails = blender_xyz(sk.heads), blender_xyz(sk.tails)
    bones = []
    for b, name in enumerate(names):
        bone = arm_data.edit_bones.new(name)
        bone.head, bone.tail = heads[b], tails[b] if np.linalg.norm(tails[b] - heads[b]) > 1e-4 else heads[b] + [0, 0, 0.02]
        bones.append(bone)
    for b, p in enumerate(sk.parents):
        if p >= 0:
            bones[b].parent = bones[p]
    bpy.ops.object.mode_set(mode="OBJECT")
    mesh = bpy.data.meshes.new("body")
    mesh.from_pydata(blender_xyz(body.mesh.vertices).tolist(), [], body.mesh.faces.tolist())
    mesh.shade_smooth()  # shared normals: the exporters keep one vertex per position
    obj = bpy.data.objects.new("body", mesh)
    bpy.context.scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("cloth")
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.2, 0.4, 0.6, 1.0)
    mesh.materials.append(mat)
    top4 = np.argsort(-body.weights, axis=1)[:, :4]
    groups = [obj.vertex_groups.new(name=n) for n in names]
    for v in range(len(body.mesh.vertices)):
        for b in top4[v]:
            if body.weights[v, b] > 0:
                groups[b].add([v], float(body.weights[v, b]), "REPLACE")
    obj.parent = rig
    obj.modifiers.new("rig", "ARMATURE").object = rig
    bpy.ops.export_scene.gltf(filepath=str(out / "character.glb"), export_format="GLB", export_skins=True,
                              export_animations=False)
    bpy.ops.export_scene.fbx(filepath=str(out / "character.fbx"), add_leaf_bones=False)
    np.savez(out / "character_source.npz", vertices=body.mesh.vertices, heads=sk.heads, names=np.array(sk.names),
             weights=body.weights)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
