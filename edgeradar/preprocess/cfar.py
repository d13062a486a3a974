"""CA-CFAR baseline on the Doppler-mean power (R, A, E).

Cell-averaging CFAR as K-Radar implements it (``kradar.md`` section 2): for each cell
under test, the noise estimate is the mean of the **training cells**: those within
``guard + train`` cells along each axis but outside the guard window (the cell under
test lies inside the guard window)::

    N      = prod(2 (g + t) + 1) - prod(2 g + 1)             training cells
    noise  = (box_sum_{g+t}(P) - box_sum_g(P)) / N
    alpha  = N (Pfa^(-1/N) - 1)                               (exponential noise)
    detect = ROI & (P > alpha * noise)

``guard_cells`` and ``train_cells`` are half-widths along (range, azimuth,
elevation). Box sums are separable box filters with replicate borders
(``scipy.ndimage.uniform_filter(mode='nearest')`` in the reference, 3-D
convolutions in the graph), so CFAR exports like the other methods. The number of
detections depends on the data (the graph ends in NonZero).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.ndimage
import torch

from .._config import Interval, Triple, ValidatedConfig
from ..errors import ConfigError
from .p3dp import DENSITY_CONFIG, p3dp_density
from .graph_ops import take
from .tensor_input import TENSOR_KIND
from .tensor_common import (CellGeometry, RoiFilterDifference, TensorFront, TensorGrid,
                            points_from_indices)


@dataclasses.dataclass(frozen=True)
class CFARConfig(ValidatedConfig):
    """CA-CFAR.

    Parameters
    ----------
    guard_cells : (int, int, int), default=(2, 2, 2)
        Guard half-widths along range, azimuth, elevation (cells).
    train_cells : (int, int, int), default=(4, 4, 4)
        Training half-widths beyond the guard window (cells).
    pfa : float, default=1e-3
        Probability of false alarm; K-Radar's ``FA_RATE`` is 0.001.
    """

    guard_cells: tuple[int, int, int] = (2, 2, 2)
    train_cells: tuple[int, int, int] = (4, 4, 4)
    pfa: float = 1e-3

    _constraints = {
        "guard_cells": Triple(Interval(0, 64, integer=True)),
        "train_cells": Triple(Interval(0, 64, integer=True)),
        "pfa": Interval(0, 1, "neither"),
    }

    def _check(self) -> None:
        if self.training_cell_count < 1:
            raise ConfigError(f"CFARConfig.train_cells: expected at least one training cell, got {self.train_cells}")

    def check_grid(self, grid: TensorGrid) -> None:
        """Nothing to refuse in advance: how many cells CFAR detects depends on the data."""

    @property
    def training_cell_count(self) -> int:
        outer = np.prod([2 * (g + t) + 1 for g, t in zip(self.guard_cells, self.train_cells)])
        inner = np.prod([2 * g + 1 for g in self.guard_cells])
        return int(outer - inner)

    @property
    def alpha(self) -> float:
        n = self.training_cell_count
        return float(n * (self.pfa ** (-1.0 / n) - 1.0))


def _box_sum(x: np.ndarray, half: tuple[int, int, int]) -> np.ndarray:
    size = [2 * h + 1 for h in half]
    return scipy.ndimage.uniform_filter(x, size=size, mode="nearest") * float(np.prod(size))


def cfar_threshold(power: np.ndarray, config: CFARConfig) -> np.ndarray:
    """Reference threshold ``alpha * noise`` for every cell."""
    p = power.astype(np.float64)
    outer = tuple(g + t for g, t in zip(config.guard_cells, config.train_cells))
    noise = (_box_sum(p, outer) - _box_sum(p, config.guard_cells)) / config.training_cell_count
    return config.alpha * noise


def cfar_reference(cube: np.ndarray, grid: TensorGrid, config: CFARConfig, with_density: bool = False) -> np.ndarray:
    """Reference: ROI cells whose power exceeds the CA-CFAR threshold; ``with_density``: P3DP's density column."""
    power = cube[0].astype(np.float64)
    detect = grid.roi_mask & (power > cfar_threshold(power, config))
    density = p3dp_density(cube, grid) if with_density else None
    return points_from_indices(grid, cube, np.flatnonzero(detect), density)


def _box_kernel(half: int) -> np.ndarray:
    return np.ones(2 * half + 1)


class CFARModule(torch.nn.Module):
    """Torch graph of :func:`cfar_reference`; returns (points, invalid).

    The box sums are computed at the ROI cells only (:class:`~.tensor_common.RoiFilterDifference`:
    outer box minus guard box, the training cells' sum), the only cells that can be detected.
    """

    def __init__(self, grid: TensorGrid, config: CFARConfig, input_kind: str = TENSOR_KIND, with_density: bool = False):
        super().__init__()
        self.front = TensorFront(grid.axes, input_kind)
        self.geometry = CellGeometry(grid)
        outer = [g + t for g, t in zip(config.guard_cells, config.train_cells)]
        self.boxes = RoiFilterDifference([tuple(_box_kernel(h) for h in outer),
                                          tuple(_box_kernel(h) for h in config.guard_cells)], grid)
        self.scale = config.alpha / config.training_cell_count
        self.density = DENSITY_CONFIG.density_module(grid) if with_density else None
        self.register_buffer("roi_index", torch.as_tensor(grid.roi_index))

    def forward(self, x: torch.Tensor):
        power = self.front.power(x)
        threshold = take(self.boxes(power), self.boxes.roi_pos) * self.scale
        pos = torch.nonzero(take(power.reshape(-1), self.roi_index) > threshold).reshape(-1)  # ROI positions
        flat = take(self.roi_index, pos)
        cols = self.front.columns(x, power, flat, self.geometry)
        if self.density is not None:
            cols.append(self.density.at(power, pos).unsqueeze(1))
        return torch.cat(cols, dim=1), self.front.invalid(x, power)
