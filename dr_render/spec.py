"""Scene specifications: one TOML file per named scene in ``scenes/``.

A spec describes the kind of space (size ranges, style, furniture) and the assembly turns
spec + seed into a concrete scene. Specs are validated on load, so a typo in a spec fails
with the file and key named, not somewhere inside a render.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from .errors import DrRenderError
from .paths import SCENES_DIR
from .io.reading import reading

FURNITURE_KINDS = ("sofa", "table", "shelf", "cabinet", "bed", "desk", "chair", "armchair", "wardrobe", "nightstand",
                   "lamp", "plant", "kitchen_unit", "fridge", "filing_cabinet", "whiteboard")
FLOOR_KINDS = ("wood", "tile", "fabric")
# Blender's bundled CC0 environment maps (Poly Haven) seen through the windows.
HDRIS = ("city", "courtyard", "forest", "sunrise", "sunset")
ANIMAL_SHARE = 0.3  # of the cast, by default
# Where animals come from, in order of preference: 0 A.D.'s artist models (CC BY-SA 3.0, where it has
# the category and Debian's 0ad-data is installed), then our procedural bodies (CC0).
ANIMAL_SOURCES = ("0ad", "procedural")
ANIMAL_CATEGORIES = ("dog", "cat", "horse", "sheep", "cow", "pig", "goat", "deer", "chimp", "bear", "fox", "rabbit",
                     "bird")


class UnknownSceneError(DrRenderError):
    pass


class SpecError(DrRenderError):
    pass


Range = tuple[float, float]


@dataclass(frozen=True)
class AnnexSpec:
    """A second room beside the main one, through a doorway in the main room's east wall."""

    probability: float
    width_m: Range
    depth_m: Range
    furniture: dict[str, tuple[int, int]]


@dataclass(frozen=True)
class PeopleSources:
    """The user's own files for the cast (all empty: stock MakeHuman bodies and captured clips)."""

    motions: tuple[str, ...] = ()  # BVH files: the acts people perform at their stops
    characters: tuple[str, ...] = ()  # rigged .glb / .gltf / .fbx characters: the bodies
    smplx_model: str | None = None  # SMPL-X model .npz ...
    amass: tuple[str, ...] = ()  # ... and the AMASS motion .npz files its people perform
    # The glTF each character is read from, where it is not the character file itself (an FBX
    # converted before assembly: pipeline.prepare_people); not part of what the user named.
    readable: tuple[str, ...] = ()

    def character_file(self, index: int) -> str:
        """The glTF file to read character ``index`` from."""
        return (self.readable or self.characters)[index]

    def __post_init__(self) -> None:
        for path in (*self.motions, *self.characters, *self.amass, *([self.smplx_model] if self.smplx_model else [])):
            if not Path(path).is_file():
                raise SpecError(f"{path}: no such file")
        if bool(self.smplx_model) != bool(self.amass):
            raise SpecError("SMPL-X people need both a body model (--smplx-model, a SMPL-X .npz) "
                            "and motion (--amass, AMASS .npz files)")
        for path in self.characters:
            if Path(path).suffix.lower() not in (".glb", ".gltf", ".fbx"):
                raise SpecError(f"{path}: characters must be .glb, .gltf or .fbx files")
        for path in self.motions:
            if Path(path).suffix.lower() != ".bvh":
                raise SpecError(f"{path}: motion files must be .bvh (AMASS .npz goes with --amass)")

    def as_dict(self) -> dict:
        return {"motions": list(self.motions), "characters": list(self.characters),
                "smplx_model": self.smplx_model, "amass": list(self.amass)}

    @classmethod
    def from_dict(cls, data: dict, base: Path = Path(".")) -> "PeopleSources":
        """From a spec's ``[people]`` table or stored metadata; relative paths are taken from ``base``."""
        def resolve(value: str) -> str:
            return str((base / value).resolve()) if not Path(value).is_absolute() else value

        model = data.get("smplx_model")
        return cls(tuple(resolve(p) for p in data.get("motions", ())), tuple(resolve(p) for p in data.get("characters", ())),
                   resolve(model) if model else None, tuple(resolve(p) for p in data.get("amass", ())))


