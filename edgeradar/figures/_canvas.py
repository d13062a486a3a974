"""What every figure shares: an Agg canvas saved atomically, bird's-eye-view axes, boxes, and a record.

BEV convention (as K-Radar draws it): forward ``x`` upwards, lateral ``y`` to the left, so
the plotted coordinates of a point ``(x, y)`` are ``(y, x)`` on an inverted horizontal axis.

``record``: every plotting function takes an optional dict and fills it, after drawing,
with what its axes hold (:func:`record_axes`: each panel's title and x label, scatter offsets with their
labels, polygons, lines, texts and annotations with the point they label), read back from the matplotlib artists, so a test can
assert that the points, boxes and rows it gave are the ones drawn.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Iterator

import numpy as np

from .._io import atomic_path
from ..geometry import PAPER_ROI, Roi
from ..sim.scene import box_corners_bev

DPI = 110
BOX_COLOUR = "lime"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # no display, ever
    import matplotlib.pyplot as plt

    return plt


@contextlib.contextmanager
def canvas(path: str | Path, ncols: int, panel_size_in: tuple[float, float],
           record: dict | None = None) -> Iterator[tuple[object, list]]:
    """A figure of ``ncols`` panels; saved as PNG to ``path`` (temporary name, then renamed) and closed."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, ncols, figsize=(panel_size_in[0] * ncols, panel_size_in[1]), dpi=DPI, squeeze=False,
                             layout="constrained")
    try:
        yield fig, list(axes[0])
        if record is not None:
            record.update(record_axes(fig))
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)


def bev_xy(xy: np.ndarray) -> np.ndarray:
    """Plot coordinates (lateral y, forward x) of ``(N, >=2)`` x, y, ... rows."""
    xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
    return np.column_stack([xy[:, 1], xy[:, 0]])


def bev_axes(ax, title: str, roi: Roi = PAPER_ROI) -> None:
    """Limits of the ROI (paper eq. 1), y to the left, equal metres on both axes."""
    ax.set_xlim(roi.y_max_m, roi.y_min_m)
    ax.set_ylim(roi.x_min_m, roi.x_max_m)
    ax.set_aspect("equal")
    ax.set_xlabel("y (m, left +)")
    ax.set_ylabel("x (m, forward)")
    ax.set_title(title, fontsize=9)


def draw_boxes(ax, boxes: np.ndarray, colour: str = BOX_COLOUR) -> None:
    """Ground-truth boxes ``(N, 7)`` (x, y, z, l, w, h, yaw) as BEV outlines, labelled ``ground truth``."""
    from matplotlib.patches import Polygon

    for box in np.asarray(boxes, dtype=np.float64).reshape(-1, 7):
        ax.add_patch(Polygon(bev_xy(box_corners_bev(box)), closed=True, fill=False, edgecolor=colour, lw=1.2,
                             label="ground truth"))


def record_axes(fig) -> dict:
    """What each panel of ``fig`` shows, read back from its artists (see the module docstring)."""
    from matplotlib.collections import PathCollection
    from matplotlib.patches import Polygon
    from matplotlib.text import Annotation

    panels = []
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            continue
        panels.append({
            "title": ax.get_title(),
            "xlabel": ax.get_xlabel(),
            "scatter": [{"label": c.get_label(), "offsets": np.asarray(c.get_offsets(), dtype=np.float64),
                         "values": None if c.get_array() is None else np.asarray(c.get_array(), dtype=np.float64)}
                        for c in ax.collections if isinstance(c, PathCollection)],
            "polygons": [{"label": p.get_label(), "xy": np.asarray(p.get_xy(), dtype=np.float64)}
                         for p in ax.patches if isinstance(p, Polygon)],
            "lines": [{"label": ln.get_label(), "x": np.asarray(ln.get_xdata(), dtype=np.float64),
                       "y": np.asarray(ln.get_ydata(), dtype=np.float64)} for ln in ax.lines],
            "texts": [t.get_text() for t in ax.texts],
            "annotations": [{"text": t.get_text(), "xy": tuple(float(v) for v in t.xy)}
                            for t in ax.texts if isinstance(t, Annotation)],
        })
    return {"panels": panels}
