"""Training as in the paper: AdamW, one-cycle schedule, gradient clipping, crops of T-frame
clips from the dataset API (dr-render output, released Dynamic Replica, SceneFlow, mixed
by ratio), checkpoints that resume, DDP under ``torchrun``, CSV logs (docs/MODEL.md)."""

from __future__ import annotations

import csv
import json
import os
import re
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, Sampler

from dr_render.data import MixedStereoDataset, RandomCrop, StereoVideoDataset, paper_augmentation

from .checkpoint import load_state, model_state, read_checkpoint, save_checkpoint
from .losses import sequence_loss
from .model import DynamicStereo

CHECKPOINT_NAME = re.compile(r"step_(\d{6,})\.pth$")


@dataclass(frozen=True)
class TrainConfig:
    """Every training setting, saved in each checkpoint and in ``config.json``. Defaults are the paper's."""

    data: tuple[str, ...]
    out: str
    ratios: tuple[float, ...] | None = None   # one per data root; equal when None
    steps: int = 100_000
    batch_size: int = 1                       # per process (the paper: 1 on each of 8 GPUs)
    crop: tuple[int, int] = (384, 512)        # (H, W); W >= 256
    sample_len: int = 5
    iters: int = 10
    lr: float = 3e-4
    weight_decay: float = 1e-5
    clip: float = 1.0
    augment: bool = True
    workers: int = 2
    save_every: int = 1000
    log_every: int = 10
    seed: int = 0
    device: str = "auto"
    init: str | None = None                   # start from these weights (e.g. a released checkpoint)

    def validate(self) -> None:
        if not self.data:
            raise ValueError("give at least one data root (--data DIR)")
        if self.ratios is not None and len(self.ratios) != len(self.data):
            raise ValueError(f"{len(self.ratios)} ratios for {len(self.data)} data roots: give one per root")
        h, w = self.crop
        if h % 16 or w % 16 or w < 256:
            raise ValueError(f"crop {h}x{w}: both sides must be multiples of 16 and the width at least 256")
        if self.iters < 2 or self.steps < 1 or self.batch_size < 1:
            raise ValueError("iters must be >= 2, steps and batch_size >= 1")


class StepSampler(Sampler):
    """Item indices of the batches from ``first_step`` on, this rank's share: batch s of rank r
    holds items ((s * world + r) * B + j). Deterministic, so a resumed run sees the same data."""

    def __init__(self, first_step: int, steps: int, batch_size: int, rank: int, world: int):
        self.first_step, self.steps, self.batch_size, self.rank, self.world = first_step, steps, batch_size, rank, world

    def __iter__(self):
        for s in range(self.first_step, self.steps):
            base = (s * self.world + self.rank) * self.batch_size
            yield from range(base, base + self.batch_size)

    def __len__(self) -> int:
        return max(self.steps - self.first_step, 0) * self.batch_size


def training_set(config: TrainConfig) -> MixedStereoDataset:
    transform = paper_augmentation(config.crop) if config.augment else RandomCrop(config.crop)
    sources = [StereoVideoDataset(root, sample_len=config.sample_len, mode="train", transform=transform, seed=config.seed)
               for root in config.data]
    for root, source in zip(config.data, sources):
        if len(source) == 0:
            raise ValueError(f"no training samples of {config.sample_len} frames under {root}")
    ratios = list(config.ratios) if config.ratios else [1.0] * len(sources)
    world = dist.get_world_size() if dist.is_initialized() else 1
    return MixedStereoDataset(sources, ratios, length=config.steps * config.batch_size * world, seed=config.seed)


def latest_checkpoint(out: Path) -> Path | None:
    found = sorted((int(m.group(1)), p) for p in (out / "checkpoints").glob("step_*.pth") if (m := CHECKPOINT_NAME.search(p.name)))
    return found[-1][1] if found else None


def pick_device(name: str, local_rank: int) -> torch.device:
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        return torch.device("cuda", local_rank)
    return torch.device(name)


