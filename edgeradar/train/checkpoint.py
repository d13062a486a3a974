"""Checkpoints: data, never code.

A checkpoint is a dict of tensors and plain types that loads with
``torch.load(path, weights_only=True)``. It carries everything needed to rebuild,
evaluate and export the model without extra arguments::

    format, format_version, edgeradar_version, torch_version
    model        name, config, features, grid, roi, feature_stats, bev_shape, anchors
    preprocess   kind (tensor | points), method, params, with_density
    class        the detected class (Sedan / Car)
    postprocess  score threshold, NMS IoU, box limits
    head         anchor assignment and loss weights
    training     dataset summary, seed, epochs, steps, losses, seconds per epoch
    state_dict   weights;  optimizer, rng  (to resume)

Written to a temporary name and renamed. Loading checks the format and version and that
the model is known, with one-line errors.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import torch
from edgeradar_runtime import BundleError
from edgeradar_runtime.bundle_format import check_postprocess

from .. import __version__
from .._io import atomic_path
from ..errors import CheckpointError
from ..geometry import Roi
from ..models import GridConfig, build_model
from ..models.registry import MODELS

FORMAT = "edgeradar-checkpoint"
FORMAT_VERSION = 1
REQUIRED = ("model", "preprocess", "class", "postprocess", "head", "training", "state_dict")
# The type of every entry the loaders read, checked at load so that a wrong one is one line, not a traceback.
ENTRY_TYPES = {
    "model": dict, "model.name": str, "model.config": dict, "model.features": list, "model.grid": dict,
    "model.roi": dict, "model.feature_stats": dict, "model.bev_shape": list, "model.anchors": dict,
    "preprocess": dict, "preprocess.kind": str, "preprocess.method": str, "preprocess.params": dict,
    "preprocess.with_density": bool, "preprocess.features": list,
    "class": str, "postprocess": dict, "head": dict, "training": dict, "state_dict": dict,
}
PREPROCESS_KINDS = ("tensor", "points")


def plain(obj):
    """Tensors as they are; everything else as plain Python types (what weights_only accepts)."""
    if isinstance(obj, torch.Tensor):
        return obj
    if isinstance(obj, dict):
        return {(k if isinstance(k, (str, int)) else str(k)): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return str(obj)


def save_checkpoint(path: str | Path, ckpt: dict) -> None:
    ckpt = plain({"format": FORMAT, "format_version": FORMAT_VERSION, "edgeradar_version": __version__,
                  "torch_version": str(torch.__version__), **ckpt})
    with atomic_path(path) as tmp:
        torch.save(ckpt, tmp)


def _load_failure(exc: Exception) -> str:
    """Why torch could not read a file: its own message, or words for the unpickler's bare KeyError/EOFError
    (a text file gives ``KeyError: '105'``, the byte it could not decode)."""
    text = str(exc).strip()
    if isinstance(exc, (RuntimeError, pickle.UnpicklingError)) and text:
        return text.splitlines()[0].split(". ")[0][:160]  # its first sentence; the rest is advice
    return f"not a torch file ({type(exc).__name__} while unpickling)"


def load_checkpoint(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise CheckpointError(f"{path}: not a readable checkpoint (corrupt, or holds code?): "
                              f"{_load_failure(exc)}") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not an edgeradar checkpoint (no '{FORMAT}' format tag)")
    version = ckpt.get("format_version")
    if version != FORMAT_VERSION:
        raise CheckpointError(f"{path}: checkpoint format version {version}; this edgeradar "
                              f"({__version__}) reads version {FORMAT_VERSION}")
    missing = [k for k in REQUIRED if k not in ckpt]
    if missing:
        raise CheckpointError(f"{path}: checkpoint lacks {', '.join(missing)}")
    _check_entry_types(ckpt, path)
    _model_class(ckpt["model"], path)
    return ckpt


def _model_class(model_entry: dict, where) -> type:
    """The registered class of a checkpoint's model entry; an unknown name is a CheckpointError."""
    name = model_entry.get("name")
    if name not in MODELS:
        raise CheckpointError(f"{where}: unknown model {name!r}; known: {', '.join(MODELS.names())}")
    return MODELS.get(name)


def _check_entry_types(ckpt: dict, path: Path) -> None:
    for key, expected in ENTRY_TYPES.items():
        head, _, sub = key.partition(".")
        value = ckpt[head].get(sub) if sub else ckpt[head]
        if sub and sub not in ckpt[head]:
            raise CheckpointError(f"{path}: checkpoint lacks '{key}'")
        if not isinstance(value, expected):
            raise CheckpointError(f"{path}: checkpoint entry '{key}' is a {type(value).__name__}; "
                                  f"expected a {expected.__name__}")
    if ckpt["preprocess"]["kind"] not in PREPROCESS_KINDS:
        raise CheckpointError(f"{path}: checkpoint entry 'preprocess.kind' is {ckpt['preprocess']['kind']!r}; "
                              f"expected one of {', '.join(PREPROCESS_KINDS)}")
    try:  # the bundle's rules, since export copies these values into its manifest
        check_postprocess(ckpt["postprocess"], f"{path}: checkpoint entry")
    except BundleError as exc:
        raise CheckpointError(str(exc)) from None
    bad = next((k for k, v in ckpt["state_dict"].items() if not isinstance(v, torch.Tensor)), None)
    if bad is not None:
        raise CheckpointError(f"{path}: checkpoint entry 'state_dict.{bad}' is a "
                              f"{type(ckpt['state_dict'][bad]).__name__}; expected a tensor")


def check_model_revision(model_entry: dict, where: str) -> None:
    """Refuse weights of another revision of the architecture (they would load, or half load, and mean nothing)."""
    cls = _model_class(model_entry, where)
    saved = model_entry.get("revision", 1)  # checkpoints from before revisions were recorded hold the first
    if saved != cls.revision:
        raise CheckpointError(f"{where}: model {model_entry['name']!r} is revision {saved}; this edgeradar builds "
                              f"revision {cls.revision} ({cls.revision_note}): retrain it")


def model_from_checkpoint(ckpt: dict, where: str = "checkpoint"):
    """The detector of ``ckpt`` with its weights, in eval mode."""
    m = ckpt["model"]
    check_model_revision(m, where)
    try:
        model = build_model(m["name"], m["config"], m["features"], m["feature_stats"],
                            GridConfig.from_dict(m["grid"]), Roi.from_dict(m["roi"]))
        model.load_state_dict(ckpt["state_dict"])
    except Exception as exc:
        raise CheckpointError(f"{where}: weights do not fit the model {m.get('name')!r}: "
                              f"{str(exc).splitlines()[0][:200]}") from None
    return model.eval()
