"""Scenes and camera paths built by hand for tests with known answers."""

from __future__ import annotations

from collections import Counter
from functools import lru_cache
from pathlib import Path

import numpy as np

from dr_render.assembly import meshes
from dr_render.assembly.types import AssembledScene, Light, Material, OccupancyGrid, StaticObject
from dr_render.cameras import Intrinsics, StereoCameraPath, look_at
from dr_render.io.layout import SequenceLayout
from dr_render.settings import RenderSettings
from dr_render.spec import known_scenes, load_spec

@lru_cache(maxsize=3)
def furnished_scenes(seed: int) -> tuple[AssembledScene, ...]:
    """Every named scene assembled at ``seed`` (2 frames at 30 fps), once per test session: the
    interiors, catalogue and determinism tests read the same assemblies (each costs ~1.5 s)."""
    from dr_render.assembly import assemble

    return tuple(assemble(load_spec(name), seed, 2, 30.0) for name in known_scenes())


# Clean images (no motion blur, no camera images) and lossless float32 files: the renders of the
# tests check the renderer's own ground truth, to tighter bounds than the default float24's
# rounding (2^-16); the camera effects and the precisions have their own tests, and the CLI
# fixtures render with the defaults.
TINY = RenderSettings(width=64, height=48, n_frames=3, fps=30.0, samples=16, denoise=True, threads=2,
                      camera_effects="clean", precision="float32")
# The real CLI on a tiny setting (96x72, 3 frames): apartment_0, seed 5, with its sampled actors.
# (Seed 3's camera now stands in the annex beside the doorway: the right camera sees the
# shared wall's far side that the left sees past, which validate's one-sided visibility check
# cannot tell from a mismatch; docs/VALIDATION.md.)
CLI_TINY = ["--scene", "apartment_0", "--seed", "5", "--frames", "3", "--resolution", "96x72", "--samples", "16",
            "--threads", "2", "--quiet"]


def array_files(n_frames: int):
    """(frame, view, kind) of every array file a sequence of ``n_frames`` holds (tracks, a
    dict of arrays, left out)."""
    return [(frame, view, kind) for frame in range(n_frames) for view in ("left", "right")
            for kind in SequenceLayout(".").kinds_for_frame(frame, n_frames) if kind != "tracks"]


GREY = Material("grey", "paint", (0.5, 0.5, 0.5), (0.4, 0.4, 0.4), 0.8, 0.3)
RED = Material("red", "plastic", (0.8, 0.1, 0.1), (0.7, 0.1, 0.1), 0.5, 0.3)


def wall_scene(distance_m: float, marker_at=None, marker_radius_m: float = 0.15, n_frames: int = 1) -> AssembledScene:
    """A 40 m wide wall in the plane y = distance (facing a camera at the origin looking
    along +y), lit from the camera side; optionally a red sphere centred at ``marker_at``."""
    wall = StaticObject("wall", "wall", 1, meshes.box([-20, distance_m, -20], [20, distance_m + 0.1, 20]), ("grey",))
    objects = [wall]
    if marker_at is not None:
        sphere = meshes.uv_sphere(marker_at, [marker_radius_m] * 3, n_rings=32, n_sides=48)
        objects.append(StaticObject("marker", "prop", 2, sphere, ("red",)))
    occupancy = OccupancyGrid((-1.0, -1.0), 0.1, np.ones((20, 20), np.float32))
    return AssembledScene(
        name="test_wall", seed=0, n_frames=n_frames, fps=30.0, materials={"grey": GREY, "red": RED},
        objects=tuple(objects), actors=(), lights=(Light("key", "POINT", (0.0, 0.5, 0.0), 0.1, 200.0),),
        world_color=(0.5, 0.5, 0.5), world_strength=0.5, occupancy=occupancy,
        room_bounds=((-20.0, 0.0, -20.0), (20.0, distance_m, 20.0)), assets=(),
    )


