"""``edgeradar train``: train a detector on a dataset folder, write a checkpoint that exports.

Deterministic with ``seed`` (shuffling, augmentation and initialisation are seeded;
torch runs its deterministic CPU kernels); resumable (``resume=True`` continues from the
checkpoint at ``out``, optimizer, schedule and generators included). Adam with a linear
warm-up and cosine decay, gradient clipping at 10, random mirror across the x axis.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from edgeradar_runtime import PostProcess

from .._io import check_output
from ..data.ground_truth import KRADAR_CLASS, POINT_CLASS
from ..errors import CheckpointError, ConfigError
from ..geometry import PAPER_ROI
from ..models import GridConfig, build_model
from ..models.features import feature_statistics
from ..models.head import HeadConfig, assign_targets, detection_loss
from ..models.registry import MODELS
from .checkpoint import check_model_revision, load_checkpoint, save_checkpoint
from .data import Sample, dataset_summary, flip_y, load_samples, preprocess_spec

TARGET_CLASS = {"tensor": KRADAR_CLASS[0], "points": POINT_CLASS[0]}  # the class the detector learns


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    epochs: int = 10
    batch_size: int = 4
    lr: float = 2e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 20
    seed: int = 0
    flip: bool = True
    max_steps: int | None = None  # stop early (tests, smoke runs)

    def __post_init__(self):
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0:
            raise ConfigError(f"train: epochs and batch size must be >= 1 and lr > 0, got {self}")


def _targets(spec, sample: Sample, flipped: bool, head: HeadConfig, cache: dict):
    key = (sample.key, flipped)
    if key not in cache:
        pts, boxes, vel = (flip_y(sample.points, sample.boxes, sample.velocities) if flipped
                           else (sample.points, sample.boxes, sample.velocities))
        cache[key] = (pts, assign_targets(spec, boxes, vel, head))
    return cache[key]


def _batch_targets(items):
    return {k: torch.as_tensor(np.stack([t[k] for _, t in items])) for k in items[0][1]}


def train(*args, **kwargs) -> dict:
    """Train ``model`` on ``data``; writes ``out`` after every epoch; returns the training summary.

    An existing ``out`` is refused unless ``force`` or ``resume``. Each epoch's checkpoint is
    written to a temporary name and renamed, so an interrupted run leaves the last complete
    epoch (``resume`` continues it), and one with ``force`` leaves the previous checkpoint
    until its first epoch is done.
    See :func:`_train` for the arguments. Runs with torch's deterministic algorithms on
    (scatter / index-add kernels otherwise add in a thread-dependent order), restored after.
    """
    previous = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True, warn_only=True)
    try:
        return _train(*args, **kwargs)
    finally:
        torch.use_deterministic_algorithms(previous)


def check_train_names(model: str, preprocess: str, with_density: bool = False,
                      preprocess_params: dict | None = None) -> dict:
    """Refuse an unknown model or preprocessing before any data is read; returns the preprocessing spec."""
    MODELS.get(model)
    return preprocess_spec(preprocess, preprocess_params, with_density)


def _train(model: str, data: str | Path, out: str | Path, preprocess: str = "p3dp", preprocess_params: dict | None = None,
          with_density: bool = False, model_config: dict | None = None, grid: GridConfig = GridConfig(),
          head: HeadConfig = HeadConfig(), config: TrainConfig = TrainConfig(), cache_dir=None, resume: bool = False,
          progress: Callable[..., None] | None = None, preprocess_progress=None, calib_default: bool = False,
          force: bool = False) -> dict:
    out = Path(out)
    spec = check_train_names(model, preprocess, with_density, preprocess_params)
    if not resume:  # resuming continues the checkpoint at ``out``: the one documented exception
        check_output(out, force, [data])
    samples = load_samples(data, spec, cache_dir, preprocess_progress, calib_default)
    if spec["kind"] == "tensor":
        spec["axes"] = _dataset_axes(data)
    if not samples:
        raise ConfigError(f"train: {data} holds no frames")
    ckpt = None
    if resume:
        ckpt = load_checkpoint(out)
        if ckpt["model"]["name"] != model or ckpt["preprocess"]["method"] != preprocess:
            raise CheckpointError(f"{out}: resuming a {ckpt['model']['name']} / {ckpt['preprocess']['method']} "
                                  f"checkpoint with --model {model} --preprocess {preprocess}")
        check_model_revision(ckpt["model"], str(out))
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    stats = ckpt["model"]["feature_stats"] if ckpt else _stats(samples, spec, rng)
    model_config = _follow_preprocess_frames(model, spec, model_config)
    net = build_model(model, ckpt["model"]["config"] if ckpt else model_config, spec["features"], stats, grid, PAPER_ROI)
    steps_per_epoch = int(np.ceil(len(samples) / config.batch_size))
    total_steps = config.epochs * steps_per_epoch
    opt = torch.optim.Adam(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    schedule = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: min(1.0, (s + 1) / config.warmup_steps)
                                                 * 0.5 * (1 + np.cos(np.pi * min(s, total_steps) / total_steps)))
    history: list[dict] = []
    start_epoch, step = 0, 0
    if ckpt:
        net.load_state_dict(ckpt["state_dict"])
        opt.load_state_dict(ckpt["optimizer"])
        schedule.load_state_dict(ckpt["scheduler"])
        history = list(ckpt["training"]["history"])
        start_epoch, step = ckpt["training"]["epochs_done"], ckpt["training"]["steps"]
        torch.set_rng_state(ckpt["rng"]["torch"])
        rng = np.random.default_rng()
        rng.bit_generator.state = ckpt["rng"]["numpy"]
    target_cache: dict = {}
    summary = {**dataset_summary(data, samples), "calib_default": calib_default}
    for epoch in range(start_epoch, config.epochs):
        net.train()
        t0 = time.perf_counter()
        order = rng.permutation(len(samples))
        losses = []
        dropped = np.zeros(2, dtype=np.int64)
        for b in range(steps_per_epoch):
            idx = order[b * config.batch_size:(b + 1) * config.batch_size]
            flips = rng.uniform(size=len(idx)) < 0.5 if config.flip else np.zeros(len(idx), bool)
            items = [_targets(net.anchor_spec, samples[i], bool(f), head, target_cache) for i, f in zip(idx, flips)]
            pts = [torch.as_tensor(p) for p, _ in items]
            masks = [torch.ones(len(p), dtype=torch.bool) for p in pts]
            loss, parts = detection_loss(net.forward_batch(pts, masks), _batch_targets(items), head)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
            opt.step()
            schedule.step()
            step += 1
            losses.append(float(loss.detach()))
            dropped += net.last_dropped.numpy()
            if progress:
                progress(1, epoch=epoch + 1, loss=losses[-1])
            if config.max_steps and step >= config.max_steps:
                break
        history.append({"epoch": epoch + 1, "loss": float(np.mean(losses)), "first_loss": losses[0],
                        "last_loss": losses[-1], "seconds": time.perf_counter() - t0, "steps": len(losses),
                        "dropped_points": int(dropped[0]), "dropped_pillars": int(dropped[1])})
        _save(out, net, spec, stats, head, opt, schedule, rng, history, epoch + 1, step, config, summary)
        if config.max_steps and step >= config.max_steps:
            break
    return {"checkpoint": str(out), "history": history, "steps": step, "dataset": summary,
            "parameters": int(sum(p.numel() for p in net.parameters()))}


def _follow_preprocess_frames(model: str, spec: dict, model_config: dict | None) -> dict | None:
    """A model whose config counts frames (MF-Net-style) reads as many as the preprocessing aligned."""
    fields = {f.name for f in dataclasses.fields(MODELS.get(model).config_type)}
    if "frames" in fields and "frames" in spec["params"]:
        return {"frames": spec["params"]["frames"], **(model_config or {})}
    return model_config


def _dataset_axes(data) -> dict:
    """The bin axes of a tensor dataset (the bundle's preprocessing graph is built on them)."""
    from ..data.kradar import KRadarDataset

    ds = KRadarDataset(data)
    array, path = ds.frames()[0].radar_data()
    axes = ds.axes_for_shape(array.shape, path)
    return {"doppler_mps": axes.doppler_mps.tolist(), "range_m": axes.range_m.tolist(),
            "azimuth_deg": axes.azimuth_deg.tolist(), "elevation_deg": axes.elevation_deg.tolist()}


def _stats(samples: list[Sample], spec: dict, rng) -> dict:
    pts = np.concatenate([s.points for s in samples])
    if len(pts) > 200_000:
        pts = pts[rng.choice(len(pts), 200_000, replace=False)]
    return feature_statistics(pts, tuple(spec["features"]))


def _save(out, net, spec, stats, head, opt, schedule, rng, history, epochs_done, step, config, summary):
    desc = net.describe()
    save_checkpoint(out, {
        "model": {**desc, "roi": PAPER_ROI.to_dict(), "feature_stats": stats},
        "preprocess": spec,
        "class": TARGET_CLASS[spec["kind"]],
        "postprocess": PostProcess().to_dict(),
        "head": head.to_dict(),
        "training": {**summary, "epochs_done": epochs_done, "epochs": config.epochs, "steps": step,
                     "seed": config.seed, "batch_size": config.batch_size, "lr": config.lr, "history": history,
                     "parameters": int(sum(p.numel() for p in net.parameters()))},
        "state_dict": net.state_dict(),
        "optimizer": opt.state_dict(),
        "scheduler": schedule.state_dict(),
        "rng": {"torch": torch.get_rng_state(), "numpy": rng.bit_generator.state},
    })
