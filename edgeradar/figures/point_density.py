"""Figure: multi-frame aligned points coloured by MF-KDE's normalised density, beside DoppDrive's kept points.

The paper's Fig. "point-density augmentation": colour is the KDE density rho (MF-KDE's
column ``rho``) normalised over the frame, ``(rho - min) / (max - min)`` (0 blue, 1 red).
DoppDrive's points (aligned, shifted radially, older points with a large predicted tangential
error removed) are coloured by their age ``dt``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..preprocess.align import OUTPUT_COLUMNS
from ._canvas import bev_axes, bev_xy, canvas, draw_boxes

RHO, AGE = OUTPUT_COLUMNS.index("rho"), OUTPUT_COLUMNS.index("dt")


def normalised_density(rho: np.ndarray) -> np.ndarray:
    """``(rho - min) / (max - min)``; all zeros when every point has the same density."""
    rho = np.asarray(rho, dtype=np.float64)
    span = float(rho.max() - rho.min()) if rho.size else 0.0
    return (rho - rho.min()) / span if span > 0 else np.zeros_like(rho)


def plot_point_density(mfkde_points: np.ndarray, doppdrive_points: np.ndarray, boxes: np.ndarray,
                       path: str | Path, *, record: dict | None = None) -> Path:
    """Both inputs: (N, 7) point-method output rows (x, y, z, v_r, rcs, rho, dt); ``boxes``: (M, 7)."""
    mf = np.asarray(mfkde_points, dtype=np.float64).reshape(-1, len(OUTPUT_COLUMNS))
    dd = np.asarray(doppdrive_points, dtype=np.float64).reshape(-1, len(OUTPUT_COLUMNS))
    with canvas(path, 2, (3.6, 6.2), record) as (fig, (left, right)):
        xy = bev_xy(mf[:, :2])
        dots = left.scatter(xy[:, 0], xy[:, 1], c=normalised_density(mf[:, RHO]), cmap="jet", vmin=0, vmax=1, s=4,
                            lw=0, label="mfkde")
        draw_boxes(left, boxes, colour="black")
        bev_axes(left, f"MF-KDE: {len(mf)} aligned points")
        fig.colorbar(dots, ax=left, shrink=0.6, label="normalised KDE density")
        xy = bev_xy(dd[:, :2])
        ages = right.scatter(xy[:, 0], xy[:, 1], c=dd[:, AGE], cmap="viridis", s=4, lw=0, label="doppdrive")
        draw_boxes(right, boxes, colour="black")
        bev_axes(right, f"DoppDrive: {len(dd)} kept points")
        fig.colorbar(ages, ax=right, shrink=0.6, label="age dt (s)")
    return Path(path)