def fixed_camera(intrinsics: Intrinsics, n_frames: int = 1, baseline_m: float = 0.1) -> StereoCameraPath:
    """Left camera at the origin looking along +y, for every frame."""
    cam = look_at(np.zeros(3), np.array([0.0, 1.0, 0.0]))
    return StereoCameraPath(intrinsics, baseline_m, 30.0, np.repeat(cam[None], n_frames + 2, axis=0))


def moving_camera(start_cam2world: np.ndarray, intrinsics: Intrinsics, n_frames: int, baseline_m: float,
                  step_m=(0.05, 0.0, 0.02), yaw_deg_per_frame: float = 2.0) -> StereoCameraPath:
    """A camera that slides and turns each frame by a fixed step: larger motion than a handheld
    path at tiny resolution, so that a sign or scale error in flow cannot hide."""
    cams = []
    for k in range(n_frames + 2):
        a = np.radians(yaw_deg_per_frame * (k - 1))
        turn = np.eye(4)
        turn[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]  # about camera y (down)
        cam = start_cam2world @ turn
        cam[:3, 3] = start_cam2world[:3, 3] + (k - 1) * np.asarray(step_m)
        cams.append(cam)
    return StereoCameraPath(intrinsics, baseline_m, 30.0, np.stack(cams))


def moving_ball_scene(centre, velocity_per_frame, radius_m: float = 0.3, distance_m: float = 4.0,
                      n_frames: int = 3) -> AssembledScene:
    """The wall scene with a ball (an actor, constant topology) translating by
    ``velocity_per_frame`` each frame; frame f has the ball at centre + f * velocity."""
    from dr_render.assembly.types import Actor

    base = wall_scene(distance_m, n_frames=n_frames)
    ball = meshes.uv_sphere([0.0, 0.0, 0.0], [radius_m] * 3, n_rings=24, n_sides=32)
    offsets = np.array([np.asarray(centre) + (k - 1) * np.asarray(velocity_per_frame) for k in range(n_frames + 2)])
    frames = ball.vertices[None] + offsets[:, None, :]
    roots = offsets * [1.0, 1.0, 0.0]
    actor = Actor("ball", "prop", 2, ball, ("red",), frames, roots, focus_height_m=float(centre[2]))
    return AssembledScene(**{**{f: getattr(base, f) for f in base.__dataclass_fields__}, "actors": (actor,)})


def plan_cast(scene_name: str, seed: int, settings: RenderSettings, n_actors: int, animal_share: float,
              animals: tuple[str, ...] | None = None):
    """A sequence plan whose cast is people only (share 0) or animals only (share 1, of the
    categories ``animals`` where given)."""
    from dataclasses import replace

    from dr_render.assembly import assemble
    from dr_render.pipeline import SequencePlan
    from dr_render.spec import load_spec
    from dr_render.trajectory import sample_rig_path

    spec = replace(load_spec(scene_name), animal_share=animal_share)
    spec = replace(spec, animals=animals) if animals else spec
    scene = assemble(spec, seed, settings.n_frames, settings.fps, n_actors=n_actors)
    path, camera = sample_rig_path(scene, seed, settings.width, settings.height, settings.trajectory)
    return SequencePlan(scene, path, {"scene": scene.params, "camera": camera, "n_actors": n_actors})


