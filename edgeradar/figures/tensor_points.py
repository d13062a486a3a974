"""Figure: a tensor frame in BEV with the points each tensor method selects, and the ground-truth boxes.

The paper's Fig. "Comparison of tensor-preprocessing results": percentile vs CA-CFAR vs P3DP side
by side on one frame. The background is the Doppler-mean power (the cube's channel 0), its
maximum over elevation, in dB; each method's points (x, y of its output columns) are drawn
over it; boxes are the frame's labels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..data.axes import RadarAxes
from ..preprocess.tensor_common import DB_FLOOR
from ._bev_grid import draw_bev_grid
from ._canvas import bev_axes, bev_xy, canvas, draw_boxes

FIGURE_METHODS = ("percentile", "cfar", "p3dp")  # the paper's order: the two baselines, then P3DP
BACKGROUND_RANGE_DB = 50.0  # the colour scale spans the strongest cell down to 50 dB below it


def power_bev_db(cube: np.ndarray) -> np.ndarray:
    """(R, A): the Doppler-mean power's maximum over elevation, in dB."""
    return 10 * np.log10(np.maximum(np.asarray(cube[0], dtype=np.float64).max(axis=2), DB_FLOOR))


def plot_tensor_points(cube: np.ndarray, axes: RadarAxes, points: dict[str, np.ndarray], boxes: np.ndarray,
                       path: str | Path, *, record: dict | None = None) -> Path:
    """One panel per entry of ``points`` (method name -> its (N, >=2) output rows), over the frame's power.

    ``cube``: the frame's (2, R, A, E) Doppler-reduced cube on ``axes``; ``boxes``: (M, 7) labels.
    """
    power = power_bev_db(cube)
    top = float(power.max())
    with canvas(path, len(points), (3.4, 6.2), record) as (fig, panels):
        for ax, (method, pts) in zip(panels, points.items()):
            mesh = draw_bev_grid(ax, power, axes, "Greys_r", top - BACKGROUND_RANGE_DB, top, "power (dB)")
            xy = bev_xy(np.asarray(pts)[:, :2]) if len(pts) else np.zeros((0, 2))
            ax.scatter(xy[:, 0], xy[:, 1], s=1.5, c="tab:orange", lw=0, label=method)
            draw_boxes(ax, boxes)
            bev_axes(ax, f"{method}: {len(pts)} points")
        fig.colorbar(mesh, ax=panels, shrink=0.6, label="Doppler-mean power, max over elevation (dB)")
    return Path(path)
