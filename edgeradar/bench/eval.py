"""``edgeradar bench eval``: how long the metrics take on 1,000 frames with 20 boxes each."""

from __future__ import annotations

import time

import numpy as np

from ..eval import average_precision, nds
from .common import machine_info


def bench_eval(frames: int = 1000, boxes: int = 20, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    gt, gv, pb, ps, pv = [], [], [], [], []
    for _ in range(frames):
        b = np.column_stack([rng.uniform(0, 70, boxes), rng.uniform(-15, 15, boxes), rng.normal(0, 0.3, boxes),
                             rng.uniform(3.5, 5, boxes), rng.uniform(1.6, 2, boxes), rng.uniform(1.3, 1.7, boxes),
                             rng.uniform(-np.pi, np.pi, boxes)])
        p = b + np.column_stack([rng.normal(0, 0.5, (boxes, 2)), np.zeros((boxes, 4)), rng.normal(0, 0.2, boxes)])
        gt.append(b), gv.append(rng.normal(0, 3, (boxes, 2))), pb.append(p)
        ps.append(rng.uniform(size=boxes)), pv.append(rng.normal(0, 3, (boxes, 2)))
    out = {"benchmark": "eval", "frames": frames, "boxes_per_frame": boxes, "machine": machine_info()}
    for name, fn in (("bev_ap_s", lambda: average_precision(gt, pb, ps, 0.3, mode="bev")),
                     ("ap_3d_s", lambda: average_precision(gt, pb, ps, 0.3, mode="3d")),
                     ("nds_s", lambda: nds(gt, gv, pb, ps, pv))):
        t0 = time.perf_counter()
        fn()
        out[name] = time.perf_counter() - t0
    return out
