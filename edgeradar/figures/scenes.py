"""The simulated data the figures show when no other is given: one full-size tensor frame, one point sequence.

Both come from the simulator's own dataset writers (into a temporary folder, read back with the
dataset readers), so a figure shows exactly what ``edgeradar simulate`` writes for that seed:
sequence 1 of ``edgeradar simulate tensor --seed SEED`` (frame 1, K-Radar's full-size axes) and the
last of the first ``frames`` frames of sequence 0001 of ``edgeradar simulate points --seed SEED``.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import numpy as np

from edgeradar_runtime import Frame

from ..data import KRadarDataset, point_sequences
from ..data.axes import RadarAxes
from ..preprocess.align import ALIGNED_FRAMES
from ..preprocess.tensor_input import TensorInput, frame_input
from ..sim import simulate_points_dataset, simulate_tensor_dataset


@dataclasses.dataclass(frozen=True, eq=False)
class TensorScene:
    """One tensor frame: its checked input (``.cube`` is the (2, R, A, E) cube), bin axes, boxes (N, 7)."""

    input: TensorInput
    axes: RadarAxes
    boxes: np.ndarray
    weather: str


@dataclasses.dataclass(frozen=True, eq=False)
class PointScene:
    """A frame window, current first then older frames newest first, and the current frame's boxes (N, 7)."""

    frames: list[Frame]
    boxes: np.ndarray
    weather: str


def simulated_tensor_scene(seed: int = 0) -> TensorScene:
    """Frame 1 of sequence 1 of a simulated full-size K-Radar-layout dataset (cubes only: 16 MB)."""
    with tempfile.TemporaryDirectory(prefix="edgeradar-figures-") as tmp:
        root = Path(tmp) / "kradar_sim"
        simulate_tensor_dataset(root, sequences=1, frames=1, seed=seed, write_tensors=False)
        dataset = KRadarDataset(root)
        frame = dataset.frames()[0]
        inp = frame_input(dataset, frame)
        inp.checked_cube()  # NaN/Inf or negative power is refused here, not drawn
        return TensorScene(inp, inp.axes, frame.label.boxes(), frame.sequence.weather)


def simulated_point_scene(seed: int = 0, frames: int = ALIGNED_FRAMES) -> PointScene:
    """The ``frames``-th frame of a simulated point sequence with the ``frames - 1`` before it."""
    with tempfile.TemporaryDirectory(prefix="edgeradar-figures-") as tmp:
        root = Path(tmp) / "points_sim"
        simulate_points_dataset(root, sequences=1, frames=frames, seed=seed)
        seq = point_sequences(root)[0]
        window = [Frame(f.points(), f.pose, f.timestamp) for f in reversed(seq.frames)]
        return PointScene(window, seq.frames[-1].labels().boxes, seq.weather)
