"""Decoding and rotated BEV NMS: the shared post-processing step after every detector graph.

A detector graph ends in raw anchor-head maps (``edgeradar/models/head.py``)::

    cls_logits  (A, H, W)     one logit per anchor
    box_deltas  (A * 9, H, W) per anchor: tx, ty, tz, tl, tw, th, tyaw, vx, vy
    dir_logits  (A * 2, H, W) per anchor: heading-direction bin (resolves yaw +- pi)

with H cells along y and W along x covering the ROI, and A anchors per cell (one size,
``rotations`` yaws). Anchors sit at the cell centres. Residual coding (SECOND /
OpenPCDet's ``ResidualCoder``), with d = sqrt(la^2 + wa^2)::

    x = tx d + xa,  y = ty d + ya,  z = tz ha + za,  l = exp(tl) la, w = exp(tw) wa, h = exp(th) ha,
    yaw = tyaw + yaw_a,  velocity = (vx, vy)

then yaw is folded into [dir_offset, dir_offset + pi) and the direction bin adds pi or not
(the coding itself, :class:`AnchorSpec`, :func:`encode` and :func:`decode`, is part of the
bundle format: :mod:`edgeradar_runtime.bundle_format`). Post-processing: sigmoid scores
above ``score_threshold``, the ``pre_nms_max`` best,
greedy rotated-BEV NMS at ``nms_iou``, at most ``post_nms_max`` boxes. Everything is numpy;
the parameters travel in the bundle manifest.
"""

from __future__ import annotations

import dataclasses
import operator

import numpy as np

from .boxes import bev_corners, circles_meet, convex_intersection_area, iou_bev, overlap_iou
# the box coding is part of the bundle format; re-exported here for older imports
from .bundle_format import BOX_CODE, DIR_OFFSET, AnchorSpec, decode, direction_bin, encode  # noqa: F401


# Above this many candidates the rounds' (N, N) tables (N^2 bytes each, N^2 floats while the
# table is built) would outweigh what they save: the loop goes box by box instead, in memory
# linear in N. Bundles cap the candidates at pre_nms_max (256 by default).
ROUNDS_MAX_BOXES = 512


NMS_WAYS = ("auto", "rounds", "box_by_box")  # rotated_nms' ``way``: auto is rounds up to ROUNDS_MAX_BOXES


def rotated_nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float, max_out: int,
                way: str = "auto") -> np.ndarray:
    """Greedy NMS on rotated BEV IoU; returns kept indices (int64), highest score first, at most ``max_out``.

    Greedy NMS keeps a box unless a kept box ranked above it overlaps it beyond the threshold.
    Only boxes whose circumscribed circles meet can overlap (any other pair has IoU 0, which
    suppresses nothing at a threshold >= 0; below 0 every pair counts). Up to
    :data:`ROUNDS_MAX_BOXES` candidates the loop runs in rounds instead of box by box: a box with
    no undecided rival ranked above it is certainly kept (what ranks above it is suppressed,
    kept already, or cannot touch it); all such boxes of a round are clipped against their
    undecided rivals in one vectorised call, which suppresses those beyond the threshold. A
    round settles every crowd of candidates at once, so a detector's frame takes a few calls
    (at most one per kept box, as the box-by-box loop), and only (kept, undecided rival) pairs
    are clipped. Both ways keep the boxes of greedy NMS over the full IoU matrix (tested); ``way``
    forces one (:data:`NMS_WAYS`; ``edgeradar bench speed --only nms`` times them side by side).
    """
    if way not in NMS_WAYS:
        raise ValueError(f"rotated_nms: way must be one of {', '.join(NMS_WAYS)}, got {way!r}")
    max_out = operator.index(max_out)
    if max_out < 1:
        raise ValueError(f"rotated_nms: max_out must be at least 1, got {max_out}")
    boxes = np.asarray(boxes, dtype=np.float64)
    scores = np.asarray(scores, dtype=np.float64)
    if boxes.size == 0:
        boxes = boxes.reshape(0, 7)
    if boxes.ndim != 2 or boxes.shape[1] != 7 or scores.shape != (len(boxes),):
        raise ValueError(f"rotated_nms: boxes must be (N, 7) and scores (N,); got {boxes.shape} and {scores.shape}")
    order = np.argsort(-scores, kind="stable")
    ordered = boxes[order]
    if way == "box_by_box" or (way == "auto" and len(order) > ROUNDS_MAX_BOXES):
        kept = _box_by_box(ordered, iou_threshold, max_out)
    else:
        kept = _in_rounds(ordered, iou_threshold, max_out)
    return order[kept].astype(np.int64, copy=False)