@dataclass(frozen=True)
class SceneSpec:
    name: str
    kind: str
    description: str
    width_m: Range
    depth_m: Range
    height_m: Range
    wall_colors: tuple[tuple[float, float, float], ...]
    floor_kinds: tuple[str, ...]
    furniture: dict[str, tuple[int, int]]  # kind -> (min count, max count)
    lights: tuple[int, int]
    actors: tuple[int, int]
    windows: tuple[int, int] = (1, 2)
    doors: tuple[int, int] = (1, 1)
    hdris: tuple[str, ...] = HDRIS
    annex: AnnexSpec | None = None
    people: PeopleSources = PeopleSources()
    animal_share: float = ANIMAL_SHARE  # chance that an actor is an animal rather than a person
    animals: tuple[str, ...] = ANIMAL_CATEGORIES  # the categories animals are drawn from
    animal_sources: tuple[str, ...] = ANIMAL_SOURCES  # where they come from, by preference


def _range(table: dict, key: str, where: str) -> Range:
    value = table.get(key)
    if not (isinstance(value, list) and len(value) == 2 and all(isinstance(v, (int, float)) for v in value)):
        raise SpecError(f"{where}: '{key}' must be a [min, max] pair of numbers")
    lo, hi = float(value[0]), float(value[1])
    if not 0 < lo <= hi:
        raise SpecError(f"{where}: '{key}' must satisfy 0 < min <= max, got {value}")
    return lo, hi


