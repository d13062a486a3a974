"""A (R, A, E) tensor quantity seen from above: reduced over elevation, placed at the cells' BEV positions."""

from __future__ import annotations

import numpy as np

from ..data.axes import RadarAxes
from ._canvas import bev_xy


def bev_cell_positions(axes: RadarAxes) -> tuple[np.ndarray, np.ndarray]:
    """Plot coordinates (lateral, forward) of each (range, azimuth) cell at the elevation bin nearest 0 deg."""
    level = int(np.argmin(np.abs(axes.elevation_deg)))
    xyz = axes.cell_xyz()[:, :, level, :]
    plot = bev_xy(xyz.reshape(-1, 3)).reshape(xyz.shape[:2] + (2,))
    return plot[..., 0], plot[..., 1]


def draw_bev_grid(ax, values_ra: np.ndarray, axes: RadarAxes, cmap: str, vmin: float | None, vmax: float | None,
                  label: str, norm=None):
    """``values_ra`` (R, A) as a curvilinear colour mesh; returns the mesh (for a colour bar)."""
    lateral, forward = bev_cell_positions(axes)
    mesh = ax.pcolormesh(lateral, forward, values_ra, cmap=cmap, vmin=vmin, vmax=vmax, norm=norm,
                         shading="nearest", rasterized=True)
    mesh.set_label(label)
    return mesh
