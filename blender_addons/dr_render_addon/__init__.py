"""dr-render in Blender's UI: a sidebar panel (3D view > dr-render) to choose a scene spec
and seed, assemble it into the open file (room, furniture, actors with their animation, the
stereo rig, the camera and actor paths drawn as curves), scrub the timeline, render a preview
frame with all ground truth, or render the whole sequence to the CLI's output layout.

Every operator calls the dr_render package, exactly as the CLI does; there is no logic here.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import bpy

bl_info = {  # legacy add-on installs; Blender 4.2+ reads blender_manifest.toml
    "name": "dr-render", "author": "dr-render developers", "version": (0, 1, 0), "blender": (4, 2, 0),
    "location": "View3D > Sidebar > dr-render", "category": "Render",
    "description": "Assemble, inspect and render Dynamic-Replica-style stereo sequences",
}

_SESSIONS: dict[str, tuple] = {}  # scene name -> (plan, settings, renderer, output folder) of assembled sequences


def _scene_items(_self, _context):
    from dr_render.spec import known_scenes

    return [(name, name, "") for name in known_scenes()]


def _trajectory_items(_self, _context):
    from dr_render.trajectory import AUTO, known_presets

    return [(AUTO, "auto (by seed)", "")] + [(name, name, "") for name in known_presets()]


class DRRenderSettings(bpy.types.PropertyGroup):
    scene_name: bpy.props.EnumProperty(name="Scene", items=_scene_items)
    seed: bpy.props.IntProperty(name="Seed", default=0, min=0)
    preset: bpy.props.EnumProperty(name="Preset", items=[("preview", "preview", ""), ("paper", "paper", "")])
    frames: bpy.props.IntProperty(name="Frames", default=0, min=0, description="0: the preset's")
    width: bpy.props.IntProperty(name="Width", default=0, min=0, description="0: the preset's")
    height: bpy.props.IntProperty(name="Height", default=0, min=0, description="0: the preset's")
    samples: bpy.props.IntProperty(name="Samples", default=0, min=0, description="0: the preset's")
    trajectory: bpy.props.EnumProperty(name="Camera path", items=_trajectory_items)
    output: bpy.props.StringProperty(name="Output", subtype="DIR_PATH", default="//dr_render_out")


def _settings(props: DRRenderSettings):
    from dr_render.settings import settings_for

    return settings_for(props.preset, n_frames=props.frames or None, width=props.width or None,
                        height=props.height or None, samples=props.samples or None, trajectory=props.trajectory)


def _output_dir(props: DRRenderSettings) -> Path:
    """Where the sequence of the chosen scene and seed is written (the CLI's layout)."""
    return Path(bpy.path.abspath(props.output)) / f"{props.scene_name}_seed{props.seed}"


def assemble(props: DRRenderSettings):
    """Plan the sequence and build it into a new scene of the open file; returns that scene."""
    from dr_render.backends.blender.renderer import BlenderRenderer
    from dr_render.pipeline import plan_sequence

    settings = _settings(props)
    plan = plan_sequence(props.scene_name, props.seed, settings)
    name = f"dr_{plan.scene.name}_seed{plan.scene.seed}"
    out = _output_dir(props)
    out.mkdir(parents=True, exist_ok=True)
    renderer = BlenderRenderer(plan.scene, plan.path, settings, out / "render.log", scene_name=name)
    renderer.draw_paths(plan.scene, plan.path)
    for key in DRRenderSettings.__annotations__:  # the new scene's panel shows what built it
        setattr(renderer.scene.dr_render, key, getattr(props, key))
    _SESSIONS[renderer.scene.name] = (plan, settings, renderer, out)
    return renderer.scene


class DRRENDER_OT_assemble(bpy.types.Operator):
    bl_idname = "dr_render.assemble"
    bl_label = "Assemble scene"
    bl_description = "Build the chosen scene spec and seed into a new scene of this file"

    def execute(self, context):
        scene = assemble(context.scene.dr_render)
        if context.window is not None:
            context.window.scene = scene
        self.report({"INFO"}, f"assembled {scene.name}")
        return {"FINISHED"}


class DRRENDER_OT_render_frame(bpy.types.Operator):
    bl_idname = "dr_render.render_frame"
    bl_label = "Render preview frame"
    bl_description = "Render the current frame with all ground truth into the output folder"

    def execute(self, context):
        from dr_render.backends.blender.scene_builder import FRAME_OFFSET
        from dr_render.pipeline import render_sequence

        session = _SESSIONS.get(context.scene.name)
        if session is None:
            self.report({"ERROR"}, "assemble a scene first (this scene was not assembled by dr-render)")
            return {"CANCELLED"}
        plan, settings, renderer, out = session
        frame = min(max(context.scene.frame_current - FRAME_OFFSET, 0), settings.n_frames - 1)
        report = render_sequence(plan, settings, out, frames=[frame], renderer=renderer, progress=False)
        self.report({"INFO"}, f"frame {frame} -> {report.out_dir}")
        return {"FINISHED"}


class DRRENDER_OT_render_sequence(bpy.types.Operator):
    bl_idname = "dr_render.render_sequence"
    bl_label = "Render sequence"
    bl_description = "Render every frame with the dr-render CLI in a separate process (the open file is untouched)"

    def execute(self, context):
        props = context.scene.dr_render
        settings = _settings(props)
        out = _output_dir(props)
        cmd = [sys.executable, "-m", "dr_render.cli", "--scene", props.scene_name, "--seed", str(props.seed),
               "--preset", props.preset, "--frames", str(settings.n_frames), "--resolution",
               f"{settings.width}x{settings.height}", "--samples", str(settings.samples), "--trajectory",
               settings.trajectory, "--out", str(out), "--quiet"]
        result = subprocess.run(cmd, capture_output=True, text=True)
        if result.returncode != 0:
            self.report({"ERROR"}, result.stderr.strip().splitlines()[-1] if result.stderr else "dr-render failed")
            return {"CANCELLED"}
        self.report({"INFO"}, result.stdout.strip())
        return {"FINISHED"}


class DRRENDER_PT_panel(bpy.types.Panel):
    bl_label = "dr-render"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "dr-render"

    def draw(self, context):
        props = context.scene.dr_render
        col = self.layout.column()
        for name in ("scene_name", "seed", "preset", "trajectory", "frames", "width", "height", "samples", "output"):
            col.prop(props, name)
        col.operator(DRRENDER_OT_assemble.bl_idname)
        col.operator(DRRENDER_OT_render_frame.bl_idname)
        col.operator(DRRENDER_OT_render_sequence.bl_idname)


CLASSES = (DRRenderSettings, DRRENDER_OT_assemble, DRRENDER_OT_render_frame, DRRENDER_OT_render_sequence,
           DRRENDER_PT_panel)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.dr_render = bpy.props.PointerProperty(type=DRRenderSettings)


def unregister() -> None:
    del bpy.types.Scene.dr_render
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
    _SESSIONS.clear()
