"""Sweet Home 3D furniture libraries (Debian's ``sweethome3d-furniture``) as a catalogue of
real models at their catalogue sizes, matched to the furniture kinds of the scene specs.

A library (``*.sh3f``) is a zip of OBJ + MTL models with textures and a
``PluginFurnitureCatalog.properties`` that gives each model its name, category, real width /
depth / height (cm), creator and the library's licence. Models are fitted to those sizes as
Sweet Home 3D does (bounding box scaled per axis) and turned into our local furniture frame:
footprint centred on the origin, standing on z = 0, front facing +y. Nothing is downloaded;
without the package the catalogue is empty and assembly falls back to generated pieces.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import fast_simplification
import numpy as np

from . import obj, simplify
from .obj import ObjMaterial, parse_mtl, parse_obj
from .simplify import face_budget, simplify_mesh
from ...io.disk_cache import cached, file_stamp
from ...io.archives import open_archive
from ..types import AssetRecord

# Sweet Home 3D's own textures (Debian's ``sweethome3d``): floors and walls with their real sizes.
TEXTURE_JAR = os.environ.get("DR_RENDER_SH3D_JAR", "/usr/share/sweethome3d/sweethome3d.jar")
TEXTURE_CATALOG = "com/eteks/sweethome3d/io/DefaultTexturesCatalog.properties"
LIBRARY_DIRS = tuple(p for p in os.environ.get("DR_RENDER_SH3D_DIRS", "/usr/share/sweethome3d/furniture").split(os.pathsep) if p)
MAX_MODEL_BYTES = 2_600_000  # OBJ text; larger models (plants with 100k+ faces) slow every render for little gain


@dataclass(frozen=True)
class CatalogEntry:
    library: str  # path of the .sh3f file
    name: str
    category: str
    tags: tuple[str, ...]
    size_m: tuple[float, float, float]  # width (x), depth (y), height (z)
    model: str  # OBJ member inside the library
    model_rotation: tuple[float, ...] | None  # 3x3 row-major, applied to OBJ coordinates first
    elevation_m: float  # height above the floor it is meant to hang at (wall units, lamps)
    drop_on_top_m: float | None  # height of the surface things are put on, if any
    creator: str
    licence: str

    @property
    def source(self) -> str:
        return f"sweethome3d-furniture {Path(self.library).name}:{self.model}"


@dataclass(frozen=True, eq=False)
class CatalogModel:
    entry: CatalogEntry
    vertices: np.ndarray  # (V, 3) local frame, metres
    faces: np.ndarray
    face_material: np.ndarray
    uv: np.ndarray | None
    materials: tuple[ObjMaterial, ...]
    source_faces: int  # triangles of the archive's model, before its face budget


def _properties(text: str) -> tuple[dict[str, str], dict[int, dict[str, str]]]:
    head: dict[str, str] = {}
    entries: dict[int, dict[str, str]] = {}
    for line in text.splitlines():
        if line.startswith("#") or "=" not in line:
            continue
        key, value = line.split("=", 1)
        value = value.strip().encode("latin-1", "replace").decode("unicode_escape", "replace")
        m = re.fullmatch(r"(\w+)#(\d+)", key.strip())
        if m:
            entries.setdefault(int(m.group(2)), {})[m.group(1)] = value
        else:
            head[key.strip()] = value
    return head, entries


def read_library(path: str | Path) -> list[CatalogEntry]:
    """Every usable piece of one ``.sh3f`` library (doors and windows and pieces without a
    model are left out)."""
    path = Path(path)
    z = open_archive(str(path))
    head, entries = _properties(z.read("PluginFurnitureCatalog.properties").decode("latin-1"))
    sizes = {i.filename: i.file_size for i in z.infolist()}
    licence = head.get("license", "unknown")
    out = []
    for _, e in sorted(entries.items()):
        model = e.get("model", "").lstrip("/")
        if not model.lower().endswith(".obj") or e.get("doorOrWindow") == "true" or sizes.get(model, 0) > MAX_MODEL_BYTES:
            continue
        rotation = tuple(float(v) for v in e["modelRotation"].split()) if "modelRotation" in e else None
        drop = float(e["dropOnTopElevation"]) / 100 if "dropOnTopElevation" in e else None
        out.append(CatalogEntry(
            library=str(path), name=e.get("name", model), category=e.get("category", ""),
            tags=tuple(t.strip().lower() for t in e.get("tags", "").split(",") if t.strip()),
            size_m=(float(e["width"]) / 100, float(e["depth"]) / 100, float(e["height"]) / 100), model=model,
            model_rotation=rotation, elevation_m=float(e.get("elevation", 0)) / 100, drop_on_top_m=drop,
            creator=e.get("creator", ""), licence=e.get("license", licence)))
    return out


@lru_cache(maxsize=4)
def load_catalog(dirs: tuple[str, ...] = LIBRARY_DIRS) -> tuple[CatalogEntry, ...]:
    """All entries of all libraries found in ``dirs`` (sorted by file name: deterministic)."""
    files = sorted(p for d in dirs if Path(d).is_dir() for p in Path(d).glob("*.sh3f"))
    return tuple(entry for f in files for entry in read_library(f))


@dataclass(frozen=True)
class TextureEntry:
    """One texture of Sweet Home 3D's catalogue: an image in the jar and the real size (m) of one repeat."""

    archive: str
    member: str
    name: str
    category: str  # Floor, Wall or Sky
    size_m: tuple[float, float]
    creator: str
    licence: str

    @property
    def asset(self) -> AssetRecord:
        return AssetRecord(f"texture {self.name}", f"sweethome3d {Path(self.archive).name}:{self.member}",
                           self.licence, self.creator)


