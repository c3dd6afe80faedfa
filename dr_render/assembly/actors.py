"""The cast: people (shaped MakeHuman bodies with clothes, performing captured motion along
paths through the free floor space) and animals (artist models, ``fauna``, or procedural
bodies, ``animals``, by the sources' order of preference), kept apart from each other.

Each person is one mesh of constant topology deformed by linear blend skinning, so the
renderer's flow includes deformation. Bodies: ``human_body``; clothes: ``clothing``; motion:
``motion_capture`` -> ``retarget`` -> ``locomotion``; the user's own bodies and motion: ``byo``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .animals import artist, procedural, zeroad
from .people import byo, cloth, clothing, collider, eyes, faces, folds, gait, human_body, props, visits
from . import locomotion
from .locomotion import NoRoomError
from .people.retarget import joint_heads, skin, skinned_offsets
from ..errors import DrRenderError
from ..paths import portable
from ..spec import ANIMAL_SOURCES, PeopleSources
from .types import Actor, AssetRecord, Material, OccupancyGrid, Place

PATH_CLEARANCE_M = 0.4
MIN_ACTOR_GAP_M = 0.7
CAST_SPREAD_M = 2.0  # loop centres of a cast stay this close to the first actor's
# Of the people with a seat (or a top) they can get to, the shares who go and sit on it (or
# reach onto it) first; the seat is tried first.
VISIT_SHARES = (("sit", 0.3), ("reach", 0.25))
PHONE_SHARE = 0.2  # of stock people with their hands out of their pockets, who carry a phone
PACE_RANGE = (0.7, 1.3)  # walking speed as a share of the captured walk's (0.91 m/s on a 1.75 m body)


def _loop(centre: np.ndarray, radii: np.ndarray, tilt: float, n: int = 400) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    pts = np.stack([radii[0] * np.cos(t), radii[1] * np.sin(t)], axis=1)
    c, s = np.cos(tilt), np.sin(tilt)
    return pts @ np.array([[c, s], [-s, c]]) + centre


def sample_walk_loop(occupancy: OccupancyGrid, rng: np.random.Generator, near: np.ndarray | None = None,
                     clearance_m: float = PATH_CLEARANCE_M, attempts: int = 200) -> np.ndarray:
    """A closed elliptical walking path (K, 2) whose every point has walking clearance,
    centred within ``CAST_SPREAD_M`` of ``near`` where possible (so one camera can film the cast)."""
    candidates = occupancy.free_cells_xy(clearance_m)
    if len(candidates) == 0:
        raise NoRoomError("no free floor space for a walking path")
    if near is not None:
        close = np.linalg.norm(candidates - near, axis=1) <= CAST_SPREAD_M
        candidates = candidates[close] if close.any() else candidates
    for attempt in range(attempts):
        shrink = 1.0 - 0.7 * attempt / attempts
        centre = candidates[rng.integers(len(candidates))]
        radii = rng.uniform(0.5, 1.6, 2) * shrink
        loop = _loop(centre, radii, rng.uniform(0, np.pi))
        if np.all(occupancy.clearance_at(loop) >= clearance_m):
            return loop if rng.random() < 0.5 else loop[::-1]
    raise NoRoomError("could not fit a walking loop into the free floor space")


def sample_loop_through(occupancy: OccupancyGrid, point: np.ndarray, across: np.ndarray, rng: np.random.Generator,
                        clearance_m: float = PATH_CLEARANCE_M, attempts: int = 200) -> tuple[np.ndarray, int] | None:
    """A walking loop like ``sample_walk_loop``'s that passes through ``point`` (its index
    returned too) heading within 40 degrees of square to ``across`` (past a piece of furniture,
    not at it); None where none fits."""
    n = 400
    for attempt in range(attempts):
        radii = rng.uniform(0.5, 1.6, 2) * (1.0 - 0.7 * attempt / attempts)
        k = int(rng.integers(n))
        loop = _loop(np.zeros(2), radii, rng.uniform(0, np.pi), n)
        loop += point - loop[k]
        tangent = loop[(k + 1) % n] - loop[k - 1]
        if abs(tangent @ across) > np.sin(np.radians(40)) * np.linalg.norm(tangent):
            continue
        if np.all(occupancy.clearance_at(loop) >= clearance_m):
            return (loop, k) if rng.random() < 0.5 else (loop[::-1].copy(), n - 1 - k)
    return None


def _furniture_visit(body, captured: locomotion.WalkCycle, places: tuple[Place, ...], occupancy: OccupancyGrid,
                     near: np.ndarray | None, fps: float,
                     rng: np.random.Generator) -> tuple[np.ndarray, tuple[float, locomotion.Act]] | None:
    """A walking loop past a piece of furniture and the visit to it (arc position, act): for
    ``VISIT_SHARES`` of the people who have one within reach, sitting on a seat or else
    reaching onto a top; None otherwise."""
    visitor = None
    for use, share in VISIT_SHARES:
        options = tuple(p for p in places if p.use == use)
        if not options or rng.random() >= share:
            continue
        if visitor is None:
            visitor = visits.Visitor(body.skeleton, body.mesh.vertices, body.weights, captured.motion.rotations)
        spot = visits.find_spot(visitor, options, occupancy, rng)
        if spot is None or (near is not None and np.linalg.norm(spot.path_xy - near) > CAST_SPREAD_M):
            continue
        place = next(p for p in options if p.name == spot.place)
        found = sample_loop_through(occupancy, spot.path_xy, np.asarray(place.front), rng)
        if found is None:
            continue
        loop, k = found
        closed, arc = locomotion.closed_path(loop)
        heading = float(locomotion.path_heading(closed, arc, arc[k:k + 1], 0.3)[0])
        verb = "sit on" if use == "sit" else "reach onto"
        act = locomotion.Act(visits.visit_act(visitor, spot, heading, fps, rng), f"{verb} {spot.place}", stays=True)
        return loop, (float(arc[k]), act)
    return None


def person_assets(sources: set[tuple[str, str]], people: PeopleSources, stock_bodies: bool) -> list[AssetRecord]:
    """Records of the bodies and motion the people used (``sources``: file and licence)."""
    bodies = {*people.characters, people.smplx_model}
    out = []
    if stock_bodies:
        out.append(AssetRecord(f"MakeHuman / MPFB2 base mesh, shape targets, cmu_mb rig and weights "
                               f"(anny {human_body.anny_version()})", portable(human_body.mpfb_folder()), "CC0-1.0",
                               "MakeHuman team, via the anny package (NAVER)"))
    return out + [AssetRecord(f"{'body' if src in bodies else 'motion'} {Path(src).name}", portable(src), licence)
                  for src, licence in sorted(sources)]


def _stock_body(rng: np.random.Generator, name: str):
    params = human_body.sample_shape_params(rng)
    outfit = clothing.sample_outfit(rng, params)
    body = clothing.dress(human_body.build_shape(params), outfit)
    materials = clothing.outfit_materials(rng, name, params, outfit)
    info = {"shape": {k: round(v, 4) for k, v in params.items()}, "outfit": outfit.record(),
            "hair": clothing.hair_record(body, materials)}
    return body, materials, info


def posed_vertices(body, rotations: np.ndarray, root: np.ndarray, fps: float, clearance=None,
                   face: np.ndarray | None = None, gaze: np.ndarray | None = None) -> np.ndarray:
    """(T, V, 3) skinned vertices of a body (``human_body`` or ``byo``), each frame lifted or
    lowered so that its lowest sole point is on the floor while it stands; the face moves by its
    expression units' weights ``face`` (T, U; ``faces``) and the eyes look along ``gaze`` (T, 2;
    ``eyes``) where given; fitted garments fold
    (``folds``), are kept outside the posed skin (``collider``) and loose ones swing (``cloth``),
    clear of the furniture where ``clearance`` (``OccupancyGrid.clearance_above``) is given."""
    verts = skin(body.mesh.vertices, body.weights, body.skeleton, rotations, root)
    lift = locomotion.floor_correction(verts[:, body.sole_vertices, 2].min(axis=1))
    verts[:, :, 2] += lift[:, None]
    if face is not None and body.face is not None:
        rig = body.face
        verts[:, rig.vertices] += faces.posed_offsets(rig, body.weights[rig.vertices], rotations, face)
    if gaze is not None and body.eyes is not None:
        rig = body.eyes
        offsets = eyes.rest_offsets(rig, body.mesh.vertices, gaze)
        verts[:, rig.vertices] += skinned_offsets(offsets, body.weights[rig.vertices], rotations)
    if body.folds is not None:
        verts = folds.apply(body.folds, verts, rotations, body.skeleton)
    if body.collider is None:
        return verts
    posed_skin = skin(body.collider.rest, body.collider.weights, body.skeleton, rotations, root)
    posed_skin[:, :, 2] += lift[:, None]
    verts = collider.keep_outside(body.collider, verts, posed_skin)
    if body.freedom.any():
        joints = joint_heads(body.skeleton, rotations, root)
        joints[:, :, 2] += lift[:, None]
        verts = cloth.simulate(body, verts, joints, fps, clearance)
        swinging = body.freedom[body.collider.garment_vertices] > 0
        verts = collider.keep_outside(body.collider, verts, posed_skin, swinging)
    return verts


@dataclass(frozen=True, eq=False)
class PlannedPerson:
    """A person drawn, dressed and given a performance, not yet posed: posing (the collider, the
    cloth) is most of a person's cost, and a cast whose people walk into each other is drawn again."""

    name: str
    instance_id: int
    body: clothing.DressedBody
    rotations: np.ndarray  # (T, B, 3, 3)
    root: np.ndarray  # (T, 3)
    root_path: np.ndarray  # (T, 3) on the floor
    fps: float
    face: np.ndarray | None  # (T, U) expression unit weights
    gaze: np.ndarray | None  # (T, 2) the eyes' yaw and pitch, radians
    clearance: Callable[[np.ndarray], np.ndarray] | None  # points -> metres to the nearest furniture above them
    materials: tuple[str, ...]

    def actor(self) -> Actor:
        """The posed person."""
        verts = posed_vertices(self.body, self.rotations, self.root, self.fps, self.clearance, self.face, self.gaze)
        stature = float(self.body.mesh.vertices[:, 2].max())
        return Actor(self.name, "person", self.instance_id, self.body.mesh, self.materials, verts, self.root_path,
                     focus_height_m=0.75 * stature)