def _check_keys(table: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise SpecError(f"{where}: unknown keys {unknown}; allowed: {sorted(allowed)}")


def parse_spec(data: dict, where: str) -> SceneSpec:
    _check_keys(data, {"name", "kind", "description", "room", "style", "furniture", "lights", "actors", "windows",
                       "doors", "annex", "people", "animal_share", "animals", "animal_sources"}, where)
    animal_share = data.get("animal_share", ANIMAL_SHARE)
    if not isinstance(animal_share, (int, float)) or not 0 <= animal_share <= 1:
        raise SpecError(f"{where}: 'animal_share' must be a number in [0, 1]")
    animal_pool = check_animals(data.get("animals", list(ANIMAL_CATEGORIES)), where)
    animal_sources = check_animal_sources(data.get("animal_sources", list(ANIMAL_SOURCES)), where)
    people_table = data.get("people", {})
    _check_keys(people_table, {"motions", "characters", "smplx_model", "amass"}, f"{where} [people]")
    room, style, furniture = data.get("room", {}), data.get("style", {}), data.get("furniture", {})
    _check_keys(room, {"width_m", "depth_m", "height_m"}, f"{where} [room]")
    _check_keys(style, {"wall_colors", "floor", "hdri"}, f"{where} [style]")
    hdris = tuple(style.get("hdri", HDRIS))
    if not hdris or any(h not in HDRIS for h in hdris):
        raise SpecError(f"{where}: [style] hdri must list some of {HDRIS}, got {list(hdris)}")
    _check_keys(furniture, set(FURNITURE_KINDS), f"{where} [furniture]")
    floors = tuple(style.get("floor", ["wood"]))
    bad_floors = [f for f in floors if f not in FLOOR_KINDS]
    if bad_floors or not floors:
        raise SpecError(f"{where}: [style] floor must list some of {FLOOR_KINDS}, got {list(floors)}")
    colors = tuple(tuple(float(c) for c in rgb) for rgb in style.get("wall_colors", [[0.8, 0.8, 0.78]]))
    if not colors or any(len(rgb) != 3 or not all(0 <= c <= 1 for c in rgb) for rgb in colors):
        raise SpecError(f"{where}: [style] wall_colors must be a list of linear RGB triples in [0, 1]")
    counts = _counts(furniture, f"{where} [furniture]")
    annex = None
    if "annex" in data:
        table = data["annex"]
        _check_keys(table, {"probability", "width_m", "depth_m", "furniture"}, f"{where} [annex]")
        probability = table.get("probability", 1.0)
        if not isinstance(probability, (int, float)) or not 0 <= probability <= 1:
            raise SpecError(f"{where}: [annex] probability must be in [0, 1]")
        _check_keys(table.get("furniture", {}), set(FURNITURE_KINDS), f"{where} [annex.furniture]")
        annex = AnnexSpec(float(probability), _range(table, "width_m", f"{where} [annex]"),
                          _range(table, "depth_m", f"{where} [annex]"),
                          _counts(table.get("furniture", {}), f"{where} [annex.furniture]"))
    lights = data.get("lights", [1, 2])
    actors = data.get("actors", [1, 2])
    windows = data.get("windows", [1, 2])
    doors = data.get("doors", [1, 1])
    for key, value in (("lights", lights), ("actors", actors), ("windows", windows), ("doors", doors)):
        if not (isinstance(value, list) and len(value) == 2 and 0 <= value[0] <= value[1]):
            raise SpecError(f"{where}: '{key}' must be a [min, max] count")
    return SceneSpec(
        name=str(data.get("name", "")),
        kind=str(data.get("kind", "room")),
        description=str(data.get("description", "")),
        width_m=_range(room, "width_m", f"{where} [room]"),
        depth_m=_range(room, "depth_m", f"{where} [room]"),
        height_m=_range(room, "height_m", f"{where} [room]"),
        wall_colors=colors,
        floor_kinds=floors,
        furniture=counts,
        lights=(int(lights[0]), int(lights[1])),
        actors=(int(actors[0]), int(actors[1])),
        windows=(int(windows[0]), int(windows[1])),
        doors=(int(doors[0]), int(doors[1])),
        hdris=hdris,
        annex=annex,
        people=PeopleSources.from_dict(people_table, Path(where).parent),
        animal_share=float(animal_share),
        animals=animal_pool,
        animal_sources=animal_sources,
    )


def check_animal_sources(names, where: str) -> tuple[str, ...]:
    """Animal sources by preference, each one we know ("procedural" alone keeps a dataset CC0)."""
    names = tuple(names)
    unknown = [n for n in names if n not in ANIMAL_SOURCES]
    if not names or unknown or len(set(names)) != len(names):
        raise SpecError(f"{where}: animal sources must be distinct names from {', '.join(ANIMAL_SOURCES)}; "
                        f"got {list(names)}")
    return names


def check_animals(names, where: str) -> tuple[str, ...]:
    """A pool of animal categories, each one we can build."""
    names = tuple(names)
    unknown = [n for n in names if n not in ANIMAL_CATEGORIES]
    if not names or unknown:
        raise SpecError(f"{where}: unknown animal categories {unknown or '(none given)'}; known: "
                        f"{', '.join(ANIMAL_CATEGORIES)}")
    return names


def _counts(table: dict, where: str) -> dict[str, tuple[int, int]]:
    counts = {}
    for kind, value in table.items():
        if not (isinstance(value, list) and len(value) == 2 and 0 <= value[0] <= value[1]):
            raise SpecError(f"{where}: {kind} must be a [min, max] count")
        counts[kind] = (int(value[0]), int(value[1]))
    return counts


def known_scenes(scenes_dir: Path = SCENES_DIR) -> list[str]:
    return sorted(p.stem for p in scenes_dir.glob("*.toml"))


def load_spec(name: str, scenes_dir: Path = SCENES_DIR) -> SceneSpec:
    """The spec named ``name``; an unknown name lists the known ones."""
    path = scenes_dir / f"{name}.toml"
    if not path.is_file():
        raise UnknownSceneError(f"unknown scene {name!r}; known scenes: {', '.join(known_scenes(scenes_dir))}")
    with reading(path, "scene spec (TOML)"):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    spec = parse_spec(data, str(path))
    if spec.name != name:
        raise SpecError(f"{path}: 'name' is {spec.name!r} but the file is named {name!r}")
    return spec