@lru_cache(maxsize=4)
def load_textures(jar: str = TEXTURE_JAR) -> tuple[TextureEntry, ...]:
    """Every texture of the jar's catalogue; none without the package (materials stay procedural)."""
    if not Path(jar).is_file():
        return ()
    z = open_archive(jar)
    head, entries = _properties(z.read(TEXTURE_CATALOG).decode("latin-1"))
    members = set(z.namelist())
    out = []
    for _, e in sorted(entries.items()):
        member = e.get("image", "").lstrip("/")
        if member in members:
            out.append(TextureEntry(jar, member, e.get("name", member), e.get("category", ""),
                                    (float(e["width"]) / 100, float(e["height"]) / 100), e.get("creator", ""),
                                    head.get("license", "unknown")))
    return tuple(out)


# Which textures dress which surface: (catalogue category, name pattern).
TEXTURE_PATTERNS = {"wood": ("Floor", r"wooden floor"), "tile": ("Floor", r"tiles$"),
                    "plaster": ("Wall", r"roughcast"), "brick": ("Wall", r"small (white|red) bricks"),
                    "feature": ("Wall", r"^(stone|marble|roughcast|small (white|red) bricks)$")}


def textures_for(kind: str) -> tuple[TextureEntry, ...]:
    category, pattern = TEXTURE_PATTERNS[kind]
    return tuple(t for t in load_textures() if t.category == category and re.search(pattern, t.name.lower()))