def _in_rounds(ordered: np.ndarray, iou_threshold: float, max_out: int) -> np.ndarray:
    """Ranks kept by greedy NMS of boxes sorted best first, settled a round of independent boxes at a time."""
    n = len(ordered)
    if iou_threshold >= 0:
        rivals = circles_meet(ordered[:, None, :], ordered[None, :, :])
    else:
        rivals = np.ones((n, n), dtype=bool)
    rivals = np.triu(rivals, 1)  # rivals[i, j]: j ranks below i and may overlap it
    blockers = rivals.sum(axis=0)  # per box, its undecided rivals ranked above it (all undecided so far)
    # every pair clipped is a rival pair, whose circles meet (below a 0 threshold also far pairs, which clip
    # to the 0 iou_bev gives them): corners and areas once, not once per pair as iou_bev would
    corners, area = bev_corners(ordered), ordered[:, 3] * ordered[:, 4]
    undecided = np.ones(n, dtype=bool)
    kept = np.zeros(n, dtype=bool)
    while undecided.any():
        sure = undecided & (blockers == 0)
        kept |= sure
        undecided &= ~sure
        decided = sure.copy()
        first, second = np.nonzero(rivals[sure] & undecided)
        if len(first):
            winners = np.flatnonzero(sure)[first]
            inter = convex_intersection_area(corners[winners], corners[second])
            beyond = overlap_iou(inter, area[winners], area[second]) > iou_threshold
            undecided[second[beyond]] = False
            decided[second[beyond]] = True
        # counted down as boxes are decided, so a round costs what it decides, not the (N, N) table
        blockers -= rivals[decided].sum(axis=0)
        ranks = np.flatnonzero(kept)
        if len(ranks) >= max_out and not undecided[:ranks[max_out - 1]].any():
            break  # the first max_out kept boxes are settled; what ranks below cannot change them
    return np.flatnonzero(kept)[:max_out]


def _box_by_box(ordered: np.ndarray, iou_threshold: float, max_out: int) -> np.ndarray:
    """Ranks kept by greedy NMS of boxes sorted best first: each kept box clipped against the later live ones."""
    alive = np.ones(len(ordered), dtype=bool)
    keep = []
    for i in range(len(ordered)):
        if not alive[i]:
            continue
        keep.append(i)
        if len(keep) >= max_out:
            break
        later = np.flatnonzero(alive[i + 1:]) + (i + 1)
        if len(later):
            alive[later[iou_bev(ordered[i:i + 1], ordered[later])[0] > iou_threshold]] = False
    return np.asarray(keep, dtype=np.int64)


@dataclasses.dataclass(frozen=True)
class PostProcess:
    """Decoding and NMS parameters (the bundle's ``postprocess`` entry)."""

    score_threshold: float = 0.1
    nms_iou: float = 0.1
    pre_nms_max: int = 256
    post_nms_max: int = 64

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict) -> "PostProcess":
        return PostProcess(**d)


def sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -60, 60)))


def postprocess(cls_logits: np.ndarray, box_deltas: np.ndarray, dir_logits: np.ndarray, spec: AnchorSpec,
                params: PostProcess = PostProcess()) -> dict[str, np.ndarray]:
    """Raw head maps of one frame -> ``{"boxes": (N, 7), "velocities": (N, 2), "scores": (N,)}``."""
    a = spec.per_cell
    h, w = spec.bev_shape
    logits = np.asarray(cls_logits, dtype=np.float64).reshape(a, h, w).transpose(1, 2, 0).reshape(-1)
    deltas = np.asarray(box_deltas, dtype=np.float64).reshape(a, 9, h, w).transpose(2, 3, 0, 1).reshape(-1, 9)
    dirs = np.asarray(dir_logits, dtype=np.float64).reshape(a, 2, h, w).transpose(2, 3, 0, 1).reshape(-1, 2)
    scores = sigmoid(logits)
    cand = np.nonzero(scores > params.score_threshold)[0]
    if cand.size > params.pre_nms_max:
        cand = cand[np.argsort(-scores[cand], kind="stable")[:params.pre_nms_max]]
    anchors = spec.anchors().reshape(-1, 7)[cand]
    boxes, vel = decode(deltas[cand], anchors, np.argmax(dirs[cand], axis=1))
    keep = rotated_nms(boxes, scores[cand], params.nms_iou, params.post_nms_max)
    return {"boxes": boxes[keep], "velocities": vel[keep], "scores": scores[cand][keep]}
