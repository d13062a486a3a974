"""Rotated IoU against shapely polygons (an independent implementation)."""

import numpy as np
import pytest
from shapely.geometry import Polygon

from edgeradar_runtime.boxes import bev_corners, iou_3d, iou_bev


def shapely_iou(a, b, mode):
    pa, pb = Polygon(bev_corners(a[None])[0]), Polygon(bev_corners(b[None])[0])
    inter = pa.intersection(pb).area
    if mode == "bev":
        return inter / (pa.area + pb.area - inter)
    dz = max(0.0, min(a[2] + a[5] / 2, b[2] + b[5] / 2) - max(a[2] - a[5] / 2, b[2] - b[5] / 2))
    vi = inter * dz
    return vi / (pa.area * a[5] + pb.area * b[5] - vi)


def random_boxes(rng, n, spread=4.0):
    return np.column_stack([rng.uniform(-spread, spread, (n, 2)), rng.uniform(-1, 1, n), rng.uniform(1, 6, n),
                            rng.uniform(0.5, 3, n), rng.uniform(0.5, 3, n), rng.uniform(-2 * np.pi, 2 * np.pi, n)])


@pytest.mark.parametrize("mode", ["bev", "3d"])
def test_random_pairs_match_shapely(mode):
    rng = np.random.default_rng(0)
    a, b = random_boxes(rng, 60), random_boxes(rng, 50)
    fn = iou_bev if mode == "bev" else iou_3d
    got = fn(a, b)
    want = np.array([[shapely_iou(x, y, mode) for y in b] for x in a])
    np.testing.assert_allclose(got, want, atol=1e-9)
    assert (want > 0).sum() > 200  # the cases are not trivially disjoint


@pytest.mark.parametrize("a, b, expected", [
    ([0, 0, 0, 4, 2, 1.5, 0.3], [0, 0, 0, 4, 2, 1.5, 0.3], 1.0),                     # identical
    ([0, 0, 0, 4, 2, 1.5, 0.0], [4, 0, 0, 4, 2, 1.5, 0.0], 0.0),                      # touching edges
    ([0, 0, 0, 4, 2, 1.5, 0.0], [3, 1.5, 0, 2, 1, 1.5, 0.0], 0.0),                     # touching corners
    ([0, 0, 0, 4, 2, 1.5, 0.0], [0, 0, 0, 4, 2, 1.5, np.pi], 1.0),                    # yaw wrap: same footprint
    ([0, 0, 0, 4, 2, 1.5, 0.1], [0, 0, 0, 4, 2, 1.5, 0.1 + 2 * np.pi], 1.0),
    ([0, 0, 0, 4, 2, 1.5, 0.0], [0, 0, 0, 2, 4, 1.5, np.pi / 2], 1.0),                # swapped l/w, rotated
    ([0, 0, 0, 2, 2, 1.0, 0.0], [0, 0, 0, 2, 2, 1.0, np.pi / 4], None),               # octagon overlap
    ([0, 0, 0, 4, 2, 1.5, 0.0], [1, 0, 0, 2, 1, 1.5, 0.0], None),                      # one inside the other
])
def test_hand_made_cases(a, b, expected):
    a, b = np.array(a, float), np.array(b, float)
    got = iou_bev(a[None], b[None])[0, 0]
    want = shapely_iou(a, b, "bev")
    assert got == pytest.approx(want, abs=1e-9)
    if expected is not None:
        assert got == pytest.approx(expected, abs=1e-9)


def test_vertical_overlap_and_empty_inputs():
    a = np.array([[0, 0, 0.0, 4, 2, 2, 0]])
    b = np.array([[0, 0, 1.0, 4, 2, 2, 0]])  # half the height overlaps: 1 / (2 + 2 - 1)
    assert iou_3d(a, b)[0, 0] == pytest.approx(8 / (16 + 16 - 8))
    assert iou_bev(a, b)[0, 0] == pytest.approx(1.0)
    assert iou_bev(np.zeros((0, 7)), a).shape == (0, 1)
    assert iou_3d(a, np.zeros((0, 7))).shape == (1, 0)
    np.testing.assert_allclose(iou_bev(a, b, pairwise=False), [1.0])
