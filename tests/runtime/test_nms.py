"""Rotated NMS: the rounds and the box-by-box loop keep exactly what greedy NMS over the full IoU matrix keeps."""

import importlib

import numpy as np
import pytest

from edgeradar_runtime import iou_bev, rotated_nms

# the module (the package exports a function of the same name), whose ROUNDS_MAX_BOXES picks the way
postprocess_module = importlib.import_module("edgeradar_runtime.postprocess")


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
    elif layout == "chain":  # parked cars nose to tail: every neighbour's circle meets, no IoU reaches 0.1
        centre = np.column_stack([np.arange(n) * 4.0, np.zeros(n)])
        return np.column_stack([centre, np.zeros(n), np.full((n, 3), [4.2, 2.0, 1.5]), np.zeros(n)])
    else:  # one crowd: every pair overlaps
        centre = rng.normal(20, 0.5, (n, 2))
    return np.column_stack([centre, rng.uniform(-1, 1, n), size, rng.uniform(-np.pi, np.pi, n)])


@pytest.mark.parametrize("layout", ["spread", "crowds", "one crowd", "chain"])
@pytest.mark.parametrize("threshold, max_out", [(0.1, 64), (0.5, 64), (0.1, 3), (0.1, 1), (0.0, 64), (-0.1, 64)])
@pytest.mark.parametrize("way", ["rounds", "box by box"])
def test_nms_keeps_what_full_matrix_nms_keeps(layout, threshold, max_out, way, monkeypatch):
    if way == "box by box":
        monkeypatch.setattr(postprocess_module, "ROUNDS_MAX_BOXES", 0)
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
    assert rotated_nms(np.zeros(0), np.zeros(0), 0.1, 64).tolist() == []  # an empty flat array is no boxes
    assert rotated_nms(np.array([[1, 2, 0, 4, 2, 1.5, 0.3]]), np.array([0.9]), 0.1, 64).tolist() == [0]


def test_nms_returns_int64_indices_and_refuses_a_cap_below_one():
    boxes = _boxes(np.random.default_rng(3), 20, "crowds")
    assert rotated_nms(boxes, np.linspace(1, 0, 20), 0.1, np.int32(5)).dtype == np.int64
    for cap in (0, -1):
        with pytest.raises(ValueError, match=f"max_out must be at least 1, got {cap}"):
            rotated_nms(boxes, np.linspace(1, 0, 20), 0.1, cap)
    with pytest.raises(TypeError):
        rotated_nms(boxes, np.linspace(1, 0, 20), 0.1, 64.0)  # a count, not a float


@pytest.mark.parametrize("boxes, scores", [(np.zeros((5, 14)), np.zeros(10)), (np.zeros((5, 7)), np.zeros(3)),
                                           (np.zeros((5, 9)), np.zeros(5))])
def test_nms_refuses_boxes_and_scores_that_do_not_pair(boxes, scores):
    with pytest.raises(ValueError, match=r"boxes must be \(N, 7\) and scores \(N,\); got \(5, \d+\) and"):
        rotated_nms(boxes, scores, 0.1, 64)
