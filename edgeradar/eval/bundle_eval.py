"""``edgeradar eval BUNDLE DIR``: the artefact that goes on the vehicle, scored.

The bundle runs through :class:`edgeradar_runtime.Pipeline` (its preprocessing graph, its
detector graph, the runtime's decoding and NMS); the result has the same keys as
:func:`~.model_eval.evaluate_checkpoint`. Tensor bundles read each frame's 4D tensor
(``radar_tesseract/*.mat``; a dataset written with ``--cubes-only`` has none); point
bundles get each sequence's frames pushed in order, the pipeline keeping its own history.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Iterator

from ..data import open_point_sequences
from ..data.kradar import KRadarDataset
from ..data.predictions import Predictions
from ..errors import FormatError
from ..predict import check_model_data
from .scoring import check_predictions_output, score_stream


def _predictions(det) -> Predictions:
    return Predictions((det.class_name,) * len(det), det.boxes, det.velocities, det.scores)


def bundle_tensor_frame(pipe, ds: KRadarDataset, frame) -> tuple[tuple[str, str], Predictions, float]:
    """One K-Radar frame through a tensor bundle (its 4D tensor)."""
    if not frame.tesseract_path.is_file():
        raise FormatError(f"{frame.tesseract_path}: missing; a tensor bundle reads the 4D tensor "
                          f"(the dataset was written with --cubes-only?)")
    drae = frame.tensor()
    t0 = time.perf_counter()
    det = pipe.detect_tensor(drae)
    return (frame.sequence.name, frame.stem), _predictions(det), time.perf_counter() - t0


def bundle_point_sequence(pipe, seq) -> Iterator[tuple[tuple[str, str], Predictions, float]]:
    """Every frame of one point sequence pushed in order; the pipeline keeps its own history."""
    pipe.reset()
    for i, frame in enumerate(seq.frames):
        t0 = time.perf_counter()
        det = pipe.push(frame.points(), seq.poses[i], float(seq.timestamps[i]))
        yield (seq.name, frame.stem), _predictions(det), time.perf_counter() - t0


def predict_bundle(pipe, data_dir: str | Path,
                   progress: Callable[..., None] | None = None) -> Iterator[tuple[tuple[str, str], Predictions, float]]:
    """Yield ((sequence, frame), predictions, seconds of preprocessing + detector + post-processing) per frame."""
    check_model_data(pipe.kind, pipe.manifest["preprocess"]["method"], data_dir, "bundle")
    if pipe.kind == "tensor":
        ds = KRadarDataset(data_dir)
        for frame in ds.frames():
            yield bundle_tensor_frame(pipe, ds, frame)
            if progress:
                progress(1)
        return
    for seq in open_point_sequences(data_dir):
        for result in bundle_point_sequence(pipe, seq):
            yield result
            if progress:
                progress(1)


def evaluate_bundle(bundle: str | Path, data: str | Path, save_predictions: str | Path | None = None,
                    progress: Callable[..., None] | None = None, calib_default: bool = False,
                    force: bool = False, scale=None) -> dict:
    """Score a bundle through ``edgeradar_runtime.Pipeline``; same JSON as :func:`evaluate_checkpoint`."""
    from edgeradar_runtime import Pipeline

    from ..scale.mapping import engine_fields
    from .scaled import predict_scaled

    check_predictions_output(save_predictions, force, bundle, data)
    pipe = Pipeline(bundle)
    info: dict = {}
    if scale is None or scale.engine == "inline":
        stream = predict_bundle(pipe, data, progress)
    else:
        check_model_data(pipe.kind, pipe.manifest["preprocess"]["method"], data, "bundle")
        stream = predict_scaled(bundle, data, pipe.kind, scale, progress, info)
    result = score_stream(stream, data, save_predictions, force, calib_default)
    result.update(engine_fields(info))
    result["model"] = pipe.manifest["model"]["name"]
    result["preprocess"] = pipe.manifest["preprocess"]["method"]
    return result
