"""One table of layering rules for every package (docs/ARCHITECTURE.md), checked on the source
with ``ast``; each rule is also shown to catch a planted violation."""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SOURCES = ("dr_render", "dynamic_stereo", "blender_addons")

# Package (module prefix) -> the project modules (prefixes) its files may import. Data flows one
# way: spec -> assembly -> trajectory -> backend -> writer -> io -> data -> model; the
# orchestrators (pipeline, cli, batch, validate, repair, ...) are not listed and may use any.
FOUNDATION = ("dr_render.errors", "dr_render.paths", "dr_render.seeding", "dr_render.cameras", "dr_render.geometry",
              "dr_render.srgb")
RULES: dict[str, tuple[str, ...]] = {
    **{name: () for name in ("dr_render.errors", "dr_render.paths", "dr_render.seeding", "dr_render.cameras",
                             "dr_render.srgb", "dr_render.visualize", "dr_render.leases",
                             "dr_render.lifeline")},
    "dr_render.geometry": ("dr_render.cameras",),
    "dr_render.io": ("dr_render.io", "dr_render.errors", "dr_render.cameras"),
    "dr_render.spec": ("dr_render.errors", "dr_render.paths", "dr_render.io.reading"),
    "dr_render.settings": ("dr_render.errors", "dr_render.io.storage"),
    "dr_render.assembly": ("dr_render.assembly", "dr_render.spec", "dr_render.io.reading", "dr_render.io.archives",
                           "dr_render.io.disk_cache", *FOUNDATION),
    "dr_render.trajectory": ("dr_render.assembly", "dr_render.io.reading", *FOUNDATION),
    "dr_render.annotations": ("dr_render.assembly.types", "dr_render.io", *FOUNDATION),
    "dr_render.backends": ("dr_render.backends", "dr_render.assembly.types", "dr_render.annotations",
                           "dr_render.camera_effects", "dr_render.settings", "dr_render.io.exr", "dr_render.io.archives",
                           *FOUNDATION),
    "dr_render.writer": ("dr_render.annotations", "dr_render.io", *FOUNDATION),
    "dr_render.data": ("dr_render.data", "dr_render.io", *FOUNDATION),
    "dynamic_stereo": ("dynamic_stereo", "dr_render.io", "dr_render.data", "dr_render.visualize"),
    "blender_addons": ("dr_render.backends", "dr_render.pipeline", "dr_render.settings", "dr_render.spec",
                       "dr_render.trajectory"),
}
# Blender itself: imported only by the backend and the add-on, and started as a child process
# (``python -m dr_render.backends...``) only by the backend.
BLENDER_MODULES = ("bpy", "mathutils")
BLENDER_IMPORTERS = ("dr_render.backends.blender", "blender_addons")
BACKEND_PROCESS = "dr_render.backends"


def module_of(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(source: str, module: str, is_package: bool) -> tuple[set[str], set[str]]:
    """Absolute names of the modules ``source`` imports (``from x import y`` counts as x.y too, so
    that ``from . import io`` is seen), and the modules its ``from`` statements name."""
    package = module if is_package else module.rpartition(".")[0]
    out, heads = set(), set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.add(name)
            heads.add(name)
            out |= {f"{name}.{alias.name}" for alias in node.names}
    return out, heads


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def violations(files: dict[str, tuple[str, bool]]) -> list[str]:
    """Every broken rule in ``files`` (module name -> (source, is a package's __init__))."""
    known = set(files)
    found = []
    for module, (source, is_package) in sorted(files.items()):
        names, heads = imports(source, module, is_package)
        found += [f"{module} imports {h}, which is no module of the project" for h in sorted(heads)
                  if h.split(".")[0] in ("dr_render", "dynamic_stereo", "blender_addons") and h not in known]
        rule = max((p for p in RULES if _under(module, p)), key=len, default=None)
        for name in sorted(names):
            if rule and name.split(".")[0] in ("dr_render", "dynamic_stereo", "blender_addons") \
                    and (name in known or name.rpartition(".")[0] in known) \
                    and not any(_under(name, allowed) for allowed in RULES[rule]) and not _under(name, module):
                found.append(f"{module} imports {name} (rule of {rule})")
            if name.split(".")[0] in BLENDER_MODULES and not any(_under(module, p) for p in BLENDER_IMPORTERS):
                found.append(f"{module} imports {name} (Blender outside the backend)")
        if not _under(module, BACKEND_PROCESS):
            for node in ast.walk(ast.parse(source)):
                if isinstance(node, ast.Constant) and isinstance(node.value, str) and \
                        node.value.startswith(BACKEND_PROCESS + "."):
                    found.append(f"{module} starts the backend as a process ({node.value})")
    return found


def project_files() -> dict[str, tuple[str, bool]]:
    return {module_of(p, REPO): (p.read_text(), p.name == "__init__.py")
            for top in SOURCES for p in (REPO / top).rglob("*.py")}


def test_every_package_keeps_its_layer():
    files = project_files()
    assert {"dr_render.io.layout", "dr_render.assembly.people.byo", "dynamic_stereo.videos", "blender_addons.dr_render_addon"
            } <= set(files)
    assert violations(files) == []


@pytest.mark.parametrize("module, source, expected", [
    ("dr_render.io.sequence", "from ..writer import write_view_frame", "rule of dr_render.io"),
    ("dr_render.spec", "from .assembly import assemble", "rule of dr_render.spec"),
    ("dr_render.settings", "from .pipeline import plan_sequence", "rule of dr_render.settings"),
    ("dr_render.assembly.rooms.room", "from ...backends.blender import renderer", "rule of dr_render.assembly"),
    ("dr_render.assembly.people.byo", "from ...io.sequence import Sequence", "rule of dr_render.assembly"),
    ("dr_render.trajectory", "from .writer import write_view_frame", "rule of dr_render.trajectory"),
    ("dr_render.annotations", "from .pipeline import render_sequence", "rule of dr_render.annotations"),
    ("dr_render.backends.blender.renderer", "from ...writer import write_view_frame", "rule of dr_render.backends"),
    ("dr_render.writer", "from .validate import validate_sequence", "rule of dr_render.writer"),
    ("dr_render.data.readers", "from ..validate import validate_sequence", "rule of dr_render.data"),
    ("dynamic_stereo.videos", "from dr_render.writer import write_view_frame", "rule of dynamic_stereo"),
    ("blender_addons.dr_render_addon", "from dr_render.validate import validate_sequence", "rule of blender_addons"),
    ("dr_render.cameras", "from .annotations import ViewFrame", "rule of dr_render.cameras"),
    ("dr_render.preview", "import bpy", "Blender outside the backend"),
    ("dr_render.assembly.people.byo", "from ..io.sequence import Sequence", "no module of the project"),
    ("dr_render.assembly.people.byo",
     "import subprocess, sys\nsubprocess.run([sys.executable, '-m', 'dr_render.backends.blender.convert_character'])",
     "starts the backend as a process"),
])
def test_each_rule_catches_a_planted_violation(module, source, expected):
    files = project_files()
    is_package = files[module][1]
    files[module] = (files[module][0] + "\n" + source + "\n", is_package)
    found = violations(files)
    assert any(expected in v and v.startswith(module) for v in found), found
