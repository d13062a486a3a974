"""``edgeradar eval --workers N / --ray``: the model's frames spread over workers, scored in the driver.

A unit of work is a K-Radar frame (tensor models and bundles) or a whole point sequence (a
point model, or a bundle's pipeline, needs the sequence's frames in order for its history).
Each worker loads the checkpoint or bundle once and returns the unit's predictions (boxes, a
few KB), never a tensor; the driver scores them in the dataset's order, so the scores do not
depend on the scheduling. FPS is each frame's preprocessing + model + NMS time as measured in
its worker; with several workers they share the cores, so ``--workers 1`` gives the FPS of
one process alone.
"""

from __future__ import annotations

import dataclasses
import secrets
from pathlib import Path
from typing import Callable, Iterator

from ..data import open_point_sequences
from ..data.kradar import KRadarDataset
from ..scale import ScaleOptions, map_ordered, raise_failures
from ..scale.rate import Throughput
from ..scale.worker_cache import per_run

def _load(model: str, data: str, kind: str):
    """The checkpoint's predictor or the bundle's pipeline, and the dataset: once per worker and run."""
    if Path(model).is_dir():
        from edgeradar_runtime import Pipeline

        runner = Pipeline(model)
    else:
        from ..predict import Predictor

        runner = Predictor(model)
    return runner, KRadarDataset(data) if kind == "tensor" else open_point_sequences(data)


@dataclasses.dataclass(frozen=True)
class EvalUnitJob:
    """Predictions of one unit (a frame index of a K-Radar dataset, or a sequence index of a point dataset)."""

    model: str
    data: str
    kind: str
    run_id: str

    def __call__(self, index: int) -> list:
        from .bundle_eval import bundle_point_sequence, bundle_tensor_frame
        from ..predict import predict_point_sequence, predict_tensor_frame

        runner, source = per_run(self.run_id, lambda: _load(self.model, self.data, self.kind))
        bundle = Path(self.model).is_dir()
        if self.kind == "tensor":
            one = bundle_tensor_frame if bundle else predict_tensor_frame
            return [one(runner, source, source.frames()[index])]
        return list((bundle_point_sequence if bundle else predict_point_sequence)(runner, source[index]))


def predict_scaled(model: str | Path, data: str | Path, kind: str, scale: ScaleOptions,
                   progress: Callable[..., None] | None = None, info: dict | None = None) -> Iterator:
    """``(key, predictions, seconds)`` per frame in the dataset's order, the units run on ``scale``'s engine.

    Units that fail are named together at the end (:class:`~edgeradar.scale.ItemsFailedError`).
    """
    if kind == "tensor":
        frames = KRadarDataset(data).frames()
        names, sizes = [str(f.sequence.name + "/" + f.stem) for f in frames], [1] * len(frames)
    else:
        sequences = open_point_sequences(data)
        names, sizes = [s.name for s in sequences], [len(s.stems) for s in sequences]
    rate = Throughput(sum(sizes))

    def advance(index: int, _value) -> None:
        if progress is not None:
            progress(sizes[index], **rate.advance(sizes[index]))

    job = EvalUnitJob(str(Path(model).resolve()), str(Path(data).resolve()), kind, secrets.token_hex(8))
    results = map_ordered(job, range(len(names)), name=lambda i: names[i], on_result=advance, info=info,
                          **scale.map_kwargs())
    for unit in raise_failures(results, "frames" if kind == "tensor" else "sequences"):
        yield from unit


