"""Cycles renderer for one sequence: one Blender scene, one render call per view and frame."""

from __future__ import annotations

import contextlib
import os
from dataclasses import replace
import sys
import tempfile
from pathlib import Path

import numpy as np

from ...annotations import RenderedView
from ...assembly.types import AssembledScene
from ...cameras import VIEWS, StereoCameraPath
from ...errors import DrRenderError
from ...io.exr import read_exr_header
from ...settings import RenderSettings
from . import import_bpy
from .materials import GROUND_TRUTH_AOVS, INSTANCE_ATTRIBUTE, NEXT_ATTRIBUTE, NORMAL_AOV, PREV_ATTRIBUTE
from .passes import decode_aov_vector, decode_depth, decode_flow, decode_instance_ids, read_cycles_exr
from .scene_builder import FRAME_OFFSET, MULTIVIEW_SUFFIX, build_scene, draw_paths, set_neighbour_positions

GPU_BACKENDS = ("OPTIX", "CUDA", "HIP", "ONEAPI", "METAL")


@contextlib.contextmanager
def _output_to(log_path: Path):
    """Send Blender's C-level stdout/stderr chatter to a log file for the duration."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(log_path, "ab") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def _select_gpu(bpy, scene) -> str | None:
    """The first GPU backend Cycles has a device for (enabled on ``scene``), or None."""
    prefs = bpy.context.preferences.addons["cycles"].preferences
    for backend in GPU_BACKENDS:
        try:
            prefs.compute_device_type = backend
        except TypeError:
            continue
        prefs.get_devices()
        devices = [d for d in prefs.devices if d.type == backend]
        if devices:
            for d in prefs.devices:
                d.use = d.type == backend
            scene.cycles.device = "GPU"
            return backend
    return None


def configure_sampling(scene, settings: RenderSettings) -> None:
    """The levers of noise against time (samples, bounces, denoiser...): those of the image
    layer only, so they can be set again between renders of one scene (bench/quality_curve.py)."""
    cyc = scene.cycles
    cyc.samples = settings.samples
    cyc.use_adaptive_sampling = settings.adaptive_threshold > 0
    if settings.adaptive_threshold > 0:
        cyc.adaptive_threshold = settings.adaptive_threshold
    cyc.diffuse_bounces, cyc.glossy_bounces = settings.diffuse_bounces, settings.glossy_bounces
    cyc.caustics_reflective = cyc.caustics_refractive = settings.caustics
    cyc.blur_glossy = settings.filter_glossy
    cyc.sample_clamp_indirect = settings.clamp_indirect
    cyc.use_light_tree = settings.light_tree
    cyc.use_guiding = settings.path_guiding
    cyc.use_denoising = settings.denoise
    cyc.denoising_input_passes = "RGB_ALBEDO_NORMAL"
    cyc.denoising_quality = settings.denoise_quality
    cyc.denoising_prefilter = settings.denoise_prefilter


def configure_cycles(bpy, scene, settings: RenderSettings) -> str:
    """Apply render settings; returns the compute device used ('CPU' or the GPU backend)."""
    scene.render.engine = "CYCLES"
    device = _select_gpu(bpy, scene) if settings.device in ("auto", "gpu") else None
    if device is None and settings.device == "gpu":
        raise DrRenderError("--device gpu: Cycles found no CUDA, OptiX, HIP, oneAPI or Metal device; use --device cpu")
    if device is None:
        device = scene.cycles.device = "CPU"
    cyc = scene.cycles
    configure_sampling(scene, settings)
    cyc.denoiser = "OPENIMAGEDENOISE"
    cyc.seed = 0
    cyc.use_animated_seed = False
    cyc.filter_width = settings.filter_width_px
    render = scene.render
    render.resolution_x, render.resolution_y, render.resolution_percentage = settings.width, settings.height, 100
    render.pixel_aspect_x = render.pixel_aspect_y = 1.0
    render.use_motion_blur = False  # the vector pass exists only without motion blur
    render.film_transparent = False
    if settings.threads > 0:
        render.threads_mode, render.threads = "FIXED", settings.threads
    else:
        render.threads_mode = "AUTO"
    scene.view_settings.view_transform = "Standard"
    # Only moving objects are synced again between calls (about 1 s saved per view layer and
    # call on the furnished rooms); needs identical AOVs on both layers (see _configure_layers).
    render.use_persistent_data = settings.persistent_data
    # With persistent data Cycles would keep the viewport's dynamic (refitted) BVH, whose
    # images took 10-15% longer to trace here; a static one is rebuilt where something moved.
    cyc.debug_bvh_type = "STATIC_BVH"
    render.use_multiview = settings.multiview
    if settings.multiview:  # one call renders a view per camera, found by name suffix
        render.views_format = "MULTIVIEW"
        for view in VIEWS:
            render.views[view].camera_suffix = MULTIVIEW_SUFFIX[view]
    _configure_layers(scene, settings)
    fmt = render.image_settings
    fmt.media_type = "MULTI_LAYER_IMAGE"  # Blender 5.0: choose the media type before the format
    fmt.file_format = "OPEN_EXR_MULTILAYER"
    fmt.color_depth = "32"
    fmt.exr_codec = "ZIP"
    return device


BEAUTY_LAYER, TRUTH_LAYER = "ViewLayer", "GroundTruth"
METER_SAMPLES = 4  # denoised, its log-average luminance was within 0.005 EV of the full image's (5 scenes)


def _configure_layers(scene, settings: RenderSettings) -> None:
    """Two view layers rendered by one call: the beauty image with all samples, and the
    ground truth from a single sample. Cycles' first sample passes through the pixel centre,
    so depth, ids, vectors and AOVs there are exact at the pixel centre, silhouettes included
    (vectors averaged over many samples would blend foreground and background motion).

    Both layers declare the same AOVs although only the ground truth's are read: with
    persistent data, bpy 5.0.1 keeps the film's AOV layout of the first layer for the
    second, so differing lists leave the truth's AOVs empty or scramble the beauty image."""
    beauty = scene.view_layers[0]
    beauty.name = BEAUTY_LAYER
    beauty.use_pass_z = beauty.use_pass_vector = False
    truth = scene.view_layers.new(TRUTH_LAYER)
    truth.samples = 1
    truth.cycles.use_denoising = False
    truth.use_pass_z = truth.use_pass_vector = True
    for layer in (beauty, truth):
        for name, kind in GROUND_TRUTH_AOVS.items():
            aov = layer.aovs.add()
            aov.name, aov.type = name, kind


