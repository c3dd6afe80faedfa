"""An assembled scene (and its camera path) as a USD stage, so it opens in other tools
(usd-core's ``pxr``; Blender, Houdini, Omniverse, usdview).

Layout: ``/World/Objects/<name>`` static meshes and ``/World/Actors/<name>`` meshes whose
points are time-sampled per frame (frames -1 .. N as time codes 0 .. N+1, like Blender's
frame numbers here), each with ``primvars:st`` where it has UVs, one GeomSubset per material
bound to a UsdPreviewSurface, and ``drrender:instanceId`` / ``drrender:category``
attributes; ``/World/Lights``; ``/World/Cameras/left|right`` (USD cameras look down -Z with
+Y up, as Blender's); Z up, metres. Textures inside Sweet Home 3D archives are copied into a
``textures/`` folder beside the file; the environment map is referenced where Blender keeps it.
"""

from __future__ import annotations

import importlib.util
import os
import re
from pathlib import Path

import numpy as np

from .assembly.types import AssembledScene, Light, Material, Mesh, TextureRef
from .cameras import VIEWS, StereoCameraPath, opencv_to_blender
from .errors import DrRenderError
from .io.archives import read_member

SENSOR_WIDTH_MM = 36.0


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt
    except ImportError as exc:
        raise DrRenderError("USD export needs usd-core: .venv/bin/pip install -e '.[usd]'") from exc
    return Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt


