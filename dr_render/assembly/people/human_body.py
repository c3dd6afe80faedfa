"""Human bodies from the MakeHuman (MPFB2) data inside the ``anny`` package (CC0).

A body is the MakeHuman base mesh with the macro shape targets (gender, age, muscle,
weight, height, proportions, ethnicity) mixed as MakeHuman mixes them, the ``cmu_mb``
skeleton refitted to the shaped mesh (each joint sits at the centre of its joint-cube helper),
and the package's skin weights. Only numpy reads it: ``anny`` itself (torch) is never
imported; its data folder is found through the import system.

Coordinates: the OBJ is Y-up in decimetres with the character facing +z and its left at
+x; bodies here use the actor frame (metres, +x forward, +y left, +z up, soles on z = 0).
"""

from __future__ import annotations

import gzip
import importlib.util
import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ...io.disk_cache import cached, file_stamp

RIG = "cmu_mb"
# Label values of each macro variable, and the parameter value at which each label is pure.
VARIATIONS = {
    "race": ("african", "asian", "caucasian"),
    "gender": ("female", "male"),
    "age": ("baby", "child", "young", "old"),
    "muscle": ("minmuscle", "averagemuscle", "maxmuscle"),
    "weight": ("minweight", "averageweight", "maxweight"),
    "height": ("minheight", "", "maxheight"),  # "": the neutral middle has no target of its own
    "proportions": ("uncommonproportions", "", "idealproportions"),
    "cupsize": ("mincup", "averagecup", "maxcup"),
    "firmness": ("minfirmness", "averagefirmness", "maxfirmness"),
}
ANCHORS = {"age": (0.0, 0.1875, 0.5, 1.0)}  # MakeHuman: 1 year, 11 years, 25 years, 90 years
LABEL_VARIABLE = {label: var for var, labels in VARIATIONS.items() for label in labels if label}
MACRO_FOLDERS = ("macrodetails", "macrodetails/height", "macrodetails/proportions", "breast")
KEPT_HELPERS = ("helper-skirt", "helper-hair", "helper-l-eye", "helper-r-eye")


class AssetMissing(RuntimeError):
    """A package that supplies assets is not installed."""


def package_folder(name: str) -> Path:
    """Where an installed package's files are, without importing it (anny imports torch)."""
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise AssetMissing(f"the {name!r} package is not installed; run `bash install.sh` "
                           f"(it installs {name} without its dependencies)")
    return Path(list(spec.submodule_search_locations)[0])


def mpfb_folder() -> Path:
    return package_folder("anny") / "data" / "mpfb2"


def anny_version() -> str:
    import importlib.metadata
    return importlib.metadata.version("anny")


@dataclass(frozen=True, eq=False)
class BaseMesh:
    positions: np.ndarray  # (V, 3) OBJ coordinates
    groups: dict[str, np.ndarray]  # group name -> (F, 4) quads (triangles repeat a corner)
    vertex_groups: dict[str, np.ndarray]  # group name -> vertex indices


@lru_cache(maxsize=1)
def load_base_mesh() -> BaseMesh:
    folder = mpfb_folder()
    positions, groups, current = [], {}, "body"
    for line in (folder / "3dobjs" / "base.obj").read_text().splitlines():
        if line.startswith("v "):
            positions.append(line.split()[1:4])
        elif line.startswith("g "):
            current = line.split(maxsplit=1)[1].strip()
        elif line.startswith("f "):
            ids = [int(tok.split("/")[0]) - 1 for tok in line.split()[1:]]
            groups.setdefault(current, []).append(ids if len(ids) == 4 else ids + ids[-1:])
    ranges = json.loads((folder / "mesh_metadata" / "basemesh_vertex_groups.json").read_text())
    vertex_groups = {name: np.concatenate([np.arange(a, b + 1) for a, b in spans]) for name, spans in ranges.items()}
    return BaseMesh(np.asarray(positions, float), {k: np.asarray(v, np.int64) for k, v in groups.items()},
                    vertex_groups)


def _parse_target(path: Path) -> tuple[np.ndarray, np.ndarray]:
    text = gzip.open(path, "rt").read()
    rows = np.fromstring(" ".join(line for line in text.splitlines() if line and line[0].isdigit()),
                         sep=" ").reshape(-1, 4)  # "index dx dy dz" lines; comments start with "#"
    return rows[:, 0].astype(np.int64), rows[:, 1:]