def setup_distributed() -> tuple[int, int, int]:
    """(rank, world size, local rank); initialises the process group under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return int(os.environ.get("RANK", "0")), world, int(os.environ.get("LOCAL_RANK", "0"))


def train(config: TrainConfig, log=print, stop_at: int | None = None) -> dict[str, float]:
    """Run (or resume) training to ``config.steps``, or only up to step ``stop_at`` (a job
    slot that ends early: a checkpoint is written there and the same call continues later).
    Returns the last step's loss and metrics."""
    config.validate()
    rank, world, local_rank = setup_distributed()
    device = pick_device(config.device, local_rank)
    out = Path(config.out)
    torch.manual_seed(config.seed)

    model = DynamicStereo().to(device)
    optimizer, scheduler = optimizer_and_schedule(model, config.lr, config.weight_decay, config.steps)
    step = 0
    resume = latest_checkpoint(out)
    if resume is not None:
        checkpoint = read_checkpoint(resume, device, weights_only=False)
        load_state(model, model_state(checkpoint))
        optimizer.load_state_dict(checkpoint["optimizer"])
        scheduler.load_state_dict(checkpoint["scheduler"])
        step = int(checkpoint["step"])
        log(f"resuming from {resume} at step {step}")
    elif config.init:
        load_state(model, model_state(read_checkpoint(config.init, device)))
        log(f"initialised from {config.init}")
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps(asdict(config), indent=2))

    net = model
    if world > 1:
        # The released time attention's qkv weights take no part in the forward pass.
        net = torch.nn.parallel.DistributedDataParallel(model, device_ids=[local_rank] if device.type == "cuda" else None,
                                                        find_unused_parameters=True)
    loader = DataLoader(training_set(config), batch_size=config.batch_size, num_workers=config.workers,
                        sampler=StepSampler(step, min(config.steps, stop_at or config.steps), config.batch_size, rank, world),
                        multiprocessing_context="spawn" if config.workers > 0 else None,
                        persistent_workers=config.workers > 0)
    log_path = out / "train_log.csv"
    last: dict[str, float] = {}
    model.train()
    started = time.perf_counter()
    for batch in loader:
        metrics = train_step(net, model, optimizer, scheduler, batch, config.iters, config.clip, device)
        step += 1
        last = {"step": step, **metrics, "lr": scheduler.get_last_lr()[0], "seconds": time.perf_counter() - started}
        if rank == 0:
            if step % config.log_every == 0 or step == config.steps or step == 1:
                append_csv(log_path, last)
                log(f"step {step}/{config.steps}  loss {last['loss']:.4f}  epe {last['epe']:.3f}  lr {last['lr']:.2e}")
            if step % config.save_every == 0 or step in (config.steps, stop_at):
                save_checkpoint(out / "checkpoints" / f"step_{step:06d}.pth", model, optimizer=optimizer.state_dict(),
                                scheduler=scheduler.state_dict(), step=step, train_config=asdict(config))
    if world > 1:
        dist.barrier()
        dist.destroy_process_group()
    return last


def optimizer_and_schedule(model: DynamicStereo, lr: float, weight_decay: float, steps: int):
    """AdamW and the released one-cycle schedule: 1% linear warm-up, then linear decay
    (over ``steps + 100``, as released, so the rate never reaches zero)."""
    optimizer = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=weight_decay, eps=1e-8)
    scheduler = torch.optim.lr_scheduler.OneCycleLR(optimizer, lr, total_steps=steps + 100, pct_start=0.01,
                                                    cycle_momentum=False, anneal_strategy="linear")
    return optimizer, scheduler


def train_step(net, model: DynamicStereo, optimizer, scheduler, batch: dict, iters: int, clip: float,
               device: torch.device) -> dict[str, float]:
    """One optimizer step on a batch of the dataset API: loss, backward, clipping, step."""
    img = batch["img"].to(device)  # (B, T, 2, 3, H, W)
    predictions = net(img[:, :, 0], img[:, :, 1], iters=iters)
    loss, metrics = sequence_loss(predictions, batch["disp"][:, :, 0].to(device), batch["disp_valid"][:, :, 0].to(device))
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), clip)
    optimizer.step()
    scheduler.step()
    return {"loss": loss.item(), **metrics}


def append_csv(path: Path, row: dict) -> None:
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)