def _safe(name: str) -> str:
    """A valid USD prim name."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return name if not name[0].isdigit() else f"_{name}"


def _texture_file(ref: TextureRef, folder: Path) -> Path:
    if not ref.member:
        return Path(ref.archive)
    target = folder / f"{Path(ref.archive).stem}__{ref.member.replace('/', '__')}"
    if not target.exists():
        folder.mkdir(parents=True, exist_ok=True)
        target.write_bytes(read_member(ref.archive, ref.member))
    return target


def _environment_map(name: str) -> Path:
    """Where the bpy wheel keeps its bundled environment maps (found without importing bpy)."""
    spec = importlib.util.find_spec("bpy")
    root = Path(spec.origin).parent if spec and spec.origin else Path(".")
    found = sorted(root.glob(f"*/datafiles/studiolights/world/{name}.exr"))
    return found[0] if found else Path(f"{name}.exr")


def _material(stage, path: str, material: Material, texture_dir: Path, out_dir: Path):
    Gf, Sdf, _, _, _, UsdShade, _ = _pxr()
    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(material.roughness))
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(float(material.metallic))
    diffuse = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    diffuse.Set(Gf.Vec3f(*material.base_color))
    if material.kind == "glass":
        shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(float(1.0 - material.transmission))
        shader.CreateInput("ior", Sdf.ValueTypeNames.Float).Set(1.45)
    if material.kind == "emissive":
        shader.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*material.base_color))
    if material.texture is not None:
        reader = UsdShade.Shader.Define(stage, f"{path}/st_reader")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
        image = UsdShade.Shader.Define(stage, f"{path}/texture")
        image.CreateIdAttr("UsdUVTexture")
        file = _texture_file(material.texture, texture_dir)
        image.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(os.path.relpath(file, out_dir))
        image.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
        diffuse.ConnectToSource(image.ConnectableAPI(), "rgb")
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return mat


def _mesh(stage, path: str, mesh: Mesh, points, materials: list, instance_id: int, category: str):
    _, Sdf, _, UsdGeom, _, UsdShade, Vt = _pxr()
    geom = UsdGeom.Mesh.Define(stage, path)
    geom.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(points, np.float32)))
    geom.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(mesh.faces), 3, np.int32)))
    geom.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.faces.astype(np.int32).ravel()))
    geom.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if mesh.uv is not None:
        st = UsdGeom.PrimvarsAPI(geom).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
        st.Set(Vt.Vec2fArray.FromNumpy(mesh.uv.astype(np.float32)))
    prim = geom.GetPrim()
    prim.CreateAttribute("drrender:instanceId", Sdf.ValueTypeNames.Int).Set(int(instance_id))
    prim.CreateAttribute("drrender:category", Sdf.ValueTypeNames.String).Set(category)
    binding = UsdShade.MaterialBindingAPI
    if len(materials) == 1:
        binding.Apply(prim).Bind(materials[0])
    else:
        for k, mat in enumerate(materials):
            faces = np.nonzero(mesh.face_material == k)[0].astype(np.int32)
            if len(faces):
                subset = UsdGeom.Subset.CreateGeomSubset(geom, f"material_{k}", UsdGeom.Tokens.face,
                                                         Vt.IntArray.FromNumpy(faces), UsdShade.Tokens.materialBind)
                binding.Apply(subset.GetPrim()).Bind(mat)
    return geom


def _light(stage, path: str, light: Light):
    Gf, _, _, UsdGeom, UsdLux, _, _ = _pxr()
    if light.kind == "AREA":
        lux = UsdLux.RectLight.Define(stage, path)  # emits along its -Z: straight down, as in Blender
        lux.CreateWidthAttr(light.size_m)
        lux.CreateHeightAttr(light.size_m)
        lux.CreateIntensityAttr(light.power_w / light.size_m**2 / np.pi)
    elif light.kind == "POINT":
        lux = UsdLux.SphereLight.Define(stage, path)
        lux.CreateRadiusAttr(light.size_m)
        lux.CreateIntensityAttr(light.power_w / (4 * np.pi**2 * light.size_m**2))
    else:
        lux = UsdLux.DistantLight.Define(stage, path)
        lux.CreateAngleAttr(light.size_m)
        lux.CreateIntensityAttr(light.power_w)
    lux.CreateColorAttr(Gf.Vec3f(*light.color))
    xform = UsdGeom.Xformable(lux)
    xform.AddTranslateOp().Set(Gf.Vec3d(*light.position))
    if light.direction is not None:
        rotation = Gf.Rotation(Gf.Vec3d(0, 0, -1), Gf.Vec3d(*light.direction))
        xform.AddOrientOp().Set(Gf.Quatf(rotation.GetQuat()))


def _cameras(stage, path: StereoCameraPath):
    Gf, _, _, UsdGeom, _, _, _ = _pxr()
    intr = path.intrinsics
    for view in VIEWS:
        cam = UsdGeom.Camera.Define(stage, f"/World/Cameras/{view}")
        aperture_mm = SENSOR_WIDTH_MM
        cam.CreateHorizontalApertureAttr(aperture_mm / 10.0)  # USD apertures and focal lengths are in tenths of scene units
        cam.CreateVerticalApertureAttr(aperture_mm * intr.height / intr.width / 10.0)
        cam.CreateFocalLengthAttr(intr.fx * aperture_mm / intr.width / 10.0)
        cam.CreateClippingRangeAttr(Gf.Vec2f(0.01, 1000.0))
        op = cam.AddTransformOp()
        for frame in range(-1, path.n_frames + 1):
            matrix = opencv_to_blender(path.cam2world(view, frame))
            op.Set(Gf.Matrix4d(matrix.T.tolist()), frame + 1)  # USD matrices are row-vector: transposed


def export_usd(scene: AssembledScene, path: StereoCameraPath | None, out: str | Path) -> Path:
    """Write ``out`` (.usda text or .usd/.usdc binary) and return it."""
    Gf, Sdf, Usd, UsdGeom, UsdLux, _, Vt = _pxr()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Usd.Stage.CreateNew(str(out))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(scene.n_frames + 1)
    stage.SetTimeCodesPerSecond(scene.fps)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    world.GetPrim().SetCustomDataByKey("drrender:scene", scene.name)
    world.GetPrim().SetCustomDataByKey("drrender:seed", int(scene.seed))
    texture_dir = out.parent / "textures"
    materials = {name: _material(stage, f"/World/Materials/{_safe(name)}", m, texture_dir, out.parent)
                 for name, m in scene.materials.items()}
    for obj in scene.objects:
        _mesh(stage, f"/World/Objects/{_safe(obj.name)}", obj.mesh, obj.mesh.vertices,
              [materials[m] for m in obj.materials], obj.instance_id, obj.category)
    for actor in scene.actors:
        geom = _mesh(stage, f"/World/Actors/{_safe(actor.name)}", actor.rest, actor.vertex_frames[1],
                     [materials[m] for m in actor.materials], actor.instance_id, actor.category)
        points = geom.GetPointsAttr()
        for k, frame_points in enumerate(actor.vertex_frames):
            points.Set(Vt.Vec3fArray.FromNumpy(frame_points.astype(np.float32)), k)
    for light in scene.lights:
        _light(stage, f"/World/Lights/{_safe(light.name)}", light)
    if scene.world_hdri:
        dome = UsdLux.DomeLight.Define(stage, "/World/Lights/environment")
        dome.CreateTextureFileAttr(str(_environment_map(scene.world_hdri)))
        dome.CreateIntensityAttr(scene.world_strength)
        UsdGeom.Xformable(dome).AddRotateZOp().Set(scene.world_rotation_deg)
    if path is not None:
        _cameras(stage, path)
    stage.GetRootLayer().Save()
    return out
