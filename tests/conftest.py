import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from helpers import CLI_TINY, TINY, moving_camera  # noqa: E402

from dr_render.pipeline import SequencePlan, plan_sequence, render_sequence  # noqa: E402
from dr_render.io.sequence import Sequence  # noqa: E402


@pytest.fixture(scope="session")
def static_plan() -> SequencePlan:
    """apartment_0 without actors, filmed by a camera that slides and turns every frame."""
    plan = plan_sequence("apartment_0", 3, TINY, n_actors=0)
    path = moving_camera(plan.path.cam2world("left", 0), plan.path.intrinsics, TINY.n_frames, plan.path.baseline_m)
    return SequencePlan(plan.scene, path, plan.sampled)


@pytest.fixture(scope="session")
def static_sequence(static_plan, tmp_path_factory) -> Sequence:
    out = tmp_path_factory.mktemp("static")
    render_sequence(static_plan, TINY, out, progress=False)
    return Sequence(out)


@pytest.fixture(scope="session")
def cli_sequence(tmp_path_factory) -> Sequence:
    """The real CLI on ``CLI_TINY`` (with persistent data, the default)."""
    out = tmp_path_factory.mktemp("cli") / "seq"
    cmd = [sys.executable, "-m", "dr_render.cli", *CLI_TINY, "--out", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return Sequence(out)


@pytest.fixture(scope="session")
def clean_cli_sequence(tmp_path_factory) -> Sequence:
    """The CLI's sequence again without camera effects (no motion blur, no camera images), and
    with Cycles rebuilding its scene for every call: neither may reach the ground truth."""
    out = tmp_path_factory.mktemp("cli_clean") / "seq"
    cmd = [sys.executable, "-m", "dr_render.cli", *CLI_TINY, "--no-persistent-data", "--camera", "clean",
           "--out", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return Sequence(out)


@pytest.fixture(scope="session")
def actor_settings():
    return replace(TINY, width=96, height=72)


@pytest.fixture(scope="session")
def sgbm_sequence(tmp_path_factory) -> Sequence:
    """Large enough (160x120) for a stereo matcher to have textured pixels to work with."""
    settings = replace(TINY, width=160, height=120, n_frames=2)
    out = tmp_path_factory.mktemp("sgbm")
    render_sequence(plan_sequence("apartment_0", 3, settings), settings, out, progress=False)
    return Sequence(out)
