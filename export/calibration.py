"""Calibration frames for ``edgeradar export --precision int8``: detector inputs of training frames.

The folder is ``--calibration DIR`` or, by default, the training dataset the checkpoint
records (``training.dataset``, the resolved path ``edgeradar train`` read); a folder that
is not there is an error naming it, never a fallback to simulated frames. The frames are
preprocessed exactly as training preprocessed them (the checkpoint's method and
parameters, through the same cache, :func:`edgeradar.train.data.load_samples`), so the
quantizer sees the point features the detector was trained on. ``--calibration-frames N``
frames are taken evenly spread over the dataset's frames in its order (first and last
included); a dataset with fewer frames gives all of them, and the manifest records how many
were asked for and how many were used.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from edgeradar.errors import ConfigError
from edgeradar.train.data import load_samples

from .onnx_export import ExportError

DEFAULT_CALIBRATION_FRAMES = 32


def calibration_folder(ckpt: dict, calibration: str | Path | None) -> Path:
    """The folder to calibrate on: ``calibration`` or the checkpoint's training dataset; ExportError if missing."""
    if calibration is not None:
        folder, what = Path(calibration), "--calibration folder"
    else:
        recorded = ckpt.get("training", {}).get("dataset")
        if not isinstance(recorded, str):
            raise ExportError("export: the checkpoint records no training dataset; pass --calibration DIR "
                              "(frames of the training set)")
        folder, what = Path(recorded), "calibration folder (the checkpoint's training dataset)"
    if not folder.is_dir():
        raise ExportError(f"export: {what} {folder} not found; pass --calibration DIR (frames of the training set)")
    return folder


def calibration_frames(ckpt: dict, calibration: str | Path | None, frames: int = DEFAULT_CALIBRATION_FRAMES,
                       cache_dir=None, calib_default: bool = False) -> tuple[list[np.ndarray], dict]:
    """Detector inputs ``(N, C)`` float32 of up to ``frames`` training frames, and the manifest's record of them."""
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
        raise ConfigError(f"export: --calibration-frames {frames!r}; expected an integer >= 1")
    folder = calibration_folder(ckpt, calibration)
    samples = load_samples(folder, ckpt["preprocess"], cache_dir, calib_default=calib_default)
    if not samples:
        raise ExportError(f"export: calibration folder {folder} holds no labelled frames")
    picked = np.unique(np.linspace(0, len(samples) - 1, min(frames, len(samples))).round().astype(int))
    chosen = [samples[i] for i in picked]
    record = {"dataset": str(folder.resolve()), "frames_requested": frames, "frames": len(chosen),
              "dataset_frames": len(samples), "selection": "evenly spread over the dataset's frames, in order",
              "preprocess": ckpt["preprocess"]["method"],
              "first": "/".join(chosen[0].key), "last": "/".join(chosen[-1].key)}
    return [np.ascontiguousarray(s.points, dtype=np.float32) for s in chosen], record
