"""The BEV grid every detector shares: the paper's ROI cut into square pillars.

``pillar_size_m`` 0.4 m (RTNH's voxel size) over x 0-73 m, y -16-16 m gives 184 x 80
cells after rounding the x extent up to a multiple of 8 (three stride-2 stages);
the head runs at stride 2 (0.8 m cells, 92 x 40) with two anchors per cell.
"""

from __future__ import annotations

import dataclasses
import math

from .._config import Interval, ValidatedConfig, positive
from ..geometry import PAPER_ROI, Roi


@dataclasses.dataclass(frozen=True)
class GridConfig(ValidatedConfig):
    """Pillar grid and its capacities.

    Parameters
    ----------
    pillar_size_m : float, default=0.4
        BEV cell size (m).
    max_pillars : int, default=6000
        Non-empty pillars the graph holds; pillars past it are dropped and counted.
    max_points_per_pillar : int, default=32
        Points per pillar kept (in input order); further points are dropped and counted.
    """

    pillar_size_m: float = 0.4
    max_pillars: int = 6000
    max_points_per_pillar: int = 32

    _constraints = {
        "pillar_size_m": positive(),
        "max_pillars": Interval(1, 100000, integer=True),
        "max_points_per_pillar": Interval(1, 1024, integer=True),
    }

    def shape(self, roi: Roi = PAPER_ROI, multiple: int = 8) -> tuple[int, int]:
        """(ny, nx) cells, each a multiple of ``multiple``."""
        nx = math.ceil((roi.x_max_m - roi.x_min_m) / self.pillar_size_m / multiple) * multiple
        ny = math.ceil((roi.y_max_m - roi.y_min_m) / self.pillar_size_m / multiple) * multiple
        return ny, nx

    def ranges(self, roi: Roi = PAPER_ROI) -> tuple[tuple[float, float], tuple[float, float]]:
        """x and y extents of the grid (it starts at the ROI's minimum corner)."""
        ny, nx = self.shape(roi)
        return ((roi.x_min_m, roi.x_min_m + nx * self.pillar_size_m),
                (roi.y_min_m, roi.y_min_m + ny * self.pillar_size_m))
