"""Turns an ``AssembledScene`` and a ``StereoCameraPath`` into a bpy scene.

Frame numbering: sequence frame ``f`` is Blender frame ``f + FRAME_OFFSET``, so the extra
samples at frames -1 and N (which give flow at the ends) are Blender frames 0 and N + 1.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ...assembly.types import Actor, AssembledScene, Light, Mesh
from ...cameras import VIEWS, StereoCameraPath, opencv_to_blender
from .materials import COLOR_ATTRIBUTE, NEXT_ATTRIBUTE, PREV_ATTRIBUTE, REST_ATTRIBUTE, build_material

FRAME_OFFSET = 1
SENSOR_WIDTH_MM = 36.0


def _mesh_data(bpy, name: str, mesh: Mesh, rest: np.ndarray, positions: np.ndarray, materials: list):
    data = bpy.data.meshes.new(name)
    data.from_pydata(positions.tolist(), [], mesh.faces.tolist())
    data.polygons.foreach_set("material_index", mesh.face_material.astype(np.int32))
    for mat in materials:
        data.materials.append(mat)
    for name, values in ((REST_ATTRIBUTE, rest), (NEXT_ATTRIBUTE, positions), (PREV_ATTRIBUTE, positions)):
        attr = data.attributes.new(name, "FLOAT_VECTOR", "POINT")
        attr.data.foreach_set("vector", values.astype(np.float32).ravel())
    if mesh.colors is not None:
        colors = data.color_attributes.new(COLOR_ATTRIBUTE, "FLOAT_COLOR", "POINT")
        colors.data.foreach_set("color", np.column_stack([mesh.colors, np.ones(len(mesh.colors))]).astype(np.float32).ravel())
    if mesh.uv is not None:
        layer = data.uv_layers.new(name="UVMap")
        loop_vertices = np.empty(len(data.loops), np.int32)
        data.loops.foreach_get("vertex_index", loop_vertices)
        layer.data.foreach_set("uv", mesh.uv[loop_vertices].astype(np.float32).ravel())
    if mesh.smooth:
        data.shade_smooth()
        if mesh.sharp_angle_deg is not None:
            data.set_sharp_from_angle(angle=float(np.radians(mesh.sharp_angle_deg)))
    data.update()
    return data


def write_pc2(path: Path, frames: np.ndarray) -> None:
    """A PC2 point cache (the format of Blender's Mesh Cache modifier), one sample per frame."""
    frames = np.ascontiguousarray(frames, dtype="<f4")
    n_samples, n_points, _ = frames.shape
    with open(path, "wb") as fh:
        fh.write(b"POINTCACHE2\0" + struct.pack("<iiffi", 1, n_points, 0.0, 1.0, n_samples))
        fh.write(frames.tobytes())


def _add_actor(bpy, collection, actor: Actor, materials: dict, cache_dir: Path):
    """A deforming actor: its mesh is overwritten every frame from a PC2 cache, so the
    topology is constant and Cycles' vector pass includes the deformation."""
    data = _mesh_data(bpy, actor.name, actor.rest, actor.rest.vertices, actor.vertex_frames[FRAME_OFFSET],
                      [materials[m] for m in actor.materials])
    obj = bpy.data.objects.new(actor.name, data)
    obj.pass_index = actor.instance_id
    collection.objects.link(obj)
    cache = cache_dir / f"{actor.name}.pc2"
    write_pc2(cache, actor.vertex_frames)
    mod = obj.modifiers.new("motion", "MESH_CACHE")
    mod.cache_format = "PC2"
    mod.filepath = str(cache)
    mod.frame_start = 0.0  # PC2 sample k is Blender frame k
    mod.forward_axis, mod.up_axis = "POS_Y", "POS_Z"  # identity: the cache is in Blender's world axes
    return obj


def _add_light(bpy, collection, light: Light):
    data = bpy.data.lights.new(light.name, light.kind)
    data.energy = light.power_w
    data.color = light.color
    if light.kind == "AREA":
        data.shape = "SQUARE"
        data.size = light.size_m
    elif light.kind == "SUN":
        data.angle = float(np.radians(light.size_m))
    else:
        data.shadow_soft_size = light.size_m
    obj = bpy.data.objects.new(light.name, data)
    obj.location = light.position  # area lights emit along their local -Z: straight down
    if light.direction is not None:  # turn the local -Z onto the direction of travel
        from mathutils import Vector

        obj.rotation_mode = "QUATERNION"
        obj.rotation_quaternion = Vector((0.0, 0.0, -1.0)).rotation_difference(Vector(light.direction))
    collection.objects.link(obj)


def _add_world(bpy, scene, scene_data: AssembledScene) -> None:
    """A flat colour, or one of Blender's bundled environment maps turned about Z."""
    world = bpy.data.worlds.new(f"world_{scene.name}")
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = nodes["Background"]
    background.inputs["Color"].default_value = (*scene_data.world_color, 1.0)
    background.inputs["Strength"].default_value = scene_data.world_strength
    if scene_data.world_hdri:
        path = Path(bpy.utils.system_resource("DATAFILES", path="studiolights/world")) / f"{scene_data.world_hdri}.exr"
        if not path.is_file():
            raise FileNotFoundError(f"environment map {path} is not in this Blender's data files")
        texture = nodes.new("ShaderNodeTexEnvironment")
        texture.image = bpy.data.images.load(str(path), check_existing=True)
        mapping = nodes.new("ShaderNodeMapping")
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, float(np.radians(scene_data.world_rotation_deg)))
        coords = nodes.new("ShaderNodeTexCoord")
        links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
        links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
        links.new(texture.outputs["Color"], background.inputs["Color"])
    scene.world = world


