"""Runs the stages in order: spec -> assembly -> camera path -> backend -> writer.

``plan_sequence`` is pure (no Blender); ``render_sequence`` renders whatever frames of a
sequence are missing on disk, so rerunning after an interruption continues where it stopped.
"""

from __future__ import annotations

import hashlib
import json
import platform
import shutil
import subprocess
import time
from dataclasses import dataclass, replace
from importlib import metadata as importlib_metadata
from pathlib import Path

from tqdm import tqdm

from . import __version__
from .annotations import (SEMANTIC_CLASSES, ViewGeometry, complete_view, exposure_ev, semantic_lut, track_annotations,
                          track_point_indices, track_points, write_flow_occlusions)
from .assembly import assemble, assemble_replica, scene_digest
from .assembly.types import AssembledScene
from .camera_effects import phone_exposure, write_camera_images
from .cameras import VIEWS, StereoCameraPath, invert_rigid, other_view
from .errors import DrRenderError
from .io.layout import FORMAT_VERSION, SequenceLayout
from .paths import REPO_ROOT
from .preview import DEFAULT_NAME as PREVIEW_NAME, write_preview
from .seeding import DIGEST_DECIMALS, rounded_bytes
from .settings import RenderSettings
from .io.storage import DERIVABLE, absolute_error, layout_for, relative_error
from .spec import ANIMAL_CATEGORIES, ANIMAL_SHARE, ANIMAL_SOURCES, PeopleSources, load_spec
from .trajectory import TrajectoryError, sample_rig_path
from .topdown import write_topdown
from .io.files import write_json
from .writer import cameras_record, remove_partial_files, write_view_frame


class OutputConflict(DrRenderError):
    pass


@dataclass(frozen=True, eq=False)
class SequencePlan:
    """Everything decided before rendering: the scene, the cameras and what was sampled."""

    scene: AssembledScene
    path: StereoCameraPath
    sampled: dict


@dataclass(frozen=True)
class RenderReport:
    out_dir: Path
    frames_rendered: int
    frames_skipped: int
    render_seconds: float  # Cycles' own time (sync + path tracing), all views
    wall_seconds: float


def prepare_people(people: PeopleSources) -> PeopleSources:
    """``people`` with each act clip read (a damaged one is named before anything renders, not
    when an act first plays it) and each FBX character converted to glTF by the Blender backend
    (in a child process), so that assembly reads glTF only and never starts Blender."""
    from .assembly.people.motion_capture import USER_LICENCE, read_bvh

    for path in people.motions:
        read_bvh(path, USER_LICENCE)
    if not any(Path(c).suffix.lower() == ".fbx" for c in people.characters):
        return people
    from .backends.blender.convert_character import fbx_to_glb

    return replace(people, readable=tuple(str(fbx_to_glb(Path(c))) if Path(c).suffix.lower() == ".fbx" else c
                                          for c in people.characters))


REBLOCKS = 2  # other blockings of the cast tried, per actor count, before filming one actor fewer


def plan_sequence(scene_name: str, seed: int, settings: RenderSettings, n_actors: int | None = None,
                  replica_root: str | Path | None = None, people: PeopleSources | None = None,
                  animal_share: float | None = None, animals: tuple[str, ...] | None = None,
                  animal_sources: tuple[str, ...] | None = None, blocking: int = 0) -> SequencePlan:
    """The scene ``scene_name`` assembled for ``seed`` (or, with ``replica_root``, the user's
    Replica scan in that folder), its actors and camera path; ``people``: the user's own
    bodies and motion files instead of the spec's (or the stock ones); ``animal_share``,
    ``animals`` (the category pool) and ``animal_sources`` override the spec's.

    Every seed is filmed: where no camera path fits the cast, the cast is blocked again
    (``REBLOCKS`` times, each from a sub-seed of ``seed``: other people, places and paths in the
    same room; recorded as ``reblocked``), then, unless ``n_actors`` was asked for, one actor
    fewer (recorded as ``actors_sampled``), down to one. ``blocking`` is where that search
    starts (a sequence re-planned from its metadata starts at the blocking it was filmed with)."""
    people = people if people is not None and people != PeopleSources() else None
    cast = {} if animal_share is None else {"animal_share": animal_share}
    if animals is not None:
        cast["animals"] = tuple(animals)
    if animal_sources is not None:
        cast["animal_sources"] = tuple(animal_sources)
    cast_people = prepare_people(people) if people is not None else None
    spec = None
    if replica_root is None:  # read and prepared once, however many blockings are tried
        spec = load_spec(scene_name)
        spec = replace(spec, people=prepare_people(spec.people), **cast)

    def scene_for(blocking: int, max_actors: int | None) -> AssembledScene:
        if spec is None:
            return assemble_replica(Path(replica_root).resolve(), scene_name, seed, settings.n_frames, settings.fps,
                                    n_actors, cast_people, cast.get("animal_share", ANIMAL_SHARE),
                                    cast.get("animals", ANIMAL_CATEGORIES), cast.get("animal_sources", ANIMAL_SOURCES),
                                    blocking=blocking, max_actors=max_actors)
        return assemble(spec, seed, settings.n_frames, settings.fps, n_actors=n_actors, people=cast_people,
                        blocking=blocking, max_actors=max_actors)

    scene, path, camera_params, blocking = _film(scene_for, seed, settings, blocking, fewer=n_actors is None)
    sampled = {"scene": scene.params, "camera": camera_params, "n_actors": len(scene.actors)}
    if blocking:
        sampled["reblocked"] = blocking
    if replica_root is not None:
        sampled["replica_root"] = str(Path(replica_root).resolve())
    if people is not None:
        sampled["people"] = people.as_dict()
    if cast:
        sampled["cast"] = cast
    return SequencePlan(scene, path, sampled)


