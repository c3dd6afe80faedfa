"""`dr-render batch --ray-address` on a real multi-node Ray cluster on this machine (a head and
two worker nodes, every process on 127.0.0.1): a node that dies mid-render and a driver that is
killed mid-job both end with every sequence done once, the frames rendered before the loss
kept, and never two renders of one sequence at once (issue 46)."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

from dr_render.batch import frames_written
from dr_render.leases import read_holder
from helpers import RAY_LOOPBACK, renders_under

cluster_utils = pytest.importorskip("ray.cluster_utils")

NODE = {"num_cpus": 1, "node_ip_address": "127.0.0.1"}
FRAMES = 5
JOB = f"""name = "c"
out = "out"
lease_expiry_s = 600
[render]
resolution = "64x48"
samples = 4
camera = "clean"
actors = 1
threads = 1
[splits.train]
sequences = 2
frames = {FRAMES}
scenes = ["room_0", "room_1"]
"""


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A head (no CPUs: nothing runs there) and two worker nodes of one CPU each, with their
    token in a home of their own (not the user's ~/.ray)."""
    home = tmp_path_factory.mktemp("ray_home")
    with pytest.MonkeyPatch.context() as env:
        env.setenv("HOME", str(home))
        for key, value in {**RAY_LOOPBACK, "RAY_USAGE_STATS_ENABLED": "0"}.items():
            env.setenv(key, value)
        ray_cluster = cluster_utils.Cluster(initialize_head=True, head_node_args={
            "num_cpus": 0, "node_ip_address": "127.0.0.1", "include_dashboard": False})
        try:
            workers = [ray_cluster.add_node(**NODE) for _ in range(2)]
            ray_cluster.wait_for_nodes()
            yield ray_cluster, workers, {**os.environ}
        finally:
            ray_cluster.shutdown()


def _driver(job: Path, address: str, env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dr_render.cli", "batch", str(job), "--quiet", "--no-estimate",
                             "--ray-address", address], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)


class RenderWatch:
    """Samples the render processes of a job until stopped: the most seen at once per sequence."""

    def __init__(self, out: Path):
        self.out, self.most, self._stop = out, Counter(), threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        while not self._stop.wait(0.2):
            self.most |= renders_under(self.out)

    def stop(self) -> Counter:
        self._stop.set()
        self._thread.join()
        return self.most


def _sequence_with_frames(out: Path, at_least: int, driver: subprocess.Popen) -> Path:
    """The first sequence folder with ``at_least`` whole frames written (waiting for one)."""
    deadline = time.time() + 300
    while True:
        for seq in sorted((out / "train").glob("*")):
            if frames_written(seq, FRAMES) >= at_least:
                return seq
        assert driver.poll() is None and time.time() < deadline, "the job ended before anything could be lost"
        time.sleep(0.1)


def _frame_files(seq: Path) -> dict[str, tuple[int, int]]:
    """Every frame file of a sequence, with its inode and modification time (rewritten: both change)."""
    return {str(p.relative_to(seq)): (p.stat().st_ino, p.stat().st_mtime_ns)
            for p in seq.glob("*/*/*") if p.is_file() and not p.name.startswith(".")}


def _finished(driver: subprocess.Popen, out: Path) -> tuple[dict, str]:
    stdout, stderr = driver.communicate(timeout=600)
    assert driver.returncode == 0, stdout + stderr[-3000:]
    manifest = json.loads((out / "manifest.json").read_text())
    assert {v["state"] for v in manifest.values()} == {"done"} and len(manifest) == 2, manifest
    assert all(frames_written(out / key, FRAMES) == FRAMES for key in manifest)
    return manifest, stdout


def _ray_says(address: str, env: dict, code: str) -> str:
    """What a Ray task on the cluster prints (``code`` is its body, run with ``ray`` imported)."""
    script = (f"import ray\nray.init(address={address!r}, log_to_driver=False)\n"
              f"@ray.remote(num_cpus=1)\ndef task():\n" + "".join(f"    {line}\n" for line in code.splitlines()) +
              "print(ray.get(task.remote()))\n")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=180, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout.strip().splitlines()[-1]


def _job_under_way(cluster, tmp_path: Path, frames: int):
    """The job submitted to the cluster by a driver of its own, watched, once one of its sequences
    has ``frames`` whole frames: the output, the driver, the watch, that sequence and its files."""
    ray_cluster, _, env = cluster
    (tmp_path / "job.toml").write_text(JOB)
    out = tmp_path / "out"
    driver, watch = _driver(tmp_path / "job.toml", ray_cluster.address, env), RenderWatch(out)
    seq = _sequence_with_frames(out, frames, driver)
    return out, driver, watch, seq, _frame_files(seq)


@pytest.mark.render
def test_a_node_that_dies_mid_render_loses_nothing_and_renders_nothing_twice(cluster, tmp_path):
    ray_cluster, workers, env = cluster
    out, driver, watch, seq, kept = _job_under_way(cluster, tmp_path, 2)
    holder = read_holder(out / "locks" / f"train__{seq.name}.lock")
    lost = next(node for node in workers if node.node_id == holder["ray_node"])
    ray_cluster.remove_node(lost, allow_graceful=False)  # its raylet and workers killed: the node died
    manifest, stdout = _finished(driver, out)
    most = watch.stop()
    assert max(most.values()) == 1 and len(most) == 2, most  # each sequence rendered, never by two at once
    key = f"train/{seq.name}"
    assert manifest[key]["attempts"] == 2 and {v["attempts"] for k, v in manifest.items() if k != key} == {1}
    now = _frame_files(seq)
    assert all(now[name] == stamp for name, stamp in kept.items()), "frames rendered before the loss were redone"
    assert len(now) > len(kept)
    assert "used: " in stdout  # what the renders used, as in local mode
    # A lease held on a node the cluster has declared dead is free at once, whatever host it names.
    code = ("import json, pathlib, tempfile, time\nfrom dr_render.leases import expired\n"
            "lock = pathlib.Path(tempfile.mkdtemp()) / 'l.lock'\nseen = []\n"
            f"for node in ({lost.node_id!r}, ray.get_runtime_context().get_node_id()):\n"
            "    lock.write_text(json.dumps({'host': 'elsewhere', 'pid': 1, 'ray_node': node}))\n"
            "    seen.append(expired(lock, 600))\n"
            "return seen")
    assert _ray_says(ray_cluster.address, env, code) == "[True, False]"
    ray_cluster.add_node(**NODE)  # for the next test: two worker nodes again
    ray_cluster.wait_for_nodes()


@pytest.mark.render
def test_a_driver_killed_mid_job_and_run_again_loses_nothing(cluster, tmp_path):
    ray_cluster, _, env = cluster
    out, driver, watch, seq, kept = _job_under_way(cluster, tmp_path, 1)
    driver.send_signal(signal.SIGKILL)
    driver.communicate()
    deadline = time.time() + 60
    while renders_under(out):  # Ray ends a dead driver's tasks; their renders end with them
        assert time.time() < deadline, f"renders outlived their driver: {renders_under(out)}"
        time.sleep(0.5)
    manifest, _ = _finished(_driver(tmp_path / "job.toml", ray_cluster.address, env), out)
    most = watch.stop()
    assert max(most.values()) == 1, most
    now = _frame_files(seq)
    assert all(now[name] == stamp for name, stamp in kept.items()), "frames rendered before the kill were redone"
    assert manifest[f"train/{seq.name}"]["attempts"] == 2