class BlenderRenderer:
    """Holds the Blender scene of one sequence; ``render_frame`` renders both views of a frame.

    By default it starts from Blender's empty factory file (the CLI's own process); with
    ``scene_name`` it adds a new scene of that name to the file that is open (the add-on),
    leaving everything else in it alone."""

    def __init__(self, scene_data: AssembledScene, path: StereoCameraPath, settings: RenderSettings, log_path: Path,
                 scene_name: str | None = None):
        self._bpy = bpy = import_bpy()
        self._log_path = log_path
        self._tmp = tempfile.TemporaryDirectory(prefix="dr-render-")
        with _output_to(log_path):
            if scene_name is None:
                bpy.ops.wm.read_factory_settings(use_empty=True)
                self.scene = bpy.context.scene
            else:
                self.scene = bpy.data.scenes.new(scene_name)
            self.device = configure_cycles(bpy, self.scene, settings)
            self._cameras, self._actor_objects = build_scene(bpy, self.scene, scene_data, path, Path(self._tmp.name))
        self._actors = scene_data.actors
        self._multiview = settings.multiview
        # With camera effects the caller sets the phone's shutter (frames): the image is then
        # exposed over it (motion blur) in a call of its own; the ground truth, from a second
        # call without blur, stays that of the frame's centre (Cycles has no vector pass under blur).
        self.shutter_frames = 0.0
        self.blender_version = bpy.app.version_string

    def draw_paths(self, scene_data: AssembledScene, path: StereoCameraPath) -> None:
        """Camera and actor paths as curves in the viewport (never rendered)."""
        draw_paths(self._bpy, self.scene, scene_data, path)

    def meter(self, frame: int) -> RenderedView:
        """The left view of ``frame`` at ``METER_SAMPLES`` and without blur: what the sequence's
        exposure, and from it the phone's shutter, is metered from before any image is made."""
        self._pose(frame)
        cycles, shutter = self.scene.cycles, self.shutter_frames
        samples, cycles.samples, self.shutter_frames = cycles.samples, min(cycles.samples, METER_SAMPLES), 0.0
        try:
            stems = self._render_calls(Path(self._tmp.name), {"left": "meter"})["left"]
        finally:
            cycles.samples, self.shutter_frames = samples, shutter
        view = "_left" if self._multiview else ""  # multiview writes <name>_<view>.exr for both views
        return _decode([Path(self._tmp.name) / f"{stem}{view}.exr" for stem in stems])

    def _pose(self, frame: int) -> None:
        for obj, actor in zip(self._actor_objects, self._actors):
            set_neighbour_positions(obj, actor, frame)
        self.scene.frame_set(frame + FRAME_OFFSET)

    def render_frame(self, frame: int, views: tuple[str, ...] = VIEWS) -> dict[str, RenderedView]:
        """Both views of ``frame`` (or those named: benches measuring one view)."""
        self._pose(frame)
        tmp = Path(self._tmp.name)
        if self._multiview:  # Blender writes <name>_<view>.exr for each view
            stems = self._render_calls(tmp, {"left": "frame"})["left"]
            views = {view: _decode([tmp / f"{stem}_{view}.exr" for stem in stems]) for view in VIEWS}
            # Each view's header carries the time of the whole call: count it once.
            views["right"] = replace(views["right"], render_seconds=0.0)
            return views
        stems = self._render_calls(tmp, {view: view for view in views})
        return {view: _decode([tmp / f"{stem}.exr" for stem in stems[view]]) for view in views}

    def _render_calls(self, folder: Path, names: dict[str, str]) -> dict[str, list[str]]:
        """Render the frame from each view's camera into ``folder`` as ``names[view]``: both
        layers in one call, or, with motion blur, the image blurred and then the ground truth
        sharp; the file stems written per view. With blur the views' images come first and then
        their ground truth: each switch of blur on or off rebuilds the room's BVH (0.1 s here)."""
        bpy, scene = self._bpy, self.scene
        image, truth = scene.view_layers[BEAUTY_LAYER], scene.view_layers[TRUTH_LAYER]
        calls = [("", True, True, 0.0)] if not self.shutter_frames else [
            ("_image", True, False, self.shutter_frames), ("_truth", False, True, 0.0)]
        stems: dict[str, list[str]] = {view: [] for view in names}
        for suffix, with_image, with_truth, shutter in calls:
            image.use, truth.use = with_image, with_truth
            scene.render.use_motion_blur = shutter > 0
            if shutter > 0:
                scene.render.motion_blur_shutter, scene.render.motion_blur_position = shutter, "CENTER"
            for view, name in names.items():
                scene.camera = self._cameras[view]
                stems[view].append(name + suffix)
                scene.render.filepath = str(folder / f"{name}{suffix}.exr")
                with _output_to(self._log_path):
                    bpy.ops.render.render(write_still=True, scene=scene.name)
        return stems

    def close(self) -> None:
        self._tmp.cleanup()


