"""Artist-made animals from 0 A.D.'s art (Debian's ``0ad-data``), read in place from its archive.

0 A.D. ships its fauna as actor files (``art/actors/fauna/*.xml``: which mesh, which coat
textures, which animation clips), skinned meshes in its PMD format, clips in its PSA format
and DDS textures, all inside ``mods/public/public.zip`` (CC BY-SA 3.0, Wildfire Games). This
module reads them as they are, with the formats' own layouts:

- PMD (version 4): vertices (position, normal, UV sets, four bone indices 0xFF = none and
  their weights), 16-bit triangles, then the bind pose as one state per bone;
- PSA (version 1): a name, the frame length in ms, and one state per bone per frame;
- a bone state is a translation and a unit quaternion (x, y, z, w), in model space (a flat
  skeleton: no parent chain), so skinning is ``state(t) @ inverse(bind)`` per bone.

Models are in 0 A.D.'s units, y up, facing -z; ``model_frame`` turns them into ours (metres,
z up, facing +x, feet on z = 0).
"""

from __future__ import annotations

import re
import struct
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ...errors import DrRenderError
from ...io.archives import open_archive as open_zip

ARCHIVE = Path("/usr/share/games/0ad/mods/public/public.zip")
SOURCE, LICENCE, ATTRIBUTION = "0ad-data (Debian)", "CC BY-SA 3.0", "Wildfire Games, 0 A.D."
NO_BONE = 0xFF


STOP_KINDS = ("idle", "feeding")  # what an animal plays while it stands


class ZeroADError(DrRenderError):
    """The 0 A.D. art is missing or not what its formats say."""

@dataclass(frozen=True, eq=False)
class SkinnedMesh:
    """A PMD mesh: positions (V, 3), UVs (V, 2), triangles (F, 3), four bone indices and
    weights per vertex (NO_BONE where unused, weight 0), and the bind pose (B, 4, 4)."""

    positions: np.ndarray
    uv: np.ndarray
    faces: np.ndarray
    bones: np.ndarray
    weights: np.ndarray
    bind: np.ndarray


@dataclass(frozen=True, eq=False)
class Clip:
    """A PSA clip: seconds per frame and the bone transforms per frame (F, B, 4, 4)."""

    frame_s: float
    poses: np.ndarray

    @property
    def duration_s(self) -> float:
        return self.frame_s * len(self.poses)


