"""Percentile baseline: the top ``percent`` % of ROI cells by Doppler-mean power.

K-Radar's sparse-cube generation keeps cells above a global quantile of the
Doppler-reduced power (``kradar.md`` section 1.3), with no range normalisation.
Here the ranking is among ROI cells only (the paper compares inside its ROI):

    k = floor(n_roi * percent / 100);  keep the k ROI cells with the highest power
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from .._config import Interval, ValidatedConfig
from ..errors import InputError
from .p3dp import DENSITY_CONFIG, p3dp_density
from .graph_ops import take
from .tensor_input import TENSOR_KIND
from .tensor_common import CellGeometry, TensorFront, TensorGrid, points_from_indices, top_k


@dataclasses.dataclass(frozen=True)
class PercentileConfig(ValidatedConfig):
    """Percentile extraction.

    Parameters
    ----------
    percent : float, default=5
        Share of ROI cells kept, in (0, 100] (the paper's baseline: top 5 %).
    """

    percent: float = 5.0

    _constraints = {"percent": Interval(0, 100, "right")}

    def check_grid(self, grid: TensorGrid) -> None:
        """Refuse a percentage that keeps no point of ``grid``'s ROI."""
        if grid.count_of(self.percent) < 1:
            raise InputError(f"percentile: {self.percent} % of {grid.roi_count} ROI cells is 0 points; raise --percent")


def percentile_reference(cube: np.ndarray, grid: TensorGrid, config: PercentileConfig,
                         with_density: bool = False) -> np.ndarray:
    """Reference: the top-k ROI cells by power; ``with_density`` adds P3DP's density column."""
    k = grid.count_of(config.percent)
    power_roi = cube[0].reshape(-1)[grid.roi_index].astype(np.float64)
    chosen = grid.roi_index[top_k(power_roi, k)]
    return points_from_indices(grid, cube, chosen, p3dp_density(cube, grid) if with_density else None)


class PercentileModule(torch.nn.Module):
    """Torch graph of :func:`percentile_reference`; returns (points, invalid)."""

    def __init__(self, grid: TensorGrid, config: PercentileConfig, input_kind: str = TENSOR_KIND,
                 with_density: bool = False):
        super().__init__()
        self.front = TensorFront(grid.axes, input_kind)
        self.geometry = CellGeometry(grid)
        self.k = grid.count_of(config.percent)
        self.register_buffer("roi_index", torch.as_tensor(grid.roi_index))
        self.density = DENSITY_CONFIG.density_module(grid) if with_density else None

    def forward(self, x: torch.Tensor):
        power = self.front.power(x)
        _, pick = torch.topk(take(power.reshape(-1), self.roi_index), self.k, sorted=False)   # ROI positions
        pos = torch.sort(pick).values
        flat = take(self.roi_index, pos)
        cols = self.front.columns(x, power, flat, self.geometry)
        if self.density is not None:
            cols.append(self.density.at(power, pos).unsqueeze(1))
        return torch.cat(cols, dim=1), self.front.invalid(x, power)
