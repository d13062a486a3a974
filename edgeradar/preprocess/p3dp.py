"""P3DP: Percentile-based 3D Shape Preservation (paper section III-A).

Five stages on the Doppler-reduced cube (:mod:`.tensor_common` for the shared parts)::

    1. ROI                  0 < x < 73, -16 < y < 16, -2 < z < 6 on the cell centres     (eq. 1)
    2. range normalisation  P_norm = r^2 P                                               (eq. 2)
    3. candidates           the top K % of ROI cells by P_norm, k = floor(n_roi K / 100)
    4. power density        D = G(sigma1) * X - G(sigma2) * X over the whole grid,
                            X = 10 log10(max(P_norm, 1e-12)) (db) or P_norm (linear);
                            density = -|D|
    5. density filtering    keep floor(k * keep / 100) candidates with the lowest density

Interpretations where the paper is vague (each a parameter):

- The paper's "density" is how similar the power around a cell is; a DoG measures
  the opposite (local contrast), so density is ``-|DoG|``: homogeneous regions such as
  sidelobe ridges and road clutter score high and are dropped; object surfaces and
  boundaries, where power changes sharply, score low and are kept.
- sigma in cells of the (R, A, E) grid (1 and 2), not metres: the paper gives no unit;
  cells are anisotropic (1 deg is 0.87 m across at 50 m, against 0.46 m along range).
- The DoG runs on the range-normalised power; the domain (dB or linear) was chosen by
  measurement (``docs/preprocessing.md``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from .._config import Interval, Options, ValidatedConfig, positive
from ..errors import ConfigError, InputError
from .graph_ops import take
from .tensor_input import TENSOR_KIND
from .tensor_common import (DENSITY_DOMAINS, CellGeometry, DogDensity, TensorFront, TensorGrid, dog_density,
                             points_from_indices, range_normalize, top_k)


@dataclasses.dataclass(frozen=True)
class P3DPConfig(ValidatedConfig):
    """P3DP parameters (paper defaults).

    Parameters
    ----------
    k_percent : float, default=10
        Candidates: share of ROI cells with the highest range-normalised power (stage 3).
    keep : float, default=50
        Share of candidates kept, lowest density first (stage 5), percent.
    sigma1_cells, sigma2_cells : float, default=1, 2
        Standard deviations of the DoG's Gaussians in grid cells (stage 4).
    domain : {db, linear}, default=db
        Whether the DoG sees P_norm in dB or linear (chosen by measurement).
    """

    k_percent: float = 10.0
    keep: float = 50.0
    sigma1_cells: float = 1.0
    sigma2_cells: float = 2.0
    domain: str = "db"

    _constraints = {
        "k_percent": Interval(0, 100, "right"),
        "keep": Interval(0, 100, "right"),
        "sigma1_cells": positive(),
        "sigma2_cells": positive(),
        "domain": Options(DENSITY_DOMAINS),
    }

    def _check(self) -> None:
        if self.sigma1_cells >= self.sigma2_cells:
            raise ConfigError(f"P3DPConfig.sigma1_cells: expected < sigma2_cells ({self.sigma2_cells}), "
                              f"got {self.sigma1_cells}")

    def candidate_count(self, grid: TensorGrid) -> int:
        return grid.count_of(self.k_percent)

    def keep_count(self, grid: TensorGrid) -> int:
        return int(np.floor(self.candidate_count(grid) * self.keep / 100 + 1e-9))

    def check_grid(self, grid: TensorGrid) -> None:
        """Refuse parameters that keep no point of ``grid``'s ROI."""
        keep = self.keep_count(grid)
        if keep < 1:
            raise InputError(f"p3dp: k_percent {self.k_percent} and keep {self.keep} of {grid.roi_count} ROI cells "
                             f"keep {keep} points; raise --k-percent or --keep")

    def density_module(self, grid: TensorGrid) -> DogDensity:
        """The torch form of stage 4 with these sigmas and domain, at the ROI cells of ``grid``."""
        return DogDensity(self.sigma1_cells, self.sigma2_cells, self.domain, grid)


DENSITY_CONFIG = P3DPConfig()  # the density column other methods append is P3DP's, with its defaults


def p3dp_density(cube: np.ndarray, grid: TensorGrid, config: P3DPConfig = DENSITY_CONFIG) -> np.ndarray:
    """Stage 4 for every cell: ``-|DoG(X)|`` of the range-normalised power."""
    return dog_density(range_normalize(cube[0].astype(np.float64), grid.range_m),
                       config.sigma1_cells, config.sigma2_cells, config.domain)


def p3dp_reference(cube: np.ndarray, grid: TensorGrid, config: P3DPConfig, with_density: bool = False) -> np.ndarray:
    """Reference P3DP on a validated cube: the kept points, sorted by cell index."""
    p_norm = range_normalize(cube[0].astype(np.float64), grid.range_m)             # stage 2
    k = config.candidate_count(grid)
    candidates = grid.roi_index[top_k(p_norm.reshape(-1)[grid.roi_index], k)]     # stages 1 + 3
    density = dog_density(p_norm, config.sigma1_cells, config.sigma2_cells, config.domain)  # stage 4
    keep = config.keep_count(grid)
    kept = candidates[top_k(-density.reshape(-1)[candidates], keep)]               # stage 5: lowest density
    return points_from_indices(grid, cube, kept, density if with_density else None)


class P3DPModule(torch.nn.Module):
    """Torch graph of :func:`p3dp_reference`; returns (points, invalid).

    Every ranking works on positions in the ROI list (``grid.roi_index``, ascending): the
    density is computed at the ROI cells only (:class:`~.tensor_common.DogDensity`), then
    gathered at the candidates; the same result at every ROI cell, fewer cells.
    """

    def __init__(self, grid: TensorGrid, config: P3DPConfig, input_kind: str = TENSOR_KIND, with_density: bool = False):
        super().__init__()
        self.front = TensorFront(grid.axes, input_kind)
        self.geometry = CellGeometry(grid)
        self.density = config.density_module(grid)
        self.k = config.candidate_count(grid)
        self.keep = config.keep_count(grid)
        self.with_density = with_density
        self.register_buffer("roi_index", torch.as_tensor(grid.roi_index))

    def forward(self, x: torch.Tensor):
        power = self.front.power(x)
        p_norm = self.density.normalise(power)                                          # eq. (2)
        _, cand = torch.topk(take(p_norm.reshape(-1), self.roi_index), self.k, sorted=False)   # ROI positions
        abs_dog = self.density.abs_at(p_norm, cand)                                     # -density
        _, kept = torch.topk(abs_dog, self.keep, sorted=False)                          # lowest density
        pos, order = torch.sort(take(cand, kept))
        flat = take(self.roi_index, pos)
        cols = self.front.columns(x, power, flat, self.geometry)
        if self.with_density:
            cols.append((-take(take(abs_dog, kept), order) * self.density.unit_scale).unsqueeze(1))
        return torch.cat(cols, dim=1), self.front.invalid(x, power)
