"""Rotated NMS: the pruned greedy loop keeps exactly what greedy NMS over the full IoU matrix keeps."""

import numpy as np
import pytest

from edgeradar_runtime import iou_bev, rotated_nms


def _greedy_over_the_full_matrix(boxes, scores, threshold, max_out):
    """The textbook form: sort, then every kept box suppresses all boxes above the IoU threshold."""
    order = np.argsort(-scores, kind="stable")
    iou = iou_bev(boxes[order], boxes[order])
    suppressed, keep = np.zeros(len(order), dtype=bool), []
    for i in range(len(order)):
        if suppressed[i]:
            continue
        keep.append(order[i])
        if len(keep) >= max_out:
            break
        suppressed |= iou[i] > threshold
    return np.asarray(keep, dtype=np.int64)


def _boxes(rng, n, layout):
    size = np.column_stack([rng.uniform(3.5, 5, n), rng.uniform(1.5, 2, n), rng.uniform(1, 2, n)])
    if layout == "spread":
        centre = np.column_stack([rng.uniform(0, 70, n), rng.uniform(-16, 16, n)])
    elif layout == "crowds":  # what a detector gives: candidates around a few objects
        objects = rng.uniform([5, -15], [70, 15], (8, 2))
        centre = objects[rng.integers(0, 8, n)] + rng.normal(0, 0.6, (n, 2))
    else:  # one crowd: every pair overlaps
        centre = rng.normal(20, 0.5, (n, 2))
    return np.column_stack([centre, rng.uniform(-1, 1, n), size, rng.uniform(-np.pi, np.pi, n)])


@pytest.mark.parametrize("layout", ["spread", "crowds", "one crowd"])
@pytest.mark.parametrize("threshold, max_out", [(0.1, 64), (0.5, 64), (0.1, 3), (0.0, 64), (-0.1, 64)])
def test_pruned_nms_keeps_what_full_matrix_nms_keeps(layout, threshold, max_out):
    rng = np.random.default_rng(7)
    boxes = _boxes(rng, 200, layout)
    scores = rng.uniform(0, 1, 200)
    scores[:10] = scores[10]  # ties keep their input order in both
    want = _greedy_over_the_full_matrix(boxes, scores, threshold, max_out)
    got = rotated_nms(boxes, scores, threshold, max_out)
    assert len(want) > 0
    np.testing.assert_array_equal(got, want)


def test_nms_of_nothing_and_of_one_box():
    assert rotated_nms(np.zeros((0, 7)), np.zeros(0), 0.1, 64).tolist() == []
    assert rotated_nms(np.array([[1, 2, 0, 4, 2, 1.5, 0.3]]), np.array([0.9]), 0.1, 64).tolist() == [0]
