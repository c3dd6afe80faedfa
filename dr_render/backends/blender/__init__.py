"""Blender Cycles backend: builds an assembled scene in bpy, renders it, decodes the passes.

Only this package (and ``blender_addons/``) imports bpy; ``passes`` is plain numpy so the
decoders can be tested and reused without Blender.
"""

from __future__ import annotations

import re
from types import ModuleType

from ...errors import DrRenderError


class BlenderUnavailable(DrRenderError):
    pass


def import_bpy() -> ModuleType:
    """bpy, or an error that says how to get it working."""
    try:
        import bpy
    except ImportError as exc:
        lib = re.search(r"(lib[\w.+-]+\.so[\w.]*)", str(exc))
        if lib:
            raise BlenderUnavailable(
                f"bpy cannot load the system library {lib.group(1)}: run `bash install.sh` "
                "(it apt-installs Blender's X11/GL libraries), then retry"
            ) from exc
        raise BlenderUnavailable(
            f"bpy (Blender as a Python module) is not importable ({exc}): run `bash install.sh`, "
            "which installs bpy==5.0.1 for Python 3.11 into .venv"
        ) from exc
    return bpy