def surface_flow(seq, actor, faces: np.ndarray, view: str, frame: int):
    """For the pixels of ``view`` at ``frame`` that show ``actor`` on its triangles ``faces``
    (indices into its rest faces): the rendered forward flow, the flow of those surface points
    projected from the actor's vertices at ``frame`` and ``frame + 1`` (an independent oracle),
    their world points, and the projected points. None where fewer than 5 pixels show them."""
    from dr_render.cameras import pixel_grid, project, unproject

    mask = seq.load(view, "instance", frame) == actor.instance_id
    points = unproject(seq.load(view, "depth", frame), seq.K, seq.cam2world(view, frame))[mask]
    triangles = actor.rest.faces[faces]
    face, bary, dist = locate_on_triangles(points, actor.vertex_frames[frame + 1][triangles])
    on = dist < 1e-3
    if on.sum() < 5:
        return None
    moved = np.einsum("pk,pkj->pj", bary[on], actor.vertex_frames[frame + 2][triangles[face[on]]])
    uv, _ = project(moved, seq.K, seq.world2cam(view, frame + 1))
    pixels = pixel_grid(*mask.shape[::-1])[mask][on]
    return seq.load(view, "flow_fwd", frame)[mask][on], uv - pixels, points[on], uv


def locate_on_triangles(points: np.ndarray, tri: np.ndarray, chunk_bytes: float = 1e8):
    """For each point on a surface of triangles (F, 3, 3): the triangle it lies on, its
    barycentric weights and its distance from that triangle's plane (inf: on none). Points go a
    chunk at a time: a head of hair has tens of thousands of triangles."""
    step = max(1, int(chunk_bytes // (24 * max(len(tri), 1))))
    if len(points) > step:
        parts = [locate_on_triangles(points[k:k + step], tri, chunk_bytes) for k in range(0, len(points), step)]
        return tuple(np.concatenate(p) for p in zip(*parts))
    a, e0, e1 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    normal = np.cross(e0, e1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True) + 1e-20
    rel = points[:, None, :] - a[None]  # (P, F, 3)
    plane_dist = np.abs(np.einsum("pfk,fk->pf", rel, normal))
    d00, d01, d11 = (e0 * e0).sum(1), (e0 * e1).sum(1), (e1 * e1).sum(1)
    d20, d21 = np.einsum("pfk,fk->pf", rel, e0), np.einsum("pfk,fk->pf", rel, e1)
    denom = d00 * d11 - d01 * d01 + 1e-30
    v = (d11 * d20 - d01 * d21) / denom
    w = (d00 * d21 - d01 * d20) / denom
    u = 1.0 - v - w
    score = np.where((u >= -1e-4) & (v >= -1e-4) & (w >= -1e-4), plane_dist, np.inf)
    face = np.argmin(score, axis=1)
    rows = np.arange(len(points))
    return face, np.stack([u[rows, face], v[rows, face], w[rows, face]], axis=1), score[rows, face]


def walking_stock_person(seed: int, times: np.ndarray, fps: float):
    """A stock person drawn from ``seed``, dressed, and their walk in a straight line over
    ``times`` (the gait of generator 1): (dressed body, performance)."""
    from dr_render.assembly import locomotion
    from dr_render.assembly.people import clothing, gait, human_body

    rng = np.random.default_rng(seed)
    params = human_body.sample_shape_params(rng)
    body = clothing.dress(human_body.build_shape(params), clothing.sample_outfit(rng, params))
    return body, locomotion.walk_only(body.skeleton, gait.sample_gait_style(np.random.default_rng(1)), 1.0, times, fps)


# Every Ray process of a test on the loopback address: without this, Ray turns 127.0.0.1 given to
# ray.init into the machine's network address, where nodes started on 127.0.0.1 do not listen.
RAY_LOOPBACK = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}


def renders_under(out: Path) -> Counter:
    """Live ``dr-render`` render processes per sequence folder under ``out``, from /proc (a child
    it forks, e.g. for ``git``, shows its command line until it execs: counted with its parent)."""
    seen: dict[int, tuple[int, str]] = {}
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            args = (proc / "cmdline").read_bytes().split(b"\0")
            parent = int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError):
            continue
        if b"dr_render.cli" in args and b"--out" in args:
            where = args[args.index(b"--out") + 1].decode()
            if where.startswith(str(out)):
                seen[int(proc.name)] = (parent, where)
    return Counter(where for parent, where in seen.values() if seen.get(parent, (0, ""))[1] != where)
