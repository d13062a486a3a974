"""Rotated box geometry, vectorised (numpy only): BEV corners, rotated BEV / 3-D IoU.

Boxes are ``(N, 7)``: x, y, z (centre), l, w, h, yaw (radians about +z from +x); l is
along the heading. BEV corners run counter-clockwise from the front right (yaw = 0)::

             +x
              ^
      1 ------+------ 0       0 (+l/2, -w/2)   1 (+l/2, +w/2)
      |       |       |       2 (-l/2, +w/2)   3 (-l/2, -w/2)
 +y <-+-------c       |
      |               |
      2 ------------- 3

The intersection of two convex quadrilaterals is the convex polygon spanned by the
corners of each that lie inside the other and the crossing points of their edges;
its area follows from ordering those points by angle around their mean and the
shoelace formula. Everything runs on arrays of pairs at once (no Python loop per
pair); ``tests/eval/test_iou.py`` holds it against shapely's polygons.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-9


def bev_corners(boxes: np.ndarray) -> np.ndarray:
    """``(N, 4, 2)`` counter-clockwise BEV corners of ``(N, 7)`` boxes."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 7)
    c, s = np.cos(b[:, 6]), np.sin(b[:, 6])
    hl, hw = b[:, 3] / 2, b[:, 4] / 2
    local = np.stack([np.stack([hl, -hw], 1), np.stack([hl, hw], 1), np.stack([-hl, hw], 1),
                      np.stack([-hl, -hw], 1)], 1)                                   # (N, 4, 2)
    rot = np.stack([np.stack([c, -s], 1), np.stack([s, c], 1)], 1)                   # (N, 2, 2)
    return np.einsum("nij,nkj->nki", rot, local) + b[:, None, :2]


def _inside(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(P, K) mask: points (P, K, 2) inside (or on) counter-clockwise quads (P, 4, 2)."""
    edge = np.roll(poly, -1, axis=1) - poly                                           # (P, 4, 2)
    rel = points[:, :, None, :] - poly[:, None, :, :]                                 # (P, K, 4, 2)
    cross = edge[:, None, :, 0] * rel[..., 1] - edge[:, None, :, 1] * rel[..., 0]
    return np.all(cross >= -_EPS * (1 + np.abs(edge[:, None, :, 0]) + np.abs(edge[:, None, :, 1])), axis=2)


def _edge_crossings(a: np.ndarray, b: np.ndarray):
    """Crossing points of every edge of a with every edge of b: (P, 16, 2) and a validity mask."""
    p, r = a[:, :, None, :], (np.roll(a, -1, axis=1) - a)[:, :, None, :]            # (P, 4, 1, 2)
    q, s = b[:, None, :, :], (np.roll(b, -1, axis=1) - b)[:, None, :, :]            # (P, 1, 4, 2)
    denom = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]                             # (P, 4, 4)
    qp = q - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / denom
        u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / denom
    ok = (np.abs(denom) > _EPS) & (t >= -_EPS) & (t <= 1 + _EPS) & (u >= -_EPS) & (u <= 1 + _EPS)
    pts = p + np.where(ok, t, 0)[..., None] * r
    return pts.reshape(len(a), 16, 2), ok.reshape(len(a), 16)


def convex_intersection_area(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection area of paired counter-clockwise quads ``a`` and ``b`` ((P, 4, 2) each)."""
    if len(a) == 0:
        return np.zeros(0)
    pts_ab, ok_ab = _edge_crossings(a, b)
    pts = np.concatenate([a, b, pts_ab], axis=1)                                       # (P, 24, 2)
    ok = np.concatenate([_inside(a, b), _inside(b, a), ok_ab], axis=1)
    n = ok.sum(axis=1)
    centre = (pts * ok[..., None]).sum(axis=1) / np.maximum(n, 1)[:, None]
    ang = np.arctan2(pts[..., 1] - centre[:, None, 1], pts[..., 0] - centre[:, None, 0])
    ang = np.where(ok, ang, np.inf)                                                   # invalid points last
    order = np.argsort(ang, axis=1, kind="stable")
    sorted_pts = np.take_along_axis(pts, order[..., None], axis=1)
    sorted_ok = np.take_along_axis(ok, order, axis=1)
    # close each polygon: an invalid slot repeats the first point (a zero-area edge)
    first = sorted_pts[:, :1, :]
    sorted_pts = np.where(sorted_ok[..., None], sorted_pts, first)
    nxt = np.roll(sorted_pts, -1, axis=1)
    area = 0.5 * (sorted_pts[..., 0] * nxt[..., 1] - sorted_pts[..., 1] * nxt[..., 0]).sum(axis=1)
    return np.where(n >= 3, np.abs(area), 0.0)


def _pairs(a: np.ndarray, b: np.ndarray, pairwise: bool):
    a = np.asarray(a, dtype=np.float64).reshape(-1, 7)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 7)
    if pairwise:
        ia, ib = np.meshgrid(np.arange(len(a)), np.arange(len(b)), indexing="ij")
        return a[ia.ravel()], b[ib.ravel()], (len(a), len(b))
    if len(a) != len(b):
        raise ValueError(f"boxes: {len(a)} and {len(b)} boxes; element-wise IoU needs equal counts")
    return a, b, (len(a),)


