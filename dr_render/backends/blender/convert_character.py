"""``python -m dr_render.backends.blender.convert_character IN.fbx OUT.glb``: a rigged FBX
character re-saved as glTF binary by Blender's own importer and exporter, so that assembly
reads one format with numpy and never imports bpy itself."""

from __future__ import annotations

import sys


def convert(source: str, target: str) -> None:
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=source, automatic_bone_orientation=True)
    bpy.ops.export_scene.gltf(filepath=target, export_format="GLB", export_skins=True, export_animations=False,
                              export_morph=False, export_apply=False)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python -m dr_render.backends.blender.convert_character IN.fbx OUT.glb")
    convert(sys.argv[1], sys.argv[2])