def _film(scene_for, seed: int, settings: RenderSettings, first_blocking: int,
          fewer: bool) -> tuple[AssembledScene, StereoCameraPath, dict, int]:
    """The first cast a camera path can film (see ``plan_sequence``): the scene, its path and the
    path's parameters, and the blocking it took."""
    scene = scene_for(first_blocking, None)
    most, errors = len(scene.actors), []
    while True:
        for blocking in range(first_blocking, first_blocking + (REBLOCKS + 1 if most else 1)):
            if blocking != first_blocking or most < len(scene.actors):
                scene = scene_for(blocking, most)
            try:
                path, camera_params = sample_rig_path(scene, seed, settings.width, settings.height,
                                                      settings.trajectory)
                return scene, path, camera_params, blocking
            except TrajectoryError as exc:
                errors.append(f"{len(scene.actors)} actors, blocking {blocking}: {str(exc).split(';')[0]}")
        if not fewer or most <= 1:
            raise TrajectoryError(f"no camera path films scene {scene.name!r} seed {seed} with any of the "
                                  f"{len(errors)} casts tried ({'; '.join(errors)}); "
                                  + ("ask for fewer actors (--actors) or " if not fewer else "") +
                                  "try another seed or trajectory preset")
        most = min(most, len(scene.actors)) - 1


def plan_from_metadata(root: str | Path) -> SequencePlan:
    """Re-plan a written sequence from its metadata (assembly and paths are deterministic);
    refuses when today's code would plan another sequence than the one on disk."""
    meta_path = SequenceLayout(root).metadata_path
    if not meta_path.is_file():
        raise DrRenderError(f"{root} holds no dr-render sequence (no metadata.json)")
    meta = json.loads(meta_path.read_text())
    settings = RenderSettings(**meta["settings"])
    people = meta["sampled"].get("people")
    plan = plan_sequence(meta["scene"], meta["seed"], settings, n_actors=meta["sampled"]["n_actors"],
                         replica_root=meta["sampled"].get("replica_root"), blocking=meta["sampled"].get("reblocked", 0),
                         people=PeopleSources.from_dict(people) if people else None, **meta["sampled"].get("cast", {}))
    if _identity(plan, settings) != meta["identity"]:
        raise DrRenderError(f"{root} was rendered by another version of dr-render: its scene or camera path can no "
                            "longer be re-planned from the metadata")
    return plan


def _identity(plan: SequencePlan, settings: RenderSettings) -> dict:
    return {"scene": plan.scene.name, "seed": plan.scene.seed, "settings": settings.identity(),
            "scene_digest": scene_digest(plan.scene), "camera_digest": _path_digest(plan.path)}


def _shutter_s(plan: SequencePlan, settings: RenderSettings, ev: float | None) -> float | None:
    """The phone's exposure time for the sequence's exposure; None without camera effects (or
    before the exposure is metered)."""
    if settings.camera_effects == "clean" or ev is None:
        return None
    return phone_exposure(plan.scene.seed, ev).shutter_s


def _view_geometry(path: StereoCameraPath, view: str, frame: int) -> ViewGeometry:
    return ViewGeometry(K=path.intrinsics.K, baseline_m=path.baseline_m, cam2world=path.cam2world(view, frame),
                        world2cam_prev=invert_rigid(path.cam2world(view, frame - 1)),
                        world2cam_next=invert_rigid(path.cam2world(view, frame + 1)),
                        world2cam_other=invert_rigid(path.cam2world(other_view(view), frame)))