def circles_meet(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether the BEV circles circumscribing boxes ``a`` and ``b`` meet (broadcast over leading axes):
    where they do not, the boxes cannot overlap and their intersection is 0 without clipping."""
    # radii on each side's own shape, so a broadcast (N, 1, 7) x (1, M, 7) takes N + M square roots, not 2 N M
    reach = 0.5 * (np.hypot(a[..., 3], a[..., 4]) + np.hypot(b[..., 3], b[..., 4])) + _EPS
    dx, dy = a[..., 0] - b[..., 0], a[..., 1] - b[..., 1]
    return dx * dx + dy * dy < reach * reach


def _bev_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection areas of paired boxes, skipping pairs whose bounding circles do not meet."""
    out = np.zeros(len(a))
    if len(a) == 0:
        return out
    near = circles_meet(a, b)
    if near.any():
        out[near] = convex_intersection_area(bev_corners(a[near]), bev_corners(b[near]))
    return out


def overlap_iou(inter: np.ndarray, area_a: np.ndarray, area_b: np.ndarray) -> np.ndarray:
    """IoU of paired boxes from their intersection areas and their own BEV areas (l * w)."""
    return inter / np.maximum(area_a + area_b - inter, _EPS)


def iou_bev(a: np.ndarray, b: np.ndarray, pairwise: bool = True) -> np.ndarray:
    """Rotated BEV IoU: ``(len(a), len(b))`` when ``pairwise``, else element-wise."""
    pa, pb, shape = _pairs(a, b, pairwise)
    return overlap_iou(_bev_overlap(pa, pb), pa[:, 3] * pa[:, 4], pb[:, 3] * pb[:, 4]).reshape(shape)


def iou_3d(a: np.ndarray, b: np.ndarray, pairwise: bool = True) -> np.ndarray:
    """Rotated 3-D IoU: BEV intersection times vertical overlap over the union volume (z = centre)."""
    pa, pb, shape = _pairs(a, b, pairwise)
    inter_bev = _bev_overlap(pa, pb)
    top = np.minimum(pa[:, 2] + pa[:, 5] / 2, pb[:, 2] + pb[:, 5] / 2)
    bottom = np.maximum(pa[:, 2] - pa[:, 5] / 2, pb[:, 2] - pb[:, 5] / 2)
    inter = inter_bev * np.maximum(top - bottom, 0)
    union = pa[:, 3] * pa[:, 4] * pa[:, 5] + pb[:, 3] * pb[:, 4] * pb[:, 5] - inter
    return (inter / np.maximum(union, _EPS)).reshape(shape)