def _decode(exr_paths: list[Path]) -> RenderedView:
    """One view from the EXR(s) of its render calls (the layers may come in separate files)."""
    layers, header = {}, {}
    for path in exr_paths:
        layers |= read_cycles_exr(path)
        header |= read_exr_header(path)
    beauty, truth = layers[BEAUTY_LAYER], layers[TRUTH_LAYER]
    flow_fwd, flow_bwd = decode_flow(truth["Vector"])
    seconds = sum(_seconds(header.get(f"cycles.{layer}.total_time", "0")) for layer in (BEAUTY_LAYER, TRUTH_LAYER))
    return RenderedView(
        rgb_linear=np.ascontiguousarray(beauty["Combined"][..., :3], dtype=np.float32),
        depth_m=decode_depth(truth["Depth"]),
        flow_fwd_px=flow_fwd,
        flow_bwd_px=flow_bwd,
        instance_id=decode_instance_ids(truth[INSTANCE_ATTRIBUTE]),
        next_position_world=decode_aov_vector(truth[NEXT_ATTRIBUTE]),
        prev_position_world=decode_aov_vector(truth[PREV_ATTRIBUTE]),
        normal_world=decode_aov_vector(truth[NORMAL_AOV]),
        render_seconds=seconds,
        image_trace_seconds=_seconds(header.get(f"cycles.{BEAUTY_LAYER}.render_time", "0")),
        sync_seconds=sum(_seconds(header.get(f"cycles.{layer}.synchronization_time", "0"))
                         for layer in (BEAUTY_LAYER, TRUTH_LAYER)),
    )


def _seconds(duration: str) -> float:
    """Cycles' '[HH:]MM:SS.ss' durations in seconds."""
    total = 0.0
    for part in str(duration).split(":"):
        total = total * 60.0 + float(part)
    return total