def _path_digest(path: StereoCameraPath) -> str:
    h = hashlib.sha256(rounded_bytes(path.left_cam2world, DIGEST_DECIMALS + 3))  # rotations: to a billionth
    h.update(repr((path.intrinsics, path.baseline_m, path.fps)).encode())
    return h.hexdigest()


OPENCV_DISTRIBUTIONS = ("opencv-contrib-python-headless", "opencv-python-headless", "opencv-contrib-python",
                        "opencv-python")  # any of them provides cv2


def _installed(dist: str) -> str | None:
    try:
        return importlib_metadata.version(dist)
    except importlib_metadata.PackageNotFoundError:
        return None


def _software() -> dict:
    versions = {"dr-render": __version__, "python": platform.python_version()}
    versions.update({dist: _installed(dist) for dist in ("bpy", "numpy", "openexr")})
    opencv = next((dist for dist in OPENCV_DISTRIBUTIONS if _installed(dist)), None)  # the one installed, by its name
    if opencv:
        versions[opencv] = _installed(opencv)
    try:
        commit = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=5, check=False).stdout.strip()
    except OSError:
        commit = ""
    versions["dr-render-commit"] = commit or None
    return versions


def _metadata(plan: SequencePlan, settings: RenderSettings, layout: SequenceLayout, identity: dict,
              status: dict) -> dict:
    scene, path = plan.scene, plan.path
    n = settings.n_frames
    return {
        "format": FORMAT_VERSION,
        "scene": scene.name,
        "seed": scene.seed,
        "n_frames": n,
        "fps": settings.fps,
        "width": settings.width,
        "height": settings.height,
        "views": list(VIEWS),
        "baseline_m": path.baseline_m,
        "identity": identity,
        "settings": settings.to_dict(),
        "sampled": plan.sampled,
        "instances": scene.instance_table(),
        "semantic_classes": [{"id": i, "name": name} for i, name in enumerate(SEMANTIC_CLASSES)],
        "reference_planes": [{"id": p.instance_id, "normal": list(p.normal), "offset_m": p.offset_m}
                             for p in scene.reference_planes],
        "assets": [vars(a) for a in scene.assets],
        "software": _software(),
        "files": {kind: SequenceLayout.relative_pattern(kind) for kind in layout.stored},
        "storage": {"store": settings.store, "precision": settings.precision,
                    "max_relative_error": relative_error(settings.precision),
                    "max_absolute_error": absolute_error(settings.precision),
                    "derived_by_readers": [k for k in DERIVABLE if k not in layout.stored]},
        "flow_fwd_frames": [0, n - 2] if n > 1 else None,
        "flow_bwd_frames": [1, n - 1] if n > 1 else None,
        "conventions": {
            "world": "metres, Z up",
            "cameras": "cameras.json; OpenCV (x right, y down, z forward); pixel centres at integer coordinates",
            "depth": "planar camera z in metres, float32, 0 = invalid (no surface)",
            "disparity": "fx * baseline / depth in pixels, float32, 0 = invalid; left x matches right x - d, right x matches left x + d",
            "flow": "pixels, u right, v down; flow_fwd t -> t+1, flow_bwd t -> t-1",
            "instance": "uint16 PNG, 0 = background; ids in 'instances'",
            "mask": "uint8 PNG, 255 where an actor (foreground instance) is visible",
            "rgb": "rgb/*.exr scene-linear Rec.709 half float; rgb/*.png sRGB 8-bit",
        },
        "status": status,
    }


def _check_output(layout: SequenceLayout, identity: dict) -> None:
    if not layout.metadata_path.exists():
        if layout.root.exists() and any(p != layout.log_path for p in layout.root.iterdir()):
            raise OutputConflict(f"{layout.root} is not empty and holds no dr-render sequence: choose another --out")
        return
    try:
        existing = json.loads(layout.metadata_path.read_text()).get("identity")
    except json.JSONDecodeError as exc:
        raise OutputConflict(f"{layout.metadata_path} is unreadable ({exc}): delete the folder or choose another --out") from exc
    if existing != identity:
        raise OutputConflict(
            f"{layout.root} already holds another sequence (scene {existing.get('scene') if existing else '?'}, "
            f"seed {existing.get('seed') if existing else '?'}, other settings): choose another --out or delete it"
        )


