"""USD export: the stage reopens with usd-core and holds the same objects, motion and cameras."""

import subprocess
import sys

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdShade

from dr_render.pipeline import plan_sequence
from dr_render.settings import settings_for
from dr_render.usd import export_usd


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    plan = plan_sequence("apartment_0", 3, settings_for("preview", n_frames=3))
    out = export_usd(plan.scene, plan.path, tmp_path_factory.mktemp("usd") / "scene.usda")
    return plan, Usd.Stage.Open(str(out)), out


def test_the_stage_holds_every_object_with_its_geometry_and_ids(exported):
    plan, stage, out = exported
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    meshes = {p.GetName(): p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)}
    for obj in plan.scene.objects:
        prim = meshes[obj.name]
        points = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get())
        assert np.allclose(points, obj.mesh.vertices, atol=1e-5)
        assert np.array_equal(np.array(UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Get()), obj.mesh.faces.ravel())
        assert prim.GetAttribute("drrender:instanceId").Get() == obj.instance_id
        assert prim.GetAttribute("drrender:category").Get() == obj.category
    textured = [m for m in plan.scene.materials.values() if m.texture is not None]
    for m in textured:
        shader = UsdShade.Shader(stage.GetPrimAtPath(f"/World/Materials/{m.name}/texture"))
        assert (out.parent / shader.GetInput("file").Get().path).is_file()
    assert len(meshes) == len(plan.scene.objects) + len(plan.scene.actors)


def test_actor_points_are_time_sampled_per_frame(exported):
    plan, stage, _ = exported
    for actor in plan.scene.actors:
        points = UsdGeom.Mesh(stage.GetPrimAtPath(f"/World/Actors/{actor.name}")).GetPointsAttr()
        for k in range(len(actor.vertex_frames)):
            assert np.allclose(np.array(points.Get(k)), actor.vertex_frames[k], atol=1e-5)


def test_cameras_sit_where_the_path_puts_them_and_look_along_its_z(exported):
    plan, stage, _ = exported
    for view in ("left", "right"):
        cam = UsdGeom.Camera(stage.GetPrimAtPath(f"/World/Cameras/{view}"))
        for frame in range(-1, plan.path.n_frames + 1):
            m = np.array(cam.ComputeLocalToWorldTransform(frame + 1)).T  # back to column vectors
            c2w = plan.path.cam2world(view, frame)
            assert np.allclose(m[:3, 3], c2w[:3, 3], atol=1e-6)
            assert np.allclose(-m[:3, 2], c2w[:3, 2], atol=1e-6)   # USD cameras look down -Z
            assert np.allclose(-m[:3, 1], c2w[:3, 1], atol=1e-6)   # and have +Y up (OpenCV: y down)
        gf = cam.GetCamera(0)
        fx = gf.focalLength / gf.horizontalAperture * plan.path.intrinsics.width
        assert fx == pytest.approx(plan.path.intrinsics.fx, rel=1e-6)


def test_the_command_line_writes_a_binary_stage(tmp_path):
    out = tmp_path / "room.usdc"
    subprocess.run([sys.executable, "-m", "dr_render.cli", "usd", "--scene", "room_1", "--seed", "2", "--frames", "2",
                    "--out", str(out)], check=True, capture_output=True, timeout=300)
    stage = Usd.Stage.Open(str(out))
    assert stage.GetPrimAtPath("/World/Cameras/left").IsValid()
    result = subprocess.run([sys.executable, "-m", "dr_render.cli", "usd", "--scene", "room_1"], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 2 and "--scene and --seed" in result.stderr