def build_person(rng: np.random.Generator, name: str, instance_id: int, occupancy: OccupancyGrid,
                 times: np.ndarray, near: np.ndarray | None, sources: PeopleSources = PeopleSources(),
                 index: int = 0, others: tuple[gait.GaitStyle, ...] = (),
                 places: tuple[Place, ...] = ()) -> tuple[Actor, tuple[Material, ...], dict, tuple]:
    """One person, posed (``plan_person``'s person)."""
    planned, materials, record, used = plan_person(rng, name, instance_id, occupancy, times, near, sources, index,
                                                   others, places)
    return planned.actor(), materials, record, used


def plan_person(rng: np.random.Generator, name: str, instance_id: int, occupancy: OccupancyGrid,
                times: np.ndarray, near: np.ndarray | None, sources: PeopleSources = PeopleSources(),
                index: int = 0, others: tuple[gait.GaitStyle, ...] = (),
                places: tuple[Place, ...] = ()) -> tuple[PlannedPerson, tuple[Material, ...], dict, tuple]:
    """One person: body, clothes, materials and a performance. Stock people (or the user's
    characters) walk a loop of free floor in a walking style unlike ``others`` (the people
    cast before) and act at stops, some first visiting one of ``places`` (sitting on a seat,
    reaching onto a top); SMPL-X people perform their AMASS clip where it fits."""
    fps = 1.0 / float(times[1] - times[0])
    used: list[tuple[str, str]] = []
    if sources.smplx_model:
        clip = byo.read_amass(sources.amass[index % len(sources.amass)])
        model = byo.read_smplx_model(sources.smplx_model)
        body, rest_joints = byo.smplx_body(model, clip.betas)
        materials = clothing.outfit_materials(rng, name, {"gender": 0.5, "age": 0.6})
        motion = locomotion.place_clip(byo.amass_motion(clip, model, rest_joints, fps), len(times),
                                       occupancy.clearance_at, occupancy.free_cells_xy(0.4), rng)
        rotations = locomotion.plant_feet(body.skeleton, motion.rotations, motion.root, fps)
        root, floor_xy = motion.root, motion.root[:, :2]
        used += [(sources.smplx_model, byo.USER_LICENCE), *motion.sources]
        info = {"body": sources.smplx_model, "motion": clip.source}
    else:
        if sources.characters:
            k = index % len(sources.characters)
            path = sources.characters[k]
            body, materials = byo.read_gltf_character(sources.character_file(k), name)
            info = {"body": path}
            used.append((path, byo.USER_LICENCE))
        else:
            body, materials, info = _stock_body(rng, name)
        acts = tuple(("bvh", p) for p in sources.motions) or locomotion.ACT_CLIPS
        pace = float(rng.uniform(*PACE_RANGE))  # strolling to hurrying, as a share of the captured pace
        style = gait.sample_gait_style(rng, list(others))
        if not sources.characters and style.hands != "pockets" and rng.random() < PHONE_SHARE:
            side = "Right" if rng.random() < 0.8 else "Left"
            body = props.holding_phone(body, side)
            materials = (*materials, props.phone_material(name, rng))
            info["holds"] = f"a phone in the {side.lower()} hand"
            used.append((props.SOURCE, "CC0-1.0"))
        captured = locomotion.walk_cycle(body.skeleton, fps)
        # The user's own motions (--motion) are what people do at their stops: no visits then.
        planned = None if sources.motions else _furniture_visit(body, captured, places, occupancy, near, fps, rng)
        loop, visit = planned if planned is not None else (sample_walk_loop(occupancy, rng, near=near), None)
        cycle = locomotion.styled_cycle(captured, body.skeleton, style, pace)
        speed = locomotion.captured_pace(captured) * pace
        show = locomotion.perform(body.skeleton, cycle, loop, times, speed, float(rng.uniform(0.0, 10.0)), rng, fps,
                                  clearance=occupancy.clearance_at, acts=acts, style=style, towards=near, visit=visit)
        rotations, root, floor_xy = show.rotations, show.root, show.floor_xy
        used += list(show.sources)
        info.update({"speed_mps": speed, "gait": style.record(), "stride_m": round(cycle.stride_m, 3),
                     "loop_centre": loop.mean(axis=0).tolist(),
                     "acts": [{"start_s": round(a, 3), "end_s": round(b, 3), "clip": c} for a, b, c in show.acts]})
    face = gaze = None
    first_frame = round(float(times[0]) * fps)  # the records count the sequence's frames (times start at -1)
    if body.face is not None:  # drawn from a child generator: the cast after this person is drawn as before
        face_rng = rng.spawn(1)[0]
        performance = faces.perform(face_rng, times, info.get("acts", []))
        face = performance.weights
        info.update(performance.record(first_frame))
        if body.eyes is not None:  # the face's own child: its performance is drawn as before
            looking = eyes.look(face_rng.spawn(1)[0], times, info.get("acts", []))
            gaze = looking.angles
            face = faces.with_lids_lowered(face, eyes.lids_lowered(gaze))
            info["gaze"] = looking.record(first_frame)
    roots = np.column_stack([floor_xy, np.zeros(len(times))])
    planned = PlannedPerson(name, instance_id, body, rotations, root, roots, fps, face, gaze,
                            occupancy.clearance_above, tuple(m.name for m in materials))
    record = {"name": name, **info, "motion": [portable(src) for src, _ in used]}
    return planned, materials, record, tuple(used)


