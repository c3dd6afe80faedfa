"""Animals from artist-made models (0 A.D.'s fauna, ``zeroad``) moving with their own clips.

Each category whose 0 A.D. walk clip can be played maps to one or more actor files. An animal
is the actor's mesh in one of its coats (with the props that coat wears), scaled to a height
drawn for the species, playing its walk clip (in place, as games store it) retimed to the body's
speed along the locomotion planner's path, and at each stop one of the idle and feeding clips
its actor file lists (a cow grazes, a horse shifts its weight, a dog shakes itself), the two
cross-faded. The walk's own ground speed is measured from the clip (how fast its resting soles
travel backwards, ``feet``), and the planner's speed is drawn near it, so the retiming stays
within what still looks like a walk; the feet are then planted in the world (``feet.plant``).
Species with a faster clip (the horse's trot, the fox's and the chicken's runs) break into it on
some stretches between stops: the body speeds up to the faster clip's ground speed while the two
clips cross-fade, each retimed to the body's speed of the moment.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from . import feet as paws
from . import zeroad
from ..locomotion import BLEND_S, blend_weight, closed_path, path_heading, path_point, yaw
from ..types import Actor, AssetRecord, Material, Mesh, TextureRef


@dataclass(frozen=True)
class Species:
    actor: str  # file under art/actors/fauna/, without .xml
    height_m: tuple[float, float]  # top of the standing model
    trot: str | None = None  # a faster clip (under art/animation/quadraped/, without .dae.cached.psa) whose feet hold
    hops: bool = False  # its walk is a hop: the body surges and slows through the cycle (``feet.surge``)


# Per category the 0 A.D. species played. Game clips do not plant their feet exactly, so the
# feet are planted here (``feet``): the walk's ground speed is how fast its resting soles travel
# back, and what they drift against that is taken out by shearing the legs (docs/ANIMALS.md).
# Faster clips whose feet hold once planted: horse_trot (3.0 m/s at 2 m), fox_run, chicken_run_01;
# left out: the cow's run, the horse's gallop (9.5 m/s: no room holds it) and pace, the pig's run
# (never two frames on the floor). The mastiff's walk is its run; the rabbit's is a hop and the
# peacock's a shuffle (its feet swing forwards 2% of its height above the floor): both procedural.
SPECIES: dict[str, tuple[Species, ...]] = {
    "dog": (Species("mastiff", (0.75, 0.9)),),
    "horse": (Species("horse", (1.9, 2.2), "horse_trot"),),
    "cow": (Species("cow", (1.45, 1.65)), Species("bull", (1.5, 1.7))),
    "pig": (Species("pig1", (0.7, 0.9)),),
    "goat": (Species("goat", (0.9, 1.1)),),
    "fox": (Species("fox_red", (0.45, 0.55), "fox_run"),),
    "bird": (Species("chicken", (0.4, 0.5), "chicken_run_01"),),
    "sheep": (Species("sheep1", (0.8, 1.0)),),
    "deer": (Species("deer", (1.3, 1.6)),),
    "bear": (Species("bear_brown", (1.0, 1.3)), Species("bear_black", (0.9, 1.2))),
    "rabbit": (Species("rabbit1", (0.3, 0.38), hops=True),),
}
HOP_TOLERANCE = 0.03  # of the height (``feet.Feet.tolerance``): a hop lands on its front feet unevenly
RETIME = (0.85, 1.15)  # the planner's speed, as a multiple of the clip's own
IDLE_AFTER_S, STOP_S, BETWEEN_S = (2.0, 6.0), (2.0, 4.0), (3.0, 7.0)
TROT_CHANCE, TROT_S = 0.4, (1.5, 3.0)  # of a stretch between stops, for species with a faster clip
# Stop clips in which the rear comes below this share of its walking height lie or sit down (the
# mastiff's long idles): a cross-fade from a walk into them would shrink the body, so only clips
# that stand are played (feeding lowers the head, not the rear). Measured: standing clips 0.77-1.04,
# lying and sitting 0.29-0.39.
STANDING_REAR = 0.7


def categories() -> tuple[str, ...]:
    """The categories with an artist model here: none without the 0 A.D. art."""
    return tuple(SPECIES) if zeroad.archive_path() is not None else ()


@dataclass(frozen=True, eq=False)
class Performer:
    """One species in one coat, ready to perform, in our frame (model units; scaled per animal):
    its rest mesh (the body and the props it wears, ``part`` per face: 0 the body, k the k-th
    prop), the walk, idle and faster clips as vertex frames on the floor, their ground speeds."""

    species: Species
    actor: zeroad.Actor0AD
    coat: zeroad.Coat
    props: tuple[zeroad.Prop, ...]  # of the coat's, those worn (on the body's skeleton)
    faces: np.ndarray
    part: np.ndarray
    uv: np.ndarray
    rest: np.ndarray  # (V, 3), feet on z = 0, facing +x
    walk: np.ndarray  # (F, V, 3)
    walk_frame_s: float
    stops: tuple[tuple[str, np.ndarray, float], ...]  # (clip name, (G, V, 3) frames, frame s): idle and feeding
    walk_speed: float  # model heights per second that the walk's feet travel (a hop's mean)
    height: float  # of the rest mesh
    feet: paws.Feet
    trot: tuple[np.ndarray, float, float] | None = None  # (frames, frame s, speed as walk_speed) of the faster clip
    surge: np.ndarray | None = None  # per walk frame, a hop's body speed as a share of walk_speed


@lru_cache(maxsize=64)
def performer(species: Species, coat: int = 0) -> Performer:
    """The species in its ``coat``-th coat: body and props skinned by the walk and idle clips
    (props on their own skeleton only where it is the body's: 0 A.D.'s manes and tails)."""
    actor = zeroad.load_actor(f"art/actors/fauna/{species.actor}.xml")
    look = actor.coats[coat]
    body = zeroad.load_mesh(actor.mesh)
    worn = tuple(p for p in look.props if len(zeroad.load_mesh(p.mesh).bind) == len(body.bind))
    parts = [body] + [zeroad.load_mesh(p.mesh) for p in worn]
    walk = zeroad.load_clip(actor.clips.get("walk", actor.clips.get("run")))
    turn = zeroad.MODEL_TO_OURS
    rest = np.concatenate([m.positions for m in parts]) @ turn.T
    walk_frames = np.concatenate([zeroad.skin(m, walk.poses) for m in parts], axis=1) @ turn.T
    stop_clips = [(member, zeroad.load_clip(member)) for member in actor.stop_clips or (actor.clips["idle"],)]
    stop_clips = [(m, c) for m, c in stop_clips if c.poses.shape[1] == len(body.bind)]  # on this mesh's skeleton
    stop_frames = [np.concatenate([zeroad.skin(m, c.poses) for m in parts], axis=1) @ turn.T for _, c in stop_clips]
    offsets = np.cumsum([0] + [len(m.positions) for m in parts[:-1]])
    faces = np.concatenate([m.faces + o for m, o in zip(parts, offsets)])
    part = np.concatenate([np.full(len(m.faces), k) for k, m in enumerate(parts)])
    tri = rest[faces]
    if np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() < 0:  # outward, as ours
        faces = faces[:, ::-1]
    height = float(np.ptp(rest[:, 2]))
    legs = paws.find_feet(parts, rest, walk_frames, height)
    if species.hops:
        legs = replace(legs, tolerance=HOP_TOLERANCE)
    # A model that faces the other way (its walk carries the feet forwards) is turned round.
    facing = np.diag([-1.0, -1.0, 1.0]) if paws.ground_speed(walk_frames, walk.frame_s, legs, height) < 0 else np.eye(3)
    rest, walk_frames = rest @ facing, walk_frames @ facing
    stop_frames = [f @ facing for f in stop_frames]
    floor = paws.resting_height(walk_frames, legs)  # where the soles rest, not a toe dipping at lift-off
    rest, walk_frames = rest - [0, 0, floor], walk_frames - [0, 0, floor]
    height = float(rest[:, 2].max())
    walk_frames = paws.even_strides(walk_frames, walk.frame_s, legs, height)
    stop_frames = [f - [0, 0, paws.resting_height(f, legs)] for f in stop_frames]
    surge, speed = paws.surge(walk_frames, walk.frame_s, legs, height) if species.hops else \
        (None, paws.ground_speed(walk_frames, walk.frame_s, legs, height))
    speed /= height
    if not speed > 0:
        raise zeroad.ZeroADError(f"{species.actor}: its walk clip never puts a foot down")
    uv = np.concatenate([m.uv for m in parts])
    stops = [(member.rsplit("/", 1)[-1].split(".")[0], f, c.frame_s) for (member, c), f in zip(stop_clips, stop_frames)]
    if not stops:
        raise zeroad.ZeroADError(f"{species.actor}: none of its idle clips fits its mesh's skeleton")
    rear = _rear(rest[:len(body.positions)])
    walking_rear = _rear_height(walk_frames, rear)
    standing = [stop for stop in stops if _rear_height(stop[1], rear) >= STANDING_REAR * walking_rear]
    stops = tuple(standing or stops[:1])
    trot = None
    if species.trot:
        clip = zeroad.load_clip(f"art/animation/quadraped/{species.trot}.dae.cached.psa")
        if clip.poses.shape[1] != len(body.bind):
            raise zeroad.ZeroADError(f"{species.actor}: its clip {species.trot} is of another skeleton")
        frames = np.concatenate([zeroad.skin(m, clip.poses) for m in parts], axis=1) @ turn.T @ facing
        frames = paws.even_strides(frames - [0, 0, paws.resting_height(frames, legs)], clip.frame_s, legs, height)
        trot_speed = paws.ground_speed(frames, clip.frame_s, legs, height) / height
        if not trot_speed > speed:
            raise zeroad.ZeroADError(f"{species.actor}: its clip {species.trot} is not faster than its walk")
        trot = (frames, clip.frame_s, trot_speed)
    return Performer(species, actor, look, worn, faces, part, uv, rest, walk_frames, walk.frame_s, stops, speed, height,
                     legs, trot, surge)


def _rear(body_rest: np.ndarray) -> np.ndarray:
    """The vertices of the rear third of a body facing +x."""
    x = body_rest[:, 0]
    return np.flatnonzero(x < np.quantile(x, 1 / 3))


def _rear_height(frames: np.ndarray, rear: np.ndarray) -> float:
    """The lowest the rear third's mean height comes over a clip."""
    return float(frames[:, rear, 2].mean(axis=1).min())


