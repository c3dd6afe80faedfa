"""Where the repository's data folders (scene specs, trajectory presets) live."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
SCENES_DIR = REPO_ROOT / "scenes"
TRAJECTORIES_DIR = REPO_ROOT / "trajectories"
