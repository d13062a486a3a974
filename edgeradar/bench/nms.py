"""``edgeradar bench speed --only nms``: the runtime's two forms of rotated NMS side by side.

Candidates are drawn as a detector's head would leave them before NMS, in four layouts
(:func:`candidate_layout`): spread over the ROI, in crowds around a few objects, in one crowd,
and a chain (parked cars nose to tail, every neighbour's circle meeting, no IoU reaching the
threshold: the rounds' worst case, one round per kept box). For each, ``rotated_nms`` runs in
rounds and box by box, interleaved (:data:`edgeradar_runtime.NMS_WAYS`); the kept boxes must be
the same, else the benchmark fails.
"""

from __future__ import annotations

import numpy as np

from edgeradar_runtime import NMS_WAYS, PostProcess, rotated_nms

from ..export.onnx_export import ParityError
from .common import interleaved, machine_info

BUNDLE_DEFAULTS = PostProcess()  # what an exported bundle's NMS runs with
LAYOUTS = ("spread", "crowds", "one crowd", "chain")
CASES = tuple((layout, BUNDLE_DEFAULTS.pre_nms_max) for layout in LAYOUTS) + (("chain", 512),)


class NMSWaysDisagree(ParityError):
    """The runtime's two forms of rotated NMS kept different boxes (a bug: they must agree; exit status 1)."""


def candidate_layout(rng: np.random.Generator, n: int, layout: str) -> np.ndarray:
    """(n, 7) sedan-sized candidate boxes in ``layout`` (one of :data:`LAYOUTS`)."""
    if layout == "chain":
        centre = np.column_stack([np.arange(n) * 4.0, np.zeros(n)])
        return np.column_stack([centre, np.zeros(n), np.full((n, 3), [4.2, 2.0, 1.5]), np.zeros(n)])
    size = np.column_stack([rng.uniform(3.5, 5, n), rng.uniform(1.5, 2, n), rng.uniform(1, 2, n)])
    if layout == "spread":
        centre = np.column_stack([rng.uniform(0, 70, n), rng.uniform(-16, 16, n)])
    elif layout == "crowds":  # what a detector gives: candidates around a few objects
        objects = rng.uniform([5, -15], [70, 15], (8, 2))
        centre = objects[rng.integers(0, 8, n)] + rng.normal(0, 0.6, (n, 2))
    elif layout == "one crowd":  # every pair overlaps
        centre = rng.normal(20, 0.5, (n, 2))
    else:
        raise ValueError(f"candidate_layout: unknown layout {layout!r}; expected one of {', '.join(LAYOUTS)}")
    return np.column_stack([centre, rng.uniform(-1, 1, n), size, rng.uniform(-np.pi, np.pi, n)])


def bench_nms(repeat: int = 7, seed: int = 0, cases=CASES) -> dict:
    """Median ms of both ways per (layout, candidates), their ratio, and the boxes kept."""
    rng = np.random.default_rng(seed)
    methods = {}
    for layout, n in cases:
        boxes = candidate_layout(rng, n, layout)
        scores = np.linspace(1, 0, n) if layout == "chain" else rng.uniform(0, 1, n)
        def nms(way):
            return rotated_nms(boxes, scores, BUNDLE_DEFAULTS.nms_iou, BUNDLE_DEFAULTS.post_nms_max, way=way)

        kept = {way: nms(way) for way in NMS_WAYS if way != "auto"}
        if not np.array_equal(kept["rounds"], kept["box_by_box"]):
            raise NMSWaysDisagree(f"bench speed --only nms: the two ways kept different boxes on {layout} x {n}")
        times = interleaved({way: (lambda w=way: nms(w)) for way in kept}, repeat)
        rounds, loop = times["rounds"]["median_ms"], times["box_by_box"]["median_ms"]
        methods[f"{layout} x {n}"] = {"rounds_ms": rounds, "box_by_box_ms": loop, "rounds_vs_box_by_box": rounds / loop,
                                      "kept": int(len(kept["rounds"])), "candidates": n}
    return {"benchmark": "speed", "only": "nms", "repeat": repeat, "seed": seed,
            "iou_threshold": BUNDLE_DEFAULTS.nms_iou, "max_out": BUNDLE_DEFAULTS.post_nms_max, "methods": methods,
            "machine": machine_info()}