def _sample(frames: np.ndarray, frame_s: float, t: np.ndarray) -> np.ndarray:
    """The looping clip at times ``t`` (s), linearly between its frames."""
    u = (t / frame_s) % len(frames)
    k = np.floor(u).astype(int)
    f = (u - k)[:, None, None]
    return (1 - f) * frames[k] + f * frames[(k + 1) % len(frames)]


def _touching(p: Performer, frames: np.ndarray, frame_s: float, t: np.ndarray) -> np.ndarray:
    """(T, F) whether each foot touches the floor in a looping clip at times ``t`` (s)."""
    return paws.touching(frames, p.feet, p.height)[((t / frame_s) % len(frames)).astype(int)].astype(float)


def _trots(rng: np.random.Generator, stops: list[tuple[float, float]], times: np.ndarray) -> list[tuple[float, float]]:
    """Stretches of the faster gait: in ``TROT_CHANCE`` of the walks between stops (and before the
    first and after the last) one of ``TROT_S``, its blends clear of the stops' blends."""
    walks = zip([float(times[0]) - BLEND_S] + [b for _, b in stops], [a for a, _ in stops] + [float(times[-1]) + BLEND_S])
    trots = []
    for start, end in walks:
        length = float(rng.uniform(*TROT_S))
        room = end - start - 2 * BLEND_S - length
        if rng.random() < TROT_CHANCE and room > 0:
            a = start + BLEND_S + float(rng.uniform(0, room))
            trots.append((a, a + length))
    return trots


