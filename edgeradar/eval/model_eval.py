"""``edgeradar eval model.pt DIR``: the model's preprocessing and the model on every frame, scored."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..predict import Predictor, check_model_data, predict_dataset
from ..scale import ScaleOptions
from ..scale.mapping import engine_fields
from .scaled import predict_scaled
from .scoring import check_predictions_output, score_stream


def evaluate_checkpoint(checkpoint: str | Path, data: str | Path, save_predictions: str | Path | None = None,
                        progress: Callable[..., None] | None = None, calib_default: bool = False,
                        force: bool = False, scale: ScaleOptions | None = None) -> dict:
    """Score ``checkpoint`` on ``data``; ``calib_default``: see :func:`~edgeradar.data.ground_truth.load_ground_truth`.

    ``save_predictions``: also write the predictions there (refused before anything runs when it
    exists, unless ``force``, or when it is the checkpoint or the dataset). ``scale``: where the
    frames run (default this process; :mod:`.scaled`); the result then says ``engine`` and ``workers``.
    """
    check_predictions_output(save_predictions, force, checkpoint, data)
    predictor = Predictor(checkpoint)
    kind = predictor.spec["kind"]
    info: dict = {}
    if scale is None or scale.engine == "inline":
        stream = predict_dataset(predictor, data, progress)
    else:
        check_model_data(kind, predictor.spec["method"], data)
        stream = predict_scaled(checkpoint, data, kind, scale, progress, info)
    result = score_stream(stream, data, save_predictions, force, calib_default)
    result.update(engine_fields(info))
    result["model"] = predictor.ckpt["model"]["name"]
    result["preprocess"] = predictor.spec["method"]
    return result
