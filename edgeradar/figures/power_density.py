"""Figure: P3DP's power density over a scene (the paper's Fig. "power density", (a) and (b)).

The density is P3DP's stage 4, ``-|DoG|`` of the range-normalised power
(:func:`edgeradar.preprocess.p3dp.p3dp_density`), per (R, A, E) cell. Left: the density seen
from above, its minimum over elevation (the most boundary-like cell of each column). Right:
P3DP's candidates (stage 3, the top-K % cells by range-normalised power: the paper's
"percentile-extracted radar points") coloured by the same density. As in the paper, red is low
density: object surfaces and boundaries, the cells P3DP keeps.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..data.axes import RadarAxes
from ..geometry import PAPER_ROI
from ..preprocess.p3dp import P3DPConfig
from ._bev_grid import draw_bev_grid
from ._canvas import bev_axes, bev_xy, canvas, draw_boxes

DENSITY_CMAP = "RdYlBu"  # low (red) to high (blue), the paper's reading
COLOUR_PERCENTILES = (2.0, 98.0)  # the colour scale spans these percentiles of the candidates' density


def density_bev(density: np.ndarray) -> np.ndarray:
    """(R, A): the density's minimum over elevation."""
    return np.asarray(density, dtype=np.float64).min(axis=2)


def density_norm(values: np.ndarray, keep_percent: float):
    """A colour scale whose middle is P3DP's cut: the ``keep_percent``-th percentile of ``values``."""
    from matplotlib.colors import TwoSlopeNorm

    lo, hi = np.percentile(values, COLOUR_PERCENTILES)
    centre = float(np.percentile(values, keep_percent))
    span = max(hi - lo, 1e-6)
    return TwoSlopeNorm(vcenter=centre, vmin=min(lo, centre - span * 1e-3), vmax=max(hi, centre + span * 1e-3))


def plot_power_density(density: np.ndarray, axes: RadarAxes, boxes: np.ndarray, path: str | Path, *,
                       candidates: np.ndarray | None = None, keep_percent: float = P3DPConfig().keep,
                       record: dict | None = None) -> Path:
    """``density``: (R, A, E) on ``axes``; ``candidates``: optional (N, 6) rows whose last column is the density
    (P3DP's stage-3 candidates, e.g. ``extract_points(.., "p3dp", P3DPConfig(keep=100), with_density=True)``).

    The colour scale's middle is the cut P3DP makes, the ``keep_percent``-th percentile of the candidates'
    density (of the ROI cells' without candidates): red below it (kept), blue above (dropped).
    """
    top_view = density_bev(density)
    cands = None if candidates is None else np.asarray(candidates, dtype=np.float64).reshape(
        -1, np.asarray(candidates).shape[-1])
    scale_from = cands[:, -1] if cands is not None and len(cands) else \
        np.asarray(density)[PAPER_ROI.contains(axes.cell_xyz())]
    norm = density_norm(scale_from, keep_percent)
    with canvas(path, 1 if cands is None else 2, (3.6, 6.2), record) as (fig, panels):
        mesh = draw_bev_grid(panels[0], top_view, axes, DENSITY_CMAP, None, None, "density", norm=norm)
        draw_boxes(panels[0], boxes)
        bev_axes(panels[0], "P3DP power density (min over elevation)")
        if cands is not None:
            xy = bev_xy(cands[:, :2])
            panels[1].set_facecolor("0.15")
            panels[1].scatter(xy[:, 0], xy[:, 1], c=cands[:, -1], cmap=DENSITY_CMAP, norm=norm, s=2, lw=0,
                              label="candidates by density")
            draw_boxes(panels[1], boxes)
            bev_axes(panels[1], f"{len(cands)} candidates; red: kept (lowest {keep_percent:g} %)")
        fig.colorbar(mesh, ax=panels, shrink=0.6, label="density -|DoG| (dB); red: low, kept by P3DP")
    return Path(path)