def build_actor(category: str, rng: np.random.Generator, name: str, instance_id: int, times: np.ndarray,
                loop: np.ndarray) -> tuple[Actor, tuple[Material, ...], dict, AssetRecord]:
    """One artist-modelled animal of ``category`` walking ``loop`` (closed, through free floor)
    with stops and, where its species has a faster clip, stretches of trotting; its materials (a
    coat of the actor's, and its props') and its asset record."""
    options = SPECIES[category]
    species = options[int(rng.integers(len(options)))]
    coats = zeroad.load_actor(f"art/actors/fauna/{species.actor}.xml").coats
    p = performer(species, int(rng.integers(len(coats))))
    scale = float(rng.uniform(*species.height_m)) / p.height
    clip_speed = p.walk_speed * p.height * scale
    speed = float(rng.uniform(*RETIME)) * clip_speed
    n = len(times)
    idle = np.zeros(n)
    standing = np.zeros((n,) + p.rest.shape)  # the pose of the stop each frame is in
    stops, played, t = [], [], times[0] + rng.uniform(*IDLE_AFTER_S)
    while t < times[-1]:
        length = rng.uniform(*STOP_S)
        weight = blend_weight(times, t, t + length)
        clip, frames, frame_s = p.stops[int(rng.integers(len(p.stops)))]
        inside = weight > 0
        standing[inside] = _sample(frames, frame_s, times[inside] - t + float(rng.uniform(0, 10)))
        idle = np.maximum(idle, weight)
        stops.append((float(t), float(t + length)))
        played.append(clip)
        t += length + rng.uniform(*BETWEEN_S)
    retime = speed / clip_speed
    trots = _trots(rng, stops, times) if p.trot else []
    trot = np.zeros(n)
    for a, b in trots:
        trot = np.maximum(trot, blend_weight(times, a, b))
    trot_speed = p.trot[2] * p.height * scale if p.trot else clip_speed
    # The body's speed of the moment; each clip advances so that its planted feet keep still at it.
    body_speed = retime * ((1 - trot) * clip_speed + trot * trot_speed) * (1 - idle)
    dt = np.diff(times, prepend=times[0])
    closed, arc = closed_path(loop)
    start = float(rng.uniform(0, arc[-1]))
    clip_t = float(rng.uniform(0, 10)) + np.cumsum(body_speed / clip_speed * dt)
    pace = 1.0  # a hop's body pushes off, flies, lands and slows as its clip does
    if p.surge is not None:
        pace = (1 - trot) * _sample(p.surge[:, None, None], p.walk_frame_s, clip_t)[:, 0, 0] + trot
    s = start + np.cumsum(body_speed * pace * dt)
    moving = _sample(p.walk, p.walk_frame_s, clip_t)
    touch = _touching(p, p.walk, p.walk_frame_s, clip_t)
    if trots:
        frames, frame_s, _ = p.trot
        trot_t = float(rng.uniform(0, 10)) + np.cumsum(body_speed / trot_speed * dt)
        moving = (1 - trot)[:, None, None] * moving + trot[:, None, None] * _sample(frames, frame_s, trot_t)
        touch = (1 - trot)[:, None] * touch + trot[:, None] * _touching(p, frames, frame_s, trot_t)
    pose = (1 - idle)[:, None, None] * moving + idle[:, None, None] * standing
    xy = path_point(closed, arc, s)
    heading = path_heading(closed, arc, s, 0.3 * scale * float(np.ptp(p.rest[:, 0])) + 0.05)
    verts = np.einsum("tij,tvj->tvi", yaw(heading), pose * scale) + np.column_stack([xy, np.zeros(n)])[:, None]
    verts = paws.plant(verts, p.feet, touch > 0.5, p.height * scale, walking=1 - idle)
    worn = p.props
    textures = [p.coat.texture] + [prop.textures[int(rng.integers(len(prop.textures)))] for prop in worn]
    materials = tuple(Material(f"{name}_{'coat' if k == 0 else f'prop_{k}'}", "image", (0.5, 0.5, 0.5), (0.5, 0.5, 0.5),
                               0.7, texture=TextureRef(str(zeroad.ARCHIVE), t)) for k, t in enumerate(textures))
    rest = Mesh(p.rest * scale, p.faces, p.part.astype(np.int64), smooth=True, uv=p.uv)
    actor = Actor(name, category, instance_id, rest, tuple(m.name for m in materials), verts,
                  np.column_stack([xy, np.zeros(n)]), focus_height_m=0.6 * p.height * scale)
    record = {"name": name, "category": category, "source": "0ad", "model": species.actor,
              "coat": p.coat.texture.rsplit("/", 1)[-1], "props": [prop.mesh.rsplit("/", 1)[-1] for prop in worn],
              "height_m": round(p.height * scale, 3), "speed_mps": round(speed, 3),
              "stops_s": [list(x) for x in stops], "stop_clips": played, "loop_centre": loop.mean(axis=0).tolist()}
    if p.trot:
        record |= {"trot_clip": p.species.trot, "trot_mps": round(retime * trot_speed, 3),
                   "trots_s": [[round(a, 3), round(b, 3)] for a, b in trots]}
    files = "; ".join([p.actor.mesh, *(prop.mesh for prop in worn), *textures])
    asset = AssetRecord(f"0 A.D. {species.actor} ({category}): mesh, walk{', trot' if p.trot else ''}, idle and feeding clips, coat",
                        f"{zeroad.SOURCE}: {files}", zeroad.LICENCE, zeroad.ATTRIBUTION)
    return actor, materials, record, asset
