"""Where the repository's data folders (scene specs, trajectory presets) live, and how a file's
place is recorded so that it reads the same on every machine."""

import sysconfig
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
SCENES_DIR = REPO_ROOT / "scenes"
TRAJECTORIES_DIR = REPO_ROOT / "trajectories"


def _package_roots() -> tuple[Path, ...]:
    paths = sysconfig.get_paths()
    return tuple(dict.fromkeys(Path(paths[k]).resolve() for k in ("purelib", "platlib")))


def portable(path: str | Path) -> str:
    """A file's place as metadata records it: inside an installed Python package as
    ``site-packages/<package>/...`` (the virtual environment lives elsewhere on another node) and
    inside this repository relative to it; system and user files, and what is no absolute path
    (a clip's own name), as given."""
    if not Path(path).is_absolute():
        return str(path)
    try:
        resolved = Path(path).resolve()
    except (OSError, RuntimeError):
        return str(path)
    for root in _package_roots():
        if resolved.is_relative_to(root):
            return f"site-packages/{resolved.relative_to(root).as_posix()}"
    if resolved.is_relative_to(REPO_ROOT):
        return resolved.relative_to(REPO_ROOT).as_posix()
    return str(path)
