"""The Blender add-on, headless with bpy: registers and unregisters cleanly, assembles a scene
into the open file and renders a preview frame whose ground truth equals the CLI's."""

import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.render

ADDONS = Path(__file__).resolve().parent.parent / "blender_addons"


@pytest.fixture
def addon():
    import bpy

    sys.path.insert(0, str(ADDONS))
    import dr_render_addon

    dr_render_addon.register()
    yield dr_render_addon, bpy
    dr_render_addon.unregister()
    sys.path.remove(str(ADDONS))


def test_manifest_names_the_extension():
    import tomllib

    manifest = tomllib.loads((ADDONS / "dr_render_addon" / "blender_manifest.toml").read_text())
    assert manifest["type"] == "add-on" and manifest["id"] == "dr_render" and manifest["blender_version_min"] >= "4.2.0"


def test_register_and_unregister_cleanly():
    import bpy

    sys.path.insert(0, str(ADDONS))
    try:
        import dr_render_addon

        for _ in range(2):  # twice: registration must leave nothing behind
            dr_render_addon.register()
            assert hasattr(bpy.types.Scene, "dr_render") and hasattr(bpy.ops.dr_render, "assemble")
            assert "DRRENDER_PT_panel" in dir(bpy.types)
            dr_render_addon.unregister()
            assert not hasattr(bpy.types.Scene, "dr_render")
            assert "DRRENDER_PT_panel" not in dir(bpy.types)
    finally:
        sys.path.remove(str(ADDONS))


def test_operators_assemble_and_render_a_frame_like_the_cli(addon, cli_sequence, tmp_path):
    module, bpy = addon
    props = bpy.context.scene.dr_render
    props.scene_name, props.seed, props.preset = "apartment_0", 5, "preview"
    props.frames, props.width, props.height, props.samples = 3, 96, 72, 16
    props.output = str(tmp_path)
    assert bpy.ops.dr_render.assemble() == {"FINISHED"}
    scene = next(s for s in bpy.data.scenes if s.name.startswith("dr_apartment_0_seed5"))
    names = {obj.name.split(".")[0] for obj in scene.objects}  # Blender adds .001 where the file has the name
    from dr_render.backends.blender.scene_builder import STATIC_NAME  # everything static is one object

    assert {f"{scene.name}_cam_left", f"{scene.name}_cam_right", "path_camera", f"{scene.name}_{STATIC_NAME}"} <= names
    assert any(n.startswith("person_") for n in names)
    cam = scene.objects[f"{scene.name}_cam_left"]
    assert cam.animation_data is not None  # the rig is animated: scrub the timeline
    scene.frame_set(2)  # sequence frame 1
    with bpy.context.temp_override(scene=scene):
        assert bpy.ops.dr_render.render_frame() == {"FINISHED"}
    from dr_render.io.sequence import Sequence

    ours = Sequence(tmp_path / "apartment_0_seed5")
    assert ours.metadata["identity"] == cli_sequence.metadata["identity"]
    assert not ours.metadata["status"]["complete"]  # one frame of three
    for view in ("left", "right"):
        for kind in ("depth", "instance", "flow_fwd", "flow_bwd", "disparity", "mask", "semantic", "scene_flow_fwd"):
            assert np.array_equal(ours.load(view, kind, 1), cli_sequence.load(view, kind, 1)), (view, kind)
        assert not ours.layout.path(view, "depth", 0).exists()
    # Render sequence: the CLI in a separate process completes the same folder.
    assert bpy.ops.dr_render.render_sequence() == {"FINISHED"}
    done = Sequence(tmp_path / "apartment_0_seed5")
    assert done.metadata["status"]["complete"] and done.metadata["status"]["frames_rendered_last_run"] == 2
    assert np.array_equal(done.load("right", "flow_fwd", 0), cli_sequence.load("right", "flow_fwd", 0))