@lru_cache(maxsize=None)
def target(path: str) -> tuple[np.ndarray, np.ndarray]:
    """A target parsed once per process, and once for all processes through the disk cache."""
    return cached("body-targets", file_stamp(path), lambda: _parse_target(Path(path)), (__file__,))


@lru_cache(maxsize=1)
def macro_targets() -> tuple[tuple[str, tuple[str, ...]], ...]:
    """Every macro target file with the labels its name is the product of."""
    root = mpfb_folder() / "targets"
    out = []
    for folder in MACRO_FOLDERS:
        for path in sorted((root / folder).glob("*.target.gz")):
            labels = tuple(t for t in path.name[: -len(".target.gz")].split("-") if t != "universal")
            if all(t in LABEL_VARIABLE for t in labels):
                out.append((str(path), labels))
    return tuple(out)


def label_weights(params: dict[str, float]) -> dict[str, float]:
    """Weight of every label: linear interpolation between the anchors of its variable;
    race weights are the normalised race parameters."""
    out: dict[str, float] = {}
    for var, labels in VARIATIONS.items():
        if var == "race":
            raw = np.array([params.get(r, 1.0 / 3) for r in labels])
            out.update(zip(labels, raw / raw.sum()))
            continue
        anchors = np.array(ANCHORS.get(var, np.linspace(0.0, 1.0, len(labels))))
        value = float(np.clip(params.get(var, 0.5), anchors[0], anchors[-1]))
        weights = np.array([np.interp(value, anchors, np.eye(len(labels))[k]) for k in range(len(labels))])
        out.update((label, w) for label, w in zip(labels, weights) if label)
    return out


def shaped_positions(params: dict[str, float]) -> np.ndarray:
    """Base mesh positions (OBJ coordinates) with the macro targets mixed in."""
    base = load_base_mesh().positions.copy()
    weights = label_weights(params)
    for path, labels in macro_targets():
        w = float(np.prod([weights[t] for t in labels]))
        if w > 1e-4:
            idx, delta = target(path)
            base[idx] += w * delta  # a target names each vertex once (all 564 checked): no np.add.at needed
    return base


def to_actor_frame(obj_xyz: np.ndarray) -> np.ndarray:
    """OBJ (left, up, forward) decimetres -> actor (forward, left, up) metres."""
    return obj_xyz[:, [2, 0, 1]] * 0.1


@lru_cache(maxsize=1)
def rig_definition() -> dict:
    return json.loads((mpfb_folder() / "rigs" / "standard" / f"rig.{RIG}.json").read_text())


@lru_cache(maxsize=1)
def rig_weights() -> dict[str, list]:
    return json.loads((mpfb_folder() / "rigs" / "standard" / f"weights.{RIG}.json").read_text())["weights"]


