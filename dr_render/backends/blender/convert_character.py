"""``python -m dr_render.backends.blender.convert_character IN.fbx OUT.glb``: a rigged FBX
character re-saved as glTF binary by Blender's own importer and exporter, so that assembly
reads one format with numpy and never imports bpy itself. ``fbx_to_glb`` runs it in a child
process (bpy stays out of the caller) before assembly (pipeline.prepare_people)."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import tempfile
from pathlib import Path

from ...errors import DrRenderError


class ConversionError(DrRenderError):
    pass


def fbx_to_glb(path: Path) -> Path:
    """The FBX converted to glTF binary by Blender in a child process (cached by content)."""
    digest = hashlib.sha1(path.read_bytes()).hexdigest()[:16]
    out = Path(tempfile.gettempdir()) / f"dr-render-character-{digest}.glb"
    if not out.is_file():
        result = subprocess.run([sys.executable, "-m", __name__, str(path), str(out)], capture_output=True, text=True)
        if result.returncode != 0 or not out.is_file():
            raise ConversionError(f"{path}: Blender could not convert it to glTF: {result.stderr.strip()[-400:]}")
    return out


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