def state_matrices(states: np.ndarray) -> np.ndarray:
    """(..., 7) bone states (translation, quaternion x y z w) -> (..., 4, 4) transforms."""
    t, q = states[..., :3], states[..., 3:7] / np.linalg.norm(states[..., 3:7], axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    m = np.zeros(states.shape[:-1] + (4, 4))
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    m[..., 2, 0], m[..., 2, 1], m[..., 2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
    m[..., :3, 3], m[..., 3, 3] = t, 1.0
    return m


def _need(data: bytes, offset: int, size: int, what: str) -> None:
    if offset + size > len(data):
        raise ZeroADError(f"{what}: truncated ({len(data)} bytes, needs {offset + size})")


def read_pmd(data: bytes, what: str = "PMD") -> SkinnedMesh:
    if data[:4] != b"PSMD":
        raise ZeroADError(f"{what}: not a PMD file (magic {data[:4]!r})")
    _need(data, 4, 12, what)
    version, _size, n_vertices = struct.unpack_from("<3I", data, 4)
    offset, n_uv = 16, 1
    if version >= 4:
        n_uv, = struct.unpack_from("<I", data, offset)
        offset += 4
    if version < 3 or n_uv < 1:
        raise ZeroADError(f"{what}: PMD version {version} with {n_uv} UV sets is not supported (3 or 4, one set or more)")
    record = np.dtype([("p", "<f4", 3), ("n", "<f4", 3), ("uv", "<f4", (n_uv, 2)), ("b", "u1", 4), ("w", "<f4", 4)])
    _need(data, offset, n_vertices * record.itemsize + 4, what)
    v = np.frombuffer(data, record, n_vertices, offset)
    offset += n_vertices * record.itemsize
    n_faces, = struct.unpack_from("<I", data, offset)
    _need(data, offset + 4, n_faces * 6 + 4, what)
    faces = np.frombuffer(data, "<u2", n_faces * 3, offset + 4).reshape(-1, 3).astype(np.int64)
    offset += 4 + n_faces * 6
    n_bones, = struct.unpack_from("<I", data, offset)
    _need(data, offset + 4, n_bones * 28, what)
    bind = state_matrices(np.frombuffer(data, "<f4", n_bones * 7, offset + 4).reshape(-1, 7).astype(np.float64))
    bones = v["b"].astype(np.int64)
    if faces.size and faces.max() >= n_vertices or ((bones != NO_BONE) & (bones >= n_bones)).any():
        raise ZeroADError(f"{what}: indices past the end of its vertices or bones")
    weights = np.where(bones == NO_BONE, 0.0, v["w"].astype(np.float64))
    return SkinnedMesh(v["p"].astype(np.float64), v["uv"][:, 0].astype(np.float64), faces, bones, weights, bind)


def read_psa(data: bytes, what: str = "PSA") -> Clip:
    if data[:4] != b"PSSA":
        raise ZeroADError(f"{what}: not a PSA file (magic {data[:4]!r})")
    _need(data, 12, 4, what)
    name_length, = struct.unpack_from("<I", data, 12)
    offset = 16 + name_length
    _need(data, offset, 12, what)
    frame_ms, n_bones, n_frames = struct.unpack_from("<fII", data, offset)
    _need(data, offset + 12, n_bones * n_frames * 28, what)
    states = np.frombuffer(data, "<f4", n_bones * n_frames * 7, offset + 12).reshape(n_frames, n_bones, 7)
    if n_frames < 1 or not frame_ms > 0:
        raise ZeroADError(f"{what}: {n_frames} frames of {frame_ms} ms")
    return Clip(frame_ms / 1000.0, state_matrices(states.astype(np.float64)))


def skin(mesh: SkinnedMesh, poses: np.ndarray) -> np.ndarray:
    """(T, V, 3) model-space positions of the mesh under (T, B, 4, 4) bone transforms."""
    skinning = poses @ np.linalg.inv(mesh.bind)  # (T, B, 4, 4)
    bones = np.where(mesh.bones == NO_BONE, 0, mesh.bones)
    homogeneous = np.concatenate([mesh.positions, np.ones((len(mesh.positions), 1))], axis=1)
    out = np.zeros((len(poses), len(mesh.positions), 3))
    for k in range(4):
        out += mesh.weights[None, :, k, None] * np.einsum("tvij,vj->tvi", skinning[:, bones[:, k]], homogeneous)[..., :3]
    return out / np.maximum(mesh.weights.sum(axis=1), 1e-9)[None, :, None]


# 0 A.D.'s models (x, y up, facing -z: their walks carry the feet towards +z) -> ours (facing +x, z up),
# a proper rotation.
MODEL_TO_OURS = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class Prop:
    """A mesh the actor wears on its own skeleton (a horse's mane and tail) and its textures."""

    mesh: str
    textures: tuple[str, ...]


@dataclass(frozen=True)
class Coat:
    """One look of the actor: its body texture and the props that go with it."""

    texture: str
    props: tuple[Prop, ...] = ()


@dataclass(frozen=True)
class Actor0AD:
    """What an actor file chooses: its mesh, its coats (one is drawn per animal), clips by
    kind (walk, run, idle: archive members) and the clips it plays standing (idle, feeding)."""

    name: str
    mesh: str
    coats: tuple[Coat, ...]
    clips: dict
    stop_clips: tuple[str, ...] = ()  # every idle and feeding clip the actor lists (archive members)


def _member(z: zipfile.ZipFile, folder: str, name: str) -> str | None:
    """The archive member for an art path: the converted cache next to the source's name."""
    for candidate in (f"{folder}/{name}", f"{folder}/{name}.cached.pmd", f"{folder}/{name}.cached.psa",
                      f"{folder}/{name}.cached.dds", f"{folder}/{re.sub(r'[.][a-z]+$', '.dds', name)}"):
        try:
            z.getinfo(candidate)
            return candidate
        except KeyError:
            continue
    return None


def _variants(z: zipfile.ZipFile, element: ET.Element, depth: int = 0):
    """A variant element with the variant files it names (art/variants/...), innermost first."""
    file = element.get("file")
    if file and depth < 4:
        try:
            yield from _variants(z, ET.fromstring(z.read(f"art/variants/{file}")), depth + 1)
        except KeyError:
            pass
    yield element


def _parse(z: zipfile.ZipFile, member: str):
    """(mesh, [(textures, prop actor paths) per variant], clips by kind (the first of each),
    every idle and feeding clip in order) of an actor file, leaving out death variants."""
    root = ET.fromstring(z.read(member))
    mesh, looks, clips, stops = None, [], {}, []
    for group in root.iter("group"):
        for variant in group.findall("variant"):
            if variant.get("name", "").lower() in ("death", "dead", "corpse"):
                continue
            textures, props = [], []
            for part in _variants(z, variant):
                found = part.find("mesh")
                if found is not None and found.text and mesh is None:
                    mesh = found.text.strip()
                textures += [t.get("file") for t in part.iter("texture") if t.get("name") == "baseTex" and t.get("file")]
                props += [p.get("actor") for p in part.iter("prop") if p.get("actor")]
                for anim in part.iter("animation"):
                    kind = anim.get("name", "").lower()
                    if kind in ("walk", "run", "idle") and anim.get("file"):
                        clips.setdefault(kind, anim.get("file"))
                    if kind in STOP_KINDS and anim.get("file") and anim.get("file") not in stops:
                        stops.append(anim.get("file"))
            looks.append((textures, props))
    return mesh, looks, clips, stops


def _textures(z: zipfile.ZipFile, files) -> tuple[str, ...]:
    return tuple(dict.fromkeys(t for t in (_member(z, "art/textures/skins", f) for f in files) if t))


def _prop(z: zipfile.ZipFile, actor: str) -> Prop | None:
    try:
        mesh, looks, _, _ = _parse(z, f"art/actors/{actor}")
    except KeyError:
        return None
    mesh_member = _member(z, "art/meshes", mesh) if mesh else None
    textures = _textures(z, [t for ts, _ in looks for t in ts])
    return Prop(mesh_member, textures) if mesh_member and textures else None


def read_actor(z: zipfile.ZipFile, member: str) -> Actor0AD:
    """The mesh, every coat of its variants (with the props each wears) and its walk and idle clips."""
    mesh, looks, clips, stops = _parse(z, member)
    if mesh is None:
        raise ZeroADError(f"{member}: names no mesh")
    coats: dict[str, Coat] = {}
    for textures, props in looks:
        worn = tuple(p for p in (_prop(z, a) for a in dict.fromkeys(props)) if p)
        for texture in _textures(z, textures):
            coats.setdefault(texture, Coat(texture, worn))
    mesh_member = _member(z, "art/meshes", mesh)
    found_clips = {k: m for k, m in ((k, _member(z, "art/animation", f)) for k, f in clips.items()) if m}
    if mesh_member is None or not coats or "idle" not in found_clips or not ({"walk", "run"} & set(found_clips)):
        raise ZeroADError(f"{member}: its mesh, a texture, a walk and an idle clip are not all in the archive")
    stop_clips = tuple(m for m in (_member(z, "art/animation", f) for f in stops) if m)
    return Actor0AD(member.rsplit("/", 1)[-1][:-4], mesh_member, tuple(coats.values()), found_clips, stop_clips)


def archive_path() -> Path | None:
    return ARCHIVE if ARCHIVE.is_file() else None


def open_archive() -> zipfile.ZipFile:
    path = archive_path()
    if path is None:
        raise ZeroADError(f"0 A.D.'s art is not installed ({ARCHIVE} is missing): run install.sh, which installs "
                          "Debian's 0ad-data, or draw animals from the procedural pool (animal_sources = ['procedural'])")
    return open_zip(str(path))


@lru_cache(maxsize=64)
def load_actor(member: str) -> Actor0AD:
    return read_actor(open_archive(), member)


@lru_cache(maxsize=64)
def load_mesh(member: str) -> SkinnedMesh:
    return read_pmd(open_archive().read(member), member)


@lru_cache(maxsize=128)
def load_clip(member: str) -> Clip:
    return read_psa(open_archive().read(member), member)