def _animal_with_room(occupancy: OccupancyGrid, rng: np.random.Generator, near: np.ndarray | None,
                      pool: tuple[str, ...]) -> tuple[str, np.ndarray]:
    """A category from the pool and a loop it fits: large animals need more free floor, so
    where the drawn one does not fit, the next category in a random order is tried."""
    for category in rng.permutation(list(pool)):
        clearance = max(PATH_CLEARANCE_M, 0.75 * procedural.CATEGORIES[str(category)].length_m[1])
        try:
            return str(category), sample_walk_loop(occupancy, rng, near=near, clearance_m=clearance)
        except NoRoomError:
            continue
    raise NoRoomError(f"no animal of {', '.join(pool)} fits into the free floor space")


def animal_source(category: str, animal_sources: tuple[str, ...]) -> str | None:
    """The first of ``animal_sources`` that has ``category`` here, or None."""
    for source in animal_sources:
        if source == "procedural" or category in artist.categories():
            return source
    return None


def _animal_pool(pool: tuple[str, ...], animal_sources: tuple[str, ...]) -> tuple[str, ...]:
    """The categories of ``pool`` that some source provides; an error naming what is missing if none."""
    kept = tuple(c for c in pool if animal_source(c, animal_sources))
    if not kept:
        if zeroad.archive_path() is None:
            zeroad.open_archive()  # raises the one-line error naming the package
        raise CastError(f"none of the animal categories {', '.join(pool)} comes from {', '.join(animal_sources)}; "
                        f"0 A.D. has {', '.join(artist.SPECIES)}")
    return kept


