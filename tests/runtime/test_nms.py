"""Rotated NMS: the rounds and the box-by-box loop keep exactly what greedy NMS over the full IoU matrix keeps."""

import importlib

import numpy as np
import pytest

from edgeradar.bench.nms import LAYOUTS, candidate_layout
from edgeradar_runtime import NMS_WAYS, iou_bev, rotated_nms

# the module (the package exports a function of the same name): its ROUNDS_MAX_BOXES and the two ways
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


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("threshold, max_out", [(0.1, 64), (0.5, 64), (0.1, 3), (0.1, 1), (0.0, 64), (-0.1, 64)])
@pytest.mark.parametrize("way", NMS_WAYS)
def test_nms_keeps_what_full_matrix_nms_keeps(layout, threshold, max_out, way):
    rng = np.random.default_rng(7)
    boxes = candidate_layout(rng, 200, layout)
    scores = rng.uniform(0, 1, 200)
    scores[:10] = scores[10]  # ties keep their input order in both
    want = _greedy_over_the_full_matrix(boxes, scores, threshold, max_out)
    got = rotated_nms(boxes, scores, threshold, max_out, way=way)
    assert len(want) > 0
    np.testing.assert_array_equal(got, want)


def test_nms_of_nothing_and_of_one_box():
    assert rotated_nms(np.zeros((0, 7)), np.zeros(0), 0.1, 64).tolist() == []
    assert rotated_nms(np.zeros(0), np.zeros(0), 0.1, 64).tolist() == []  # an empty flat array is no boxes
    assert rotated_nms(np.array([[1, 2, 0, 4, 2, 1.5, 0.3]]), np.array([0.9]), 0.1, 64).tolist() == [0]


def test_nms_returns_int64_indices_and_refuses_a_cap_below_one():
    boxes = candidate_layout(np.random.default_rng(3), 20, "crowds")
    assert rotated_nms(boxes, np.linspace(1, 0, 20), 0.1, np.int32(5)).dtype == np.int64
    for cap in (0, -1):
        with pytest.raises(ValueError, match=f"max_out must be at least 1, got {cap}"):
            rotated_nms(boxes, np.linspace(1, 0, 20), 0.1, cap)
    with pytest.raises(TypeError):
        rotated_nms(boxes, np.linspace(1, 0, 20), 0.1, 64.0)  # a count, not a float
    with pytest.raises(ValueError, match="way must be one of auto, rounds, box_by_box, got 'fast'"):
        rotated_nms(boxes, np.linspace(1, 0, 20), 0.1, 5, way="fast")


def test_auto_runs_box_by_box_above_the_rounds_limit(monkeypatch):
    calls = []
    monkeypatch.setattr(postprocess_module, "_box_by_box", lambda *a: calls.append("box") or np.zeros(0, np.int64))
    monkeypatch.setattr(postprocess_module, "_in_rounds", lambda *a: calls.append("rounds") or np.zeros(0, np.int64))
    n = postprocess_module.ROUNDS_MAX_BOXES
    for count in (n, n + 1):
        rotated_nms(np.zeros((count, 7)), np.zeros(count), 0.1, 64)
    assert calls == ["rounds", "box"]
    calls.clear()  # a way named is the way run, whatever the count
    rotated_nms(np.zeros((1, 7)), np.zeros(1), 0.1, 64, way="box_by_box")
    rotated_nms(np.zeros((n + 1, 7)), np.zeros(n + 1), 0.1, 64, way="rounds")
    assert calls == ["box", "rounds"]


@pytest.mark.parametrize("boxes, scores", [(np.zeros((5, 14)), np.zeros(10)), (np.zeros((5, 7)), np.zeros(3)),
                                           (np.zeros((5, 9)), np.zeros(5))])
def test_nms_refuses_boxes_and_scores_that_do_not_pair(boxes, scores):
    with pytest.raises(ValueError, match=r"boxes must be \(N, 7\) and scores \(N,\); got \(5, \d+\) and"):
        rotated_nms(boxes, scores, 0.1, 64)
