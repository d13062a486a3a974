"""NDS and its parts against nuscenes-devkit (the test oracle), to 1e-6."""

import numpy as np
import pytest
from nuscenes.eval.common.data_classes import EvalBoxes
from nuscenes.eval.common.utils import center_distance
from nuscenes.eval.detection.algo import accumulate, calc_ap, calc_tp
from nuscenes.eval.detection.data_classes import DetectionBox
from pyquaternion import Quaternion

from edgeradar.eval import nds
from edgeradar.eval.metrics import MOVING_SPEED_MPS, NDS_DISTANCES_M, TP_METRICS

DEVKIT_TP = {"mate": "trans_err", "mase": "scale_err", "maoe": "orient_err", "mave": "vel_err", "maae": "attr_err"}


def _attr(v):
    if not np.all(np.isfinite(v)):
        return ""
    return "vehicle.moving" if np.hypot(*v) > MOVING_SPEED_MPS else "vehicle.stopped"


def _eval_boxes(boxes, vels, scores=None):
    eb = EvalBoxes()
    for f, (b, v) in enumerate(zip(boxes, vels)):
        items = []
        for k in range(len(b)):
            x, y, z, l, w, h, yaw = b[k]
            items.append(DetectionBox(sample_token=f"s{f}", translation=(x, y, z), size=(w, l, h),
                                      rotation=tuple(Quaternion(axis=[0, 0, 1], angle=yaw).elements),
                                      velocity=tuple(v[k]), detection_name="car",
                                      detection_score=-1.0 if scores is None else float(scores[f][k]),
                                      attribute_name=_attr(v[k])))
        eb.add_boxes(f"s{f}", items)
    return eb


def devkit_nds(gt, gv, pb, ps, pv):
    g, p = _eval_boxes(gt, gv), _eval_boxes(pb, pv, ps)
    aps = [calc_ap(accumulate(g, p, "car", center_distance, d), 0.1, 0.1) for d in NDS_DISTANCES_M]
    md = accumulate(g, p, "car", center_distance, 2.0)
    errs = {m: calc_tp(md, 0.1, DEVKIT_TP[m]) for m in TP_METRICS}
    mean_ap = float(np.mean(aps))
    return {"nds": (5 * mean_ap + sum(1 - min(1, e) for e in errs.values())) / 10, "map": mean_ap, **errs}


def random_scene(rng, frames=25, noise=0.6, miss=0.2, fp=0.3, nan_velocity=False):
    gt, gv, pb, ps, pv = [], [], [], [], []
    for _ in range(frames):
        n = rng.integers(0, 8)
        b = np.column_stack([rng.uniform(0, 70, n), rng.uniform(-15, 15, n), rng.uniform(-1, 1, n),
                             rng.uniform(3.5, 5, n), rng.uniform(1.6, 2, n), rng.uniform(1.3, 1.7, n),
                             rng.uniform(-np.pi, np.pi, n)])
        v = rng.normal(0, 3, (n, 2)) * (rng.uniform(size=(n, 1)) > 0.4)
        keep = rng.uniform(size=n) > miss
        p = b[keep] + np.column_stack([rng.normal(0, noise, (keep.sum(), 3)), rng.normal(0, 0.2, (keep.sum(), 3)),
                                       rng.normal(0, 0.3, keep.sum())])
        p[:, 3:6] = np.abs(p[:, 3:6]) + 0.1
        n_fp = rng.poisson(fp * 3)
        extra = np.column_stack([rng.uniform(0, 70, n_fp), rng.uniform(-15, 15, n_fp), np.zeros(n_fp),
                                 np.full(n_fp, 4.0), np.full(n_fp, 1.8), np.full(n_fp, 1.5), rng.uniform(-3, 3, n_fp)])
        p = np.concatenate([p, extra])
        vel_p = np.concatenate([v[keep] + rng.normal(0, 0.5, (keep.sum(), 2)), rng.normal(0, 2, (n_fp, 2))])
        s = np.round(rng.uniform(0, 1, len(p)), 2)  # rounded: ties in score happen
        if nan_velocity:
            v = np.full_like(v, np.nan)
        gt.append(b), gv.append(v), pb.append(p), ps.append(s), pv.append(vel_p)
    return gt, gv, pb, ps, pv


@pytest.mark.parametrize("seed", range(6))
def test_random_scenes_match_devkit(seed):
    rng = np.random.default_rng(seed)
    case = random_scene(rng, noise=[0.2, 0.6, 1.5][seed % 3])
    ours, theirs = nds(*case), devkit_nds(*case)
    for key in theirs:
        assert ours[key] == pytest.approx(theirs[key], abs=1e-6), key


def test_unknown_ground_truth_velocity_matches_devkit():
    case = random_scene(np.random.default_rng(7), nan_velocity=True)
    ours, theirs = nds(*case), devkit_nds(*case)
    for key in theirs:
        assert ours[key] == pytest.approx(theirs[key], abs=1e-6), key


def test_edge_cases():
    box = np.array([[10.0, 0, 0, 4.5, 1.8, 1.5, 0.2]])
    vel = np.array([[3.0, 0.0]])
    perfect = nds([box], [vel], [box], [np.array([0.9])], [vel])
    assert perfect["map"] == pytest.approx(1.0) and perfect["nds"] == pytest.approx(1.0)
    assert perfect["mate"] == pytest.approx(0) and perfect["maae"] == 0
    none = nds([box], [vel], [np.zeros((0, 7))], [np.zeros(0)], [np.zeros((0, 2))])
    assert none["map"] == 0 and none["mate"] == 1 and none["nds"] == 0
    no_gt = nds([np.zeros((0, 7))], [np.zeros((0, 2))], [box], [np.array([0.5])], [vel])
    theirs = devkit_nds([np.zeros((0, 7))], [np.zeros((0, 2))], [box], [np.array([0.5])], [vel])
    assert no_gt == pytest.approx(theirs)
    wrapped = box.copy()
    wrapped[0, 6] += 2 * np.pi
    assert nds([box], [vel], [wrapped], [np.array([0.9])], [vel])["maoe"] == pytest.approx(0, abs=1e-9)
