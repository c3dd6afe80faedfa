"""DynamicStereo on a tiny rendered sequence: training steps lower the loss, an interrupted
run resumes to the same weights, DDP under torchrun, and the three command lines."""

import csv
import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest
import torch
from torch.utils.data import default_collate

from dr_render.data import StereoVideoDataset
from dr_render.io.exr import read_exr
from dynamic_stereo import DynamicStereo, load_model, save_checkpoint
from dynamic_stereo.train import TrainConfig, optimizer_and_schedule, train, train_step

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def train_sequence(tmp_path_factory):
    """288x96 (wide enough for the model's 256 px minimum), 4 frames, rendered by the CLI (clean
    images: the camera effects' own render call is not what these tests are about)."""
    out = tmp_path_factory.mktemp("ds") / "seq"
    cmd = [sys.executable, "-m", "dr_render.cli", "--scene", "apartment_0", "--seed", "3", "--frames", "4",
           "--resolution", "288x96", "--samples", "8", "--threads", "2", "--camera", "clean", "--quiet",
           "--out", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return out


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "random.pth"
    save_checkpoint(path, DynamicStereo())
    return path


def tiny_config(data, out, steps, save_every=2):
    return TrainConfig(data=(str(data),), out=str(out), steps=steps, crop=(96, 288), sample_len=2, iters=2, lr=1e-4,
                       augment=False, workers=0, save_every=save_every, log_every=1)


def test_training_steps_reduce_the_loss(train_sequence):
    torch.manual_seed(0)
    batch = default_collate([StereoVideoDataset(train_sequence, sample_len=2, mode="eval")[0]])
    model = DynamicStereo().train()
    optimizer, scheduler = optimizer_and_schedule(model, 1e-4, 1e-5, 100)
    losses = [train_step(model, model, optimizer, scheduler, batch, 2, 1.0, torch.device("cpu"))["loss"] for _ in range(5)]
    assert losses[-1] < 0.8 * losses[0], losses


def test_interrupted_training_resumes_to_the_same_weights(train_sequence, tmp_path):
    train(tiny_config(train_sequence, tmp_path / "straight", 3), log=lambda *_: None)
    train(tiny_config(train_sequence, tmp_path / "resumed", 3, save_every=100), log=lambda *_: None, stop_at=2)
    messages = []
    train(tiny_config(train_sequence, tmp_path / "resumed", 3, save_every=100), log=messages.append)
    assert any("resuming" in m and "step 2" in m for m in messages)
    a = torch.load(tmp_path / "straight" / "checkpoints" / "step_000003.pth", weights_only=False)
    b = torch.load(tmp_path / "resumed" / "checkpoints" / "step_000003.pth", weights_only=False)
    assert all(torch.allclose(a["model"][k], b["model"][k], atol=1e-6) for k in a["model"])
    rows = list(csv.DictReader((tmp_path / "resumed" / "train_log.csv").open()))
    assert [int(r["step"]) for r in rows] == [1, 2, 3] and all(np.isfinite(float(r["loss"])) for r in rows)
    assert json.loads((tmp_path / "resumed" / "config.json").read_text())["steps"] == 3


def test_ddp_under_torchrun_on_our_output_mixed_with_the_released_layout(train_sequence, tmp_path):
    export = [sys.executable, "-m", "dr_render.cli", "export", "--format", "dynamic-replica", str(train_sequence),
              str(tmp_path / "dr"), "--no-tracks"]
    subprocess.run(export, check=True, capture_output=True, timeout=300)
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2", "-m", "dynamic_stereo.cli",
           "train", "--data", str(train_sequence), "--data", f"{tmp_path / 'dr'}:0.5", "--out", str(tmp_path / "ddp"),
           "--steps", "2", "--crop", "96x288",
           "--sample-len", "2", "--iters", "2", "--no-augment", "--workers", "0", "--device", "cpu", "--lr", "1e-4"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    assert load_model(tmp_path / "ddp" / "checkpoints" / "step_000002.pth") is not None
    rows = list(csv.DictReader((tmp_path / "ddp" / "train_log.csv").open()))
    assert [int(r["step"]) for r in rows] == [1, 2]
    config = json.loads((tmp_path / "ddp" / "config.json").read_text())
    assert config["ratios"] == [1.0, 0.5] and config["data"][1] == str(tmp_path / "dr")


def test_dr_eval_writes_per_sequence_and_pooled_metrics(train_sequence, checkpoint, tmp_path):
    out = tmp_path / "eval.json"
    result = subprocess.run([sys.executable, "-m", "dynamic_stereo.cli", "eval", str(train_sequence), "--checkpoint",
                             str(checkpoint), "--iters", "2", "--window", "4", "--out", str(out)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    report = json.loads(out.read_text())
    assert set(report["sequences"]) == {"seq"} and report["sequences"]["seq"]["frames"] == 4
    for definition in ("standard", "released"):
        assert {"epe", "epe_bad_0.5px", "epe_bad_1px", "epe_bad_2px", "epe_bad_3px", "tepe", "tepe_bad_1px",
                "tepe_bad_3px"} <= set(report["pooled"][definition])
    assert "pooled" in result.stdout and "seq" in result.stdout


def test_dr_infer_on_a_stereo_video_folder(train_sequence, checkpoint, tmp_path):
    video = tmp_path / "my_video"
    for view in ("left", "right"):
        (video / view).mkdir(parents=True)
        for i in range(3):
            png = train_sequence / view / "rgb" / f"{i:06d}.png"
            assert png.is_file(), sorted((train_sequence / view / "rgb").iterdir())
            (video / view / f"frame_{i:03d}.png").write_bytes(png.read_bytes())
    out = tmp_path / "infer"
    result = subprocess.run([sys.executable, "-m", "dynamic_stereo.cli", "infer", str(video), "--checkpoint", str(checkpoint),
                             "--iters", "2", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    folder = out / "my_video"
    disparity = [read_exr(folder / "disparity" / f"{i:06d}.exr") for i in range(3)]
    assert all(d.shape == (96, 288) and d.dtype == np.float32 and (d >= 0).all() for d in disparity)
    png = cv2.imread(str(folder / "disparity" / "000001.png"), cv2.IMREAD_UNCHANGED)
    assert png.dtype == np.uint16 and np.abs(png / 256.0 - disparity[1]).max() <= 1 / 512 + 1e-6
    preview = cv2.VideoCapture(str(folder / "preview.mp4"))
    frames = []
    while (frame := preview.read())[0]:
        frames.append(frame[1])
    assert len(frames) == 3 and frames[0].shape == (96, 576, 3)


def test_command_lines_name_bad_input(checkpoint, tmp_path):
    result = subprocess.run([sys.executable, "-m", "dynamic_stereo.cli", "infer", str(tmp_path), "--checkpoint",
                             str(checkpoint), "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "left/ and right/" in result.stderr
    result = subprocess.run([sys.executable, "-m", "dynamic_stereo.cli", "eval", str(tmp_path), "--checkpoint",
                             str(tmp_path / "missing.pth")], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "does not exist" in result.stderr