def place_cast(occupancy: OccupancyGrid, count: int, times: np.ndarray, first_id: int, rng: np.random.Generator,
               sources: PeopleSources = PeopleSources(), animal_share: float = 0.0,
               animal_pool: tuple[str, ...] = tuple(procedural.CATEGORIES),
               animal_sources: tuple[str, ...] = ANIMAL_SOURCES, places: tuple[Place, ...] = (),
               ) -> tuple[list[Actor], dict[str, Material], list[dict], list[AssetRecord]]:
    """``count`` actors that keep their distance from each other, each an animal of a category
    from ``animal_pool`` with probability ``animal_share`` (from the first of ``animal_sources``
    that has it) and a person otherwise, and the assets they use; people may visit ``places``."""
    pool = _animal_pool(animal_pool, animal_sources) if animal_share > 0 else animal_pool
    for _attempt in range(50):
        actors, materials, params, assets, animal_assets, styles = [], {}, [], set(), [], []
        people = 0
        try:
            for i in range(count):
                near = actors[0].root_path[:, :2].mean(axis=0) if actors else None
                if rng.random() < animal_share:
                    category, loop = _animal_with_room(occupancy, rng, near, pool)
                    name = f"{category}_{i + 1}"
                    if animal_source(category, animal_sources) == "0ad":
                        actor, mats, record, asset = artist.build_actor(category, rng, name, first_id + i, times, loop)
                        animal_assets.append(asset)
                    else:
                        actor, mats, record = procedural.build_animal_actor(category, rng, name, first_id + i, times, loop)
                        record["source"] = "procedural"
                else:
                    actor, mats, record, used = plan_person(rng, f"person_{i + 1}", first_id + i, occupancy, times,
                                                            near, sources, people, tuple(styles), places)
                    if "gait" in record:  # SMPL-X people perform their clip as captured
                        styles.append(gait.GaitStyle(**record["gait"]))
                    people += 1
                    assets.update(used)
                actors.append(actor)
                materials.update({m.name: m for m in mats})
                params.append(record)
        except NoRoomError:  # no walking loop fits the free floor for this draw: draw again
            continue
        if count < 2 or all(
            np.min(np.linalg.norm(a.root_path - b.root_path, axis=1)) >= MIN_ACTOR_GAP_M
            for k, a in enumerate(actors) for b in actors[k + 1:]
        ):
            stock_bodies = people > 0 and not (sources.characters or sources.smplx_model)
            posed = [a.actor() if isinstance(a, PlannedPerson) else a for a in actors]
            return posed, materials, params, person_assets(assets, sources, stock_bodies) + animal_assets
    raise CastError(f"could not place {count} actors without them walking into each other on this floor plan; "
                    "ask for fewer (--actors) or take another seed")


class CastError(DrRenderError):
    """The free floor cannot hold the cast asked for."""
