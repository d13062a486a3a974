"""Prediction files: what a detector outputs per frame, so any detector can be scored.

``PRED/<sequence>/<frame>.txt``, one box a line::

    class x y z l w h yaw vx vy score

in the frame's sensor coordinates (z the box centre; metres, radians, m/s), as edgeradar's
label files plus a score. ``<frame>`` is the frame's stem in its dataset (K-Radar: the
label file stem ``XXXXX_YYYYY``; point datasets: ``NNNNNN``). A frame without a file has no
predictions.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .._io import write_text
from ..errors import FormatError


@dataclasses.dataclass(frozen=True)
class Predictions:
    classes: tuple[str, ...]
    boxes: np.ndarray        # (N, 7)
    velocities: np.ndarray   # (N, 2)
    scores: np.ndarray       # (N,)

    @staticmethod
    def empty() -> "Predictions":
        return Predictions((), np.zeros((0, 7)), np.zeros((0, 2)), np.zeros(0))

    def select(self, classes: tuple[str, ...]) -> "Predictions":
        keep = np.array([c in classes for c in self.classes], dtype=bool)
        return Predictions(tuple(c for c, k in zip(self.classes, keep) if k), self.boxes[keep],
                           self.velocities[keep], self.scores[keep])

    def mask(self, keep: np.ndarray) -> "Predictions":
        return Predictions(tuple(c for c, k in zip(self.classes, keep) if k), self.boxes[keep],
                           self.velocities[keep], self.scores[keep])


def write_predictions(path: str | Path, preds: Predictions) -> None:
    lines = [" ".join([c] + [f"{v:.6f}" for v in list(b) + list(v2)] + [f"{s:.6f}"])
             for c, b, v2, s in zip(preds.classes, preds.boxes, preds.velocities, preds.scores)]
    write_text(path, "\n".join(lines) + ("\n" if lines else ""))


def read_predictions(path: str | Path) -> Predictions:
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: prediction file not found")
    classes, rows = [], []
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if len(parts) != 11:
            raise FormatError(f"{path}:{lineno}: expected 'class x y z l w h yaw vx vy score' (11 fields), got {len(parts)}")
        try:
            vals = [float(v) for v in parts[1:]]
        except ValueError:
            raise FormatError(f"{path}:{lineno}: non-numeric value") from None
        if not np.all(np.isfinite(vals)) or min(vals[3:6]) <= 0:
            raise FormatError(f"{path}:{lineno}: values must be finite with positive l, w, h")
        classes.append(parts[0])
        rows.append(vals)
    arr = np.asarray(rows, dtype=np.float64).reshape(-1, 10)
    return Predictions(tuple(classes), arr[:, :7], arr[:, 7:9], arr[:, 9])