# Which catalogue names fit each furniture kind of the specs: a name pattern and the
# categories it may come from. Pieces hung on walls (elevation > 0) are never matched.
KIND_PATTERNS: dict[str, tuple[str, tuple[str, ...]]] = {
    "sofa": (r"^(sofa|couch|futon couch|winchester sofa|burlap sofa|clear sofa|sofa \d seats|corner sofa)$", ("Living room",)),
    "armchair": (r"^(armchair|winchester armchair|modern armchair)$", ("Living room", "Office")),
    "table": (r"^(table|oak table|round table|glass table|black table|table with tablecloth|coffee table|wooden (alder |teak )?table)$",
              ("Living room", "Office", "Kitchen")),
    "desk": (r"^(desk|wooden desk|desk table)$", ("Office",)),
    "chair": (r"^(chair|oak chair|chair with cushion|osaka chair|plastic chair|ryokan chair)$", ("Living room", "Office", "Kitchen")),
    "shelf": (r"^(bookcase|full bookcase|shelves|vertical shelves)$", ("Living room", "Office", "Bedroom")),
    "cabinet": (r"^(television cabinet|tv stand|dresser with drawers|drawers cabinet|chest|cupboard|lower cabinet)$",
                ("Living room", "Bedroom", "Kitchen")),
    "bed": (r"^(bed|iron bed|day bed)$", ("Bedroom",)),
    "wardrobe": (r"^wardrobe$", ("Bedroom",)),
    "nightstand": (r"^bedside table$", ("Bedroom",)),
    "lamp": (r"^(lamp|pedestal vase lamp)$", ("Lights",)),
    "plant": (r"^(plant|decorative plant|indoor plant|ficus|yucca|bamboo|spathiphyllum|spider plant)$", ("Living room",)),
    "kitchen_unit": (r"^(lower cabinet|sink cabinet|small lower cabinet)$", ("Kitchen",)),
    "fridge": (r"^(fridge|refrigerator|large fridge)$", ("Kitchen",)),
    "filing_cabinet": (r"^filing cabinet$", ("Office",)),
    "whiteboard": (r"^white board$", ("Office",)),
    # Things put on top surfaces, one pool per kind of surface (decor.SURFACE_POOLS).
    "prop": (r"^(coffee cup|coffee mug|cup|bowl|bowl with fruits|plate|teapot|vase|book|laptop|apple ibook|desk lamp|"
             r"little lamp|little plant|succulent plant|cactus|orchids|flowers|tulips|white lily|bonsai tree|"
             r"wine bottle|glass|milk|bread box|mini stereo|radio|clock|wireless phone|phone|tablet|box|candle|"
             r"newspaper|headphones|gift|frame chambord|frame h.i an)$",
             ("Living room", "Kitchen", "Office", "Bedroom", "Lights", "Miscellaneous")),
    "prop_desk": (r"^(apple imac 2004|apple imac 1998|laptop|apple ibook|inkjet printer and scanner|letter tray|penbox|"
                  r"phone|stapler|calendar|desk lamp|book|coffee mug|coffee cup|headphones|little plant|cactus|tablet|"
                  r"scissors|text marker|ruler)$", ("Office", "Lights", "Miscellaneous", "Kitchen", "Living room")),
    "prop_kitchen": (r"^(microwave|toaster|coffee machine|coffee maker|coffee brewer|bread box|bowl with fruits|bowl|"
                     r"teapot|knife stand|utensils pot|chopping board|wine bottle|oil servers|blender|mixer|squeezer|"
                     r"paper towel holder|spice tower|kitchen scale|plate|espresso kettle|apples)$", ("Kitchen",)),
    "prop_cabinet": (r"^(tv|tv 16:9|vase|radio|mini stereo|dvd player|playstation|book|gift|little plant|orchids|"
                     r"frame chambord|frame h.i an|candle|clock|speaker|bonsai tree|tulips)$",
                     ("Living room", "Miscellaneous", "Bedroom", "Lights")),
    "prop_nightstand": (r"^(clock|book|little lamp|mobile phone|apple iphone|glasses|watch|frame chambord|frame h.i an|"
                        r"cup|little plant|tablet|headphones)$", ("Bedroom", "Lights", "Miscellaneous", "Kitchen",
                                                                  "Living room")),
    "rug": (r"^(oriental rug|round carpet|tatami)$", ("Living room", "Miscellaneous")),
    # Small things left on the floor along the walls.
    "clutter": (r"^(backpack|basketball|soccer ball|teddy bear|handbag|sneakers|slippers|woman shoes|shopping basket|"
                r"clothes basket|crate|speaker|dustbin|recycling bin|cardboard box|open cardboard box|toy train|gift|"
                r"vase|puff|electric guitar|rocking horse|suitcase|doll house)$",
                ("Miscellaneous", "Bedroom", "Kitchen", "Bathroom", "Living room", "Office")),
}

# Kinds hung on a wall or from the ceiling: matched only among pieces with an elevation.
HUNG_PATTERNS: dict[str, tuple[str, tuple[str, ...]]] = {
    "wall_item": (r"^(cuckoo clock|dart game|wall flat tv|wall hanger|wall light)$", ("Miscellaneous", "Living room", "Lights")),
    "ceiling_light": (r"^(ceiling lamp|fluorescent light|ceiling fan)$", ("Lights", "Miscellaneous")),
}


