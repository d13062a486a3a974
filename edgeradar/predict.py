"""Inference with a checkpoint: the model's own preprocessing, the model, decoding and NMS.

:class:`Predictor` runs the torch forms (the exported graphs' twins) and the runtime's
numpy post-processing; :func:`predict_dataset` walks a dataset and times each frame
(preprocessing + model + post-processing, file reading excluded) for FPS.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
import torch

from edgeradar_runtime import AnchorSpec, Frame, PostProcess, postprocess

from .data import is_kradar_dataset, open_point_sequences
from .data.kradar import KRadarDataset
from .data.predictions import Predictions
from .errors import FormatError
from .preprocess.point_methods import check_frames, point_config, point_module, run_point_module
from .preprocess.tensor_input import TensorInput, frame_input, run_tensor_module, tensor_input
from .preprocess.tensor_methods import method_config, tensor_module
from .train.checkpoint import load_checkpoint, model_from_checkpoint


class Predictor:
    def __init__(self, ckpt: dict | str | Path):
        self.ckpt = load_checkpoint(ckpt) if not isinstance(ckpt, dict) else ckpt
        self.model = model_from_checkpoint(self.ckpt)
        self.spec = self.ckpt["preprocess"]
        self.anchors = AnchorSpec.from_dict(self.ckpt["model"]["anchors"])
        self.post = PostProcess.from_dict(self.ckpt["postprocess"])
        self.cls = self.ckpt["class"]
        if self.spec["kind"] == "tensor":
            self.pre_config = method_config(self.spec["method"], **self.spec["params"])
        else:
            self.pre_config = point_config(self.spec["method"], **self.spec["params"])

        self._modules: dict = {}

    def preprocess_tensor(self, x: np.ndarray | TensorInput, axes) -> np.ndarray:
        """The checkpoint's tensor method (torch graph, built once per input kind and axes)."""
        inp = tensor_input(x, axes, self.spec["method"])
        key = (inp.kind, axes.shape, float(axes.range_m[-1]))
        if key not in self._modules:
            self._modules[key] = tensor_module(axes, self.spec["method"], self.pre_config, input_kind=inp.kind,
                                               with_density=self.spec["with_density"])
        return run_tensor_module(self._modules[key], inp)

    def preprocess_frames(self, frames: list[Frame]) -> np.ndarray:
        """The checkpoint's point method (torch graph, built once)."""
        if "points" not in self._modules:
            self._modules["points"] = point_module(self.spec["method"], self.pre_config)
        frames = check_frames(list(frames)[:self.pre_config.frames], self.spec["method"])
        return run_point_module(self._modules["points"], frames, self.pre_config.frames)

    def raw(self, points: np.ndarray):
        with torch.inference_mode():
            pts = torch.as_tensor(np.ascontiguousarray(points, dtype=np.float32))
            out = self.model(pts, torch.ones(len(pts), dtype=torch.bool))
        return [o.numpy() for o in out]

    def detect(self, points: np.ndarray) -> Predictions:
        cls, box, direction, _ = self.raw(points)
        d = postprocess(cls, box, direction, self.anchors, self.post)
        return Predictions((self.cls,) * len(d["scores"]), d["boxes"], d["velocities"], d["scores"])


def predict_tensor_frame(predictor: Predictor, ds: KRadarDataset, frame) -> tuple[tuple[str, str], Predictions, float]:
    """One K-Radar frame: ((sequence, frame), predictions, seconds of preprocessing + model + NMS)."""
    inp = frame_input(ds, frame)
    t0 = time.perf_counter()
    preds = predictor.detect(predictor.preprocess_tensor(inp, inp.axes))
    return (frame.sequence.name, frame.stem), preds, time.perf_counter() - t0


def predict_point_sequence(predictor: Predictor, seq) -> Iterator[tuple[tuple[str, str], Predictions, float]]:
    """Every frame of one point sequence, in order (the model sees each frame's own history)."""
    n = predictor.pre_config.frames
    history: list[Frame] = []
    poses, times = seq.poses, seq.timestamps
    for i, frame in enumerate(seq.frames):
        history = [Frame(frame.points(), poses[i], float(times[i]))] + history[:n - 1]
        t0 = time.perf_counter()
        preds = predictor.detect(predictor.preprocess_frames(history))
        yield (seq.name, frame.stem), preds, time.perf_counter() - t0


def check_model_data(kind: str, method: str, data_dir: str | Path, what: str = "model") -> None:
    """A tensor model needs a K-Radar-layout dataset, a point model a point dataset (FormatError otherwise)."""
    data_dir = Path(data_dir)
    if kind == "tensor" and not is_kradar_dataset(data_dir):
        raise FormatError(f"{data_dir}: the {what} reads {method} points of K-Radar tensors; "
                          f"this is not a K-Radar-layout dataset")
    if kind != "tensor" and is_kradar_dataset(data_dir):
        raise FormatError(f"{data_dir}: the {what} reads {method} point clouds; this is a K-Radar tensor dataset")


def predict_dataset(predictor: Predictor, data_dir: str | Path,
                    progress: Callable[..., None] | None = None) -> Iterator[tuple[tuple[str, str], Predictions, float]]:
    """Yield ((sequence, frame), predictions, seconds of preprocessing + model + NMS) per frame."""
    kind = predictor.spec["kind"]
    check_model_data(kind, predictor.spec["method"], data_dir)
    if kind == "tensor":
        ds = KRadarDataset(data_dir)
        for frame in ds.frames():
            yield predict_tensor_frame(predictor, ds, frame)
            if progress:
                progress(1)
        return
    for seq in open_point_sequences(data_dir):
        for result in predict_point_sequence(predictor, seq):
            yield result
            if progress:
                progress(1)


def count_frames(data_dir: str | Path) -> int:
    """Frames of a K-Radar-layout or point dataset; one without any is refused (FormatError)."""
    if is_kradar_dataset(data_dir):
        n = len(KRadarDataset(data_dir).frames())
    else:
        n = sum(len(s.stems) for s in open_point_sequences(data_dir))
    if n == 0:
        raise FormatError(f"{data_dir}: the dataset holds no frames (its sequence folders are empty)")
    return n