def draw_paths(bpy, scene, scene_data: AssembledScene, path: StereoCameraPath) -> None:
    """Poly-line curves of the left camera's centre and of every actor's floor position, for
    the viewport only (hidden from rendering, so no pass sees them)."""
    tracks = {"path_camera": path.left_cam2world[:, :3, 3]}
    tracks.update({f"path_{a.name}": a.root_path + [0.0, 0.0, 0.02] for a in scene_data.actors})
    for name, points in tracks.items():
        curve = bpy.data.curves.new(name, "CURVE")
        curve.dimensions = "3D"
        spline = curve.splines.new("POLY")
        spline.points.add(len(points) - 1)
        spline.points.foreach_set("co", np.column_stack([points, np.ones(len(points))]).astype(np.float32).ravel())
        obj = bpy.data.objects.new(name, curve)
        obj.hide_render = True
        scene.collection.objects.link(obj)


def camera_name(scene, view: str) -> str:
    """Camera object names unique to the scene and ending in the view's multiview suffix."""
    return f"{scene.name}_cam{MULTIVIEW_SUFFIX[view]}"


MULTIVIEW_SUFFIX = {"left": "_left", "right": "_right"}


def _add_cameras(bpy, scene, path: StereoCameraPath) -> dict[str, object]:
    intr = path.intrinsics
    if abs(intr.cx - (intr.width - 1) / 2) > 1e-9 or abs(intr.cy - (intr.height - 1) / 2) > 1e-9 or intr.fx != intr.fy:
        raise ValueError("the Blender backend renders centred, square-pixel pinholes only")
    cams = {}
    for view in VIEWS:
        name = camera_name(scene, view)
        data = bpy.data.cameras.new(name)
        data.sensor_fit = "HORIZONTAL"
        data.sensor_width = SENSOR_WIDTH_MM
        data.lens = intr.fx * SENSOR_WIDTH_MM / intr.width
        data.clip_start, data.clip_end = 0.01, 1000.0
        obj = bpy.data.objects.new(name, data)
        if obj.name != name:
            raise RuntimeError(f"an object named {name!r} already exists; multiview needs exact camera names")
        obj.rotation_mode = "QUATERNION"
        scene.collection.objects.link(obj)
        for frame in range(-1, path.n_frames + 1):
            obj.matrix_world = _matrix(opencv_to_blender(path.cam2world(view, frame)))
            obj.keyframe_insert("location", frame=frame + FRAME_OFFSET)
            obj.keyframe_insert("rotation_quaternion", frame=frame + FRAME_OFFSET)
        cams[view] = obj
    return cams


def _matrix(array: np.ndarray):
    from mathutils import Matrix

    return Matrix(array.tolist())


def set_neighbour_positions(obj, actor: Actor, frame: int) -> None:
    """Point the actor's next/previous-position attributes at frames ``frame`` +- 1 (the mesh
    cache moves the vertices; the attributes ride along on the base mesh)."""
    data = obj.data
    data.attributes[NEXT_ATTRIBUTE].data.foreach_set(
        "vector", actor.vertex_frames[frame + 1 + FRAME_OFFSET].astype(np.float32).ravel())
    data.attributes[PREV_ATTRIBUTE].data.foreach_set(
        "vector", actor.vertex_frames[frame - 1 + FRAME_OFFSET].astype(np.float32).ravel())
    data.update()


def build_scene(bpy, scene, scene_data: AssembledScene, path: StereoCameraPath,
                cache_dir: Path) -> tuple[dict[str, object], list]:
    """Fill ``scene`` (empty); returns the camera object per view and the actor objects (in
    ``scene_data.actors`` order)."""
    materials = {name: build_material(bpy, m) for name, m in scene_data.materials.items()}
    collection = scene.collection
    for item in scene_data.objects:
        data = _mesh_data(bpy, item.name, item.mesh, item.mesh.vertices, item.mesh.vertices,
                          [materials[m] for m in item.materials])
        obj = bpy.data.objects.new(item.name, data)
        obj.pass_index = item.instance_id
        collection.objects.link(obj)
    actor_objects = [_add_actor(bpy, collection, actor, materials, cache_dir) for actor in scene_data.actors]
    for light in scene_data.lights:
        _add_light(bpy, collection, light)
    _add_world(bpy, scene, scene_data)
    scene.frame_start = FRAME_OFFSET
    scene.frame_end = path.n_frames - 1 + FRAME_OFFSET
    scene.render.fps = int(round(path.fps))
    return _add_cameras(bpy, scene, path), actor_objects