@lru_cache(maxsize=64)
def entries_for(kind: str, dirs: tuple[str, ...] = LIBRARY_DIRS) -> tuple[CatalogEntry, ...]:
    """The catalogue's pieces for ``kind``: standing ones for KIND_PATTERNS, hung ones for HUNG_PATTERNS."""
    hung = kind in HUNG_PATTERNS
    pattern, categories = (HUNG_PATTERNS if hung else KIND_PATTERNS)[kind]
    rx = re.compile(pattern)
    return tuple(e for e in load_catalog(dirs) if e.category in categories and rx.match(e.name.lower())
                 and (e.elevation_m > 0.0) == hung)


def _to_local(vertices_obj: np.ndarray, entry: CatalogEntry) -> np.ndarray:
    """OBJ (x right, y up, z towards the front) -> local (front +y, z up), fitted to the
    catalogue's width, depth and height, footprint centred, standing on z = 0."""
    v = vertices_obj
    if entry.model_rotation is not None:
        v = v @ np.asarray(entry.model_rotation, float).reshape(3, 3).T
    # A proper rotation: x_local = -x_obj keeps the model's left and right (no mirroring).
    return _fit_box(np.column_stack([-v[:, 0], v[:, 2], v[:, 1]]), entry.size_m)


def _fit_box(v: np.ndarray, size_m: tuple[float, float, float]) -> np.ndarray:
    """``v`` scaled per axis to ``size_m`` (width, depth, height), footprint centred on the
    origin, standing on z = 0."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    extent = np.where(hi - lo > 1e-9, hi - lo, 1.0)
    unit = (v - (lo + hi) / 2) / extent  # each axis in [-0.5, 0.5]
    return unit * np.asarray(size_m) + [0.0, 0.0, 0.5 * size_m[2]]


# The code a model's cached form depends on (its key also names the library's version).
_MODEL_CODE = (__file__, obj.__file__, simplify.__file__)


@lru_cache(maxsize=512)  # every model the catalogue matches (277 today), once per process
def load_model(entry: CatalogEntry) -> CatalogModel:
    """The entry's mesh in the local furniture frame, with only the materials its faces use
    (their ``texture`` is the archive member), simplified to its size's face budget; from the
    disk cache where another process made it before."""
    key = (entry, file_stamp(entry.library), fast_simplification.__version__)
    return cached("catalog-models", key, lambda: _load_model(entry), _MODEL_CODE)


def _load_model(entry: CatalogEntry) -> CatalogModel:
    folder = entry.model.rsplit("/", 1)[0] + "/" if "/" in entry.model else ""
    z = open_archive(entry.library)
    obj_text = z.read(entry.model).decode("latin-1")
    mtl_names = re.findall(r"^mtllib\s+(.+?)\s*$", obj_text, flags=re.M)
    materials: dict[str, ObjMaterial] = {}
    for name in mtl_names:
        try:
            materials.update(parse_mtl(z.read(folder + name).decode("latin-1")))
        except KeyError:
            continue
    members = {n.lower(): n for n in z.namelist()}
    # Texture names as the archive spells them; a texture the archive lacks leaves the colour.
    materials = {k: replace(m, texture=members.get((folder + m.texture).lower())) if m.texture else m
                 for k, m in materials.items()}
    mesh = parse_obj(obj_text, materials)
    used = np.unique(mesh.face_material)
    remap = np.full(len(mesh.materials), -1, np.int64)
    remap[used] = np.arange(len(used))
    # Simplified in metres (the decimator's error thresholds are absolute), then fitted again:
    # the box must stay the catalogue's to the last vertex (supports, clearances).
    vertices, faces, face_material, uv = simplify_mesh(_to_local(mesh.vertices, entry), mesh.faces,
                                                       remap[mesh.face_material], mesh.uv, face_budget(entry.size_m))
    return CatalogModel(entry, _fit_box(vertices, entry.size_m), faces, face_material, uv,
                        tuple(mesh.materials[i] for i in used), len(mesh.faces))