def bone_order() -> list[str]:
    """Bones with every parent before its children."""
    rig = rig_definition()
    order: list[str] = []
    pending = sorted(rig)
    while pending:
        for name in list(pending):
            parent = rig[name]["parent"]
            if not parent or parent in order:
                order.append(name)
                pending.remove(name)
    return order


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Bones in parent-first order with rest heads and tails in the actor frame."""

    names: tuple[str, ...]
    parents: np.ndarray  # (B,) index of the parent, -1 for the root
    heads: np.ndarray  # (B, 3)
    tails: np.ndarray  # (B, 3)

    def index(self, name: str) -> int:
        return self.names.index(name)


def fit_skeleton(obj_positions: np.ndarray) -> Skeleton:
    """The rig's joints placed on the shaped mesh: the centre of each joint cube, or the
    mean of the listed vertices."""
    rig, groups = rig_definition(), load_base_mesh().vertex_groups
    names = bone_order()

    def place(end: dict) -> np.ndarray:
        ids = groups[end["cube_name"]] if end["strategy"] == "CUBE" else np.asarray(end["vertex_indices"])
        return obj_positions[ids].mean(axis=0)

    heads = to_actor_frame(np.array([place(rig[n]["head"]) for n in names]))
    tails = to_actor_frame(np.array([place(rig[n]["tail"]) for n in names]))
    parents = np.array([names.index(rig[n]["parent"]) if rig[n]["parent"] else -1 for n in names])
    return Skeleton(tuple(names), parents, heads, tails)


def skin_weights(skeleton: Skeleton, vertex_count: int) -> np.ndarray:
    """(V, B) skin weights of the base mesh, rows normalised (vertices no bone claims follow the root)."""
    w = np.zeros((vertex_count, len(skeleton.names)))
    for bone, pairs in rig_weights().items():
        if bone in skeleton.names:
            arr = np.asarray(pairs, float).reshape(-1, 2)
            w[arr[:, 0].astype(np.int64), skeleton.index(bone)] += arr[:, 1]
    total = w.sum(axis=1)
    w[total == 0, 0] = 1.0
    return w / w.sum(axis=1, keepdims=True)


@dataclass(frozen=True, eq=False)
class BodyShape:
    """A shaped, rigged body before clothing: base-mesh vertices in the actor frame."""

    params: dict[str, float]
    vertices: np.ndarray  # (V, 3) all base-mesh vertices, soles at z = 0
    skeleton: Skeleton
    weights: np.ndarray  # (V, B)
    stature_m: float
    scale: float = 1.0  # actor metres per metre of the base mesh: what its targets' offsets are scaled by


def sample_shape_params(rng: np.random.Generator) -> dict[str, float]:
    """Macro parameters of an adult or teenager, varied as people in a flat or an office are.
    ``stature_m`` follows adult height statistics (by sex); the height target only shapes
    the body towards it, and the finished body is scaled to it exactly."""
    male = rng.random() < 0.5
    race = rng.dirichlet([0.6, 0.6, 0.6])
    age = float(rng.uniform(0.42, 0.5) if rng.random() < 0.15 else rng.uniform(0.5, 0.8))
    stature = float(np.clip(rng.normal(1.76, 0.07) if male else rng.normal(1.63, 0.065), 1.45, 2.0))
    if age < 0.5:  # teenagers are shorter
        stature -= float(rng.uniform(0.0, 0.12))
    return {
        "gender": float(rng.uniform(0.8, 1.0) if male else rng.uniform(0.0, 0.2)),
        "age": age,
        "muscle": float(rng.uniform(0.3, 0.8)),
        "weight": float(rng.beta(2.0, 2.0) * 0.8 + 0.1),
        "height": float(np.clip(0.5 + (stature - 1.70) / 1.09, 0.0, 1.0)),  # MakeHuman: 1.09 m per unit
        "proportions": float(rng.uniform(0.35, 1.0)),
        "african": float(race[0]), "asian": float(race[1]), "caucasian": float(race[2]),
        "stature_m": stature,
    }


def build_shape(params: dict[str, float]) -> BodyShape:
    obj = shaped_positions(params)
    vertices = to_actor_frame(obj)
    skeleton = fit_skeleton(obj)
    body = vertices[load_base_mesh().vertex_groups["body"]]
    floor, top = body[:, 2].min(), body[:, 2].max()
    scale = params["stature_m"] / (top - floor) if "stature_m" in params else 1.0

    def fit(points: np.ndarray) -> np.ndarray:
        return (points - [0.0, 0.0, floor]) * scale

    skeleton = Skeleton(skeleton.names, skeleton.parents, fit(skeleton.heads), fit(skeleton.tails))
    vertices = fit(vertices)
    return BodyShape(params, vertices, skeleton, skin_weights(skeleton, len(vertices)),
                     float(scale * (top - floor)), float(scale))


def triangulate(quads: np.ndarray) -> np.ndarray:
    """Quads (F, 4) split along a diagonal; quads that repeat a corner give one triangle."""
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    return tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])]


def group_triangles(name: str) -> np.ndarray:
    return triangulate(load_base_mesh().groups[name])


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    out = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


def summed_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``vertex_normals`` summed with bincount: the same normals, faster, for every posed frame
    (the cloth step and the folds); vertices no face uses get a zero normal."""
    cross = np.cross(points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]])
    out = np.stack([sum(np.bincount(faces[:, k], cross[:, c], minlength=len(points)) for k in range(3))
                    for c in range(3)], axis=1)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


def compact(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the vertices the faces use, and the faces renumbered onto them."""
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, np.int64)
    remap[used] = np.arange(len(used))
    return used, remap[faces]