def _stored_exposure(layout: SequenceLayout) -> float | None:
    if not layout.metadata_path.is_file():
        return None
    return json.loads(layout.metadata_path.read_text()).get("status", {}).get("exposure_ev")


def render_sequence(plan: SequencePlan, settings: RenderSettings, out_dir: str | Path, progress: bool = True,
                    frames: list[int] | None = None, renderer=None, on_frame=None, preview: bool = True) -> RenderReport:
    """Render the frames of ``plan`` (all, or just ``frames``) that are not yet complete in
    ``out_dir``; with ``renderer`` (a BlenderRenderer of this plan, e.g. the add-on's) it
    renders with that one and leaves it open. ``on_frame(frame)`` is called after each frame
    is written (progress reporting, memory probes). With ``preview``, a complete sequence gets
    its preview video (``preview.webm``, docs/PREVIEW.md) when frames were rendered or it has none."""
    started = time.perf_counter()
    layout = layout_for(out_dir, settings)
    identity = _identity(plan, settings)
    _check_output(layout, identity)
    layout.root.mkdir(parents=True, exist_ok=True)
    remove_partial_files(layout)
    n = settings.n_frames
    wanted = range(n) if frames is None else sorted(set(frames))
    todo = [f for f in wanted if not layout.frame_rendered(f, n)]
    write_json(layout.cameras_path, cameras_record(plan.path))
    write_topdown(plan, layout.topdown_path)
    # One exposure for the whole sequence, metered on the first frame to render before any image
    # (the phone's shutter follows from it) and kept on resume.
    ev = _stored_exposure(layout)
    write_json(layout.metadata_path, _metadata(plan, settings, layout, identity, {"complete": False, "exposure_ev": ev}))
    render_seconds, device = 0.0, None
    if todo:
        from .backends.blender.renderer import BlenderRenderer  # the only route to bpy

        foreground = {a.instance_id for a in plan.scene.actors}
        lut = semantic_lut(plan.scene.instance_table())
        track_vertices = track_point_indices(plan.scene)
        own_renderer = renderer is None
        if own_renderer:
            renderer = BlenderRenderer(plan.scene, plan.path, settings, layout.log_path)
        device = renderer.device
        if ev is None:
            metered = renderer.meter(todo[0])
            ev = exposure_ev([metered.rgb_linear], [metered.depth_m > 0])
            write_json(layout.metadata_path, _metadata(plan, settings, layout, identity, {"complete": False, "exposure_ev": ev}))
        renderer.shutter_frames = (_shutter_s(plan, settings, ev) or 0.0) * settings.fps
        try:
            bar = tqdm(todo, desc=f"{plan.scene.name} seed {plan.scene.seed}", unit="frame", disable=not progress)
            for frame in bar:
                views = renderer.render_frame(frame)
                points, point_ids = track_points(plan.scene, track_vertices, frame)
                for view, rendered in views.items():
                    render_seconds += rendered.render_seconds
                    tracks = track_annotations(points, point_ids, plan.path.intrinsics.K,
                                               invert_rigid(plan.path.cam2world(view, frame)), rendered.depth_m,
                                               rendered.instance_id)
                    data = complete_view(rendered, _view_geometry(plan.path, view, frame), foreground, lut, tracks,
                                         views[other_view(view)].depth_m, ev)
                    write_view_frame(layout, view, frame, n, data)
                if on_frame is not None:
                    on_frame(frame)
        finally:
            if own_renderer:
                renderer.close()
    write_flow_occlusions(layout, n, plan.path.intrinsics.K)
    if "rgb_camera" in layout.stored and all(layout.frame_rendered(f, n) for f in range(n)) and (
            todo or not all(layout.frame_complete(f, n) for f in range(n))):
        write_camera_images(layout, plan.scene.seed, ev)
    wall = time.perf_counter() - started
    complete = all(layout.frame_complete(f, n) for f in range(n))
    if complete:
        shutil.rmtree(layout.work_root, ignore_errors=True)  # what derived kinds were made from
    status = {"complete": complete, "exposure_ev": ev,
              "shutter_s": _shutter_s(plan, settings, ev),
              "frames_rendered_last_run": len(todo),
              "render_seconds_last_run": render_seconds, "wall_seconds_last_run": wall, "device_last_run": device}
    write_json(layout.metadata_path, _metadata(plan, settings, layout, identity, status))
    if preview and complete and (todo or not (layout.root / PREVIEW_NAME).is_file()):
        write_preview(layout.root)
    return RenderReport(layout.root, len(todo), len(wanted) - len(todo), render_seconds, wall)
