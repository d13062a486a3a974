"""Box decoding and rotated BEV NMS: the shared post-processing step after every detector graph.

A detector graph ends in raw anchor-head maps (``edgeradar/models/head.py``)::

    cls_logits  (A, H, W)     one logit per anchor
    box_deltas  (A * 9, H, W) per anchor: tx, ty, tz, tl, tw, th, tyaw, vx, vy
    dir_logits  (A * 2, H, W) per anchor: heading-direction bin (resolves yaw +- pi)

with H cells along y and W along x covering the ROI, and A anchors per cell (one size,
``rotations`` yaws). Anchors sit at the cell centres. Residual coding (SECOND /
OpenPCDet's ``ResidualCoder``), with d = sqrt(la^2 + wa^2)::

    x = tx d + xa,  y = ty d + ya,  z = tz ha + za,  l = exp(tl) la, w = exp(tw) wa, h = exp(th) ha,
    yaw = tyaw + yaw_a,  velocity = (vx, vy)

then yaw is folded into [dir_offset, dir_offset + pi) and the direction bin adds pi or not.
Post-processing: sigmoid scores above ``score_threshold``, the ``pre_nms_max`` best,
greedy rotated-BEV NMS at ``nms_iou``, at most ``post_nms_max`` boxes. Everything is numpy;
the parameters travel in the bundle manifest.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .boxes import iou_bev

BOX_CODE = ("tx", "ty", "tz", "tl", "tw", "th", "tyaw", "vx", "vy")
DIR_OFFSET = np.pi / 4  # OpenPCDet's dir_offset for two-bin direction classification


@dataclasses.dataclass(frozen=True)
class AnchorSpec:
    """Anchors on the head grid: ``(H, W)`` cells over ``x_range`` x ``y_range`` (m)."""

    bev_shape: tuple[int, int]          # H (y), W (x)
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    size: tuple[float, float, float]    # l, w, h (m)
    z_center: float
    rotations: tuple[float, ...] = (0.0, np.pi / 2)

    @property
    def per_cell(self) -> int:
        return len(self.rotations)

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @staticmethod
    def from_dict(d: dict) -> "AnchorSpec":
        return AnchorSpec(tuple(d["bev_shape"]), tuple(d["x_range"]), tuple(d["y_range"]), tuple(d["size"]),
                          float(d["z_center"]), tuple(d["rotations"]))

    def anchors(self) -> np.ndarray:
        """``(H, W, A, 7)`` anchor boxes, the order of the flattened head outputs."""
        h, w = self.bev_shape
        xs = self.x_range[0] + (np.arange(w) + 0.5) * (self.x_range[1] - self.x_range[0]) / w
        ys = self.y_range[0] + (np.arange(h) + 0.5) * (self.y_range[1] - self.y_range[0]) / h
        out = np.zeros((h, w, self.per_cell, 7))
        out[..., 0] = xs[None, :, None]
        out[..., 1] = ys[:, None, None]
        out[..., 2] = self.z_center
        out[..., 3:6] = self.size
        out[..., 6] = np.asarray(self.rotations)[None, None, :]
        return out


def encode(boxes: np.ndarray, velocities: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """Residual targets ``(N, 9)`` of boxes ``(N, 7)`` against their anchors ``(N, 7)``."""
    d = np.hypot(anchors[:, 3], anchors[:, 4])
    t = np.empty((len(boxes), 9))
    t[:, 0] = (boxes[:, 0] - anchors[:, 0]) / d
    t[:, 1] = (boxes[:, 1] - anchors[:, 1]) / d
    t[:, 2] = (boxes[:, 2] - anchors[:, 2]) / anchors[:, 5]
    t[:, 3:6] = np.log(boxes[:, 3:6] / anchors[:, 3:6])
    t[:, 6] = boxes[:, 6] - anchors[:, 6]
    t[:, 7:9] = velocities
    return t


def direction_bin(yaw: np.ndarray) -> np.ndarray:
    """Two-bin heading direction: 1 when the yaw, shifted by ``DIR_OFFSET``, lies in [pi, 2 pi)."""
    return (np.mod(np.asarray(yaw) - DIR_OFFSET, 2 * np.pi) >= np.pi).astype(np.int64)


def decode(deltas: np.ndarray, anchors: np.ndarray, dir_bins: np.ndarray | None = None):
    """Boxes ``(N, 7)`` and velocities ``(N, 2)`` from residuals ``(N, 9)`` and anchors ``(N, 7)``."""
    d = np.hypot(anchors[:, 3], anchors[:, 4])
    boxes = np.empty((len(deltas), 7))
    boxes[:, 0] = deltas[:, 0] * d + anchors[:, 0]
    boxes[:, 1] = deltas[:, 1] * d + anchors[:, 1]
    boxes[:, 2] = deltas[:, 2] * anchors[:, 5] + anchors[:, 2]
    boxes[:, 3:6] = np.exp(np.clip(deltas[:, 3:6], -5, 5)) * anchors[:, 3:6]
    yaw = deltas[:, 6] + anchors[:, 6]
    if dir_bins is not None:
        yaw = np.mod(yaw - DIR_OFFSET, np.pi) + DIR_OFFSET + np.pi * np.asarray(dir_bins)
    boxes[:, 6] = (yaw + np.pi) % (2 * np.pi) - np.pi
    return boxes, deltas[:, 7:9].astype(np.float64)


def rotated_nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float, max_out: int) -> np.ndarray:
    """Greedy NMS on rotated BEV IoU; returns kept indices, highest score first."""
    order = np.argsort(-scores, kind="stable")
    if len(order) == 0:
        return order
    iou = iou_bev(boxes[order], boxes[order])
    suppressed = np.zeros(len(order), dtype=bool)
    keep = []
    for i in range(len(order)):
        if suppressed[i]:
            continue
        keep.append(order[i])
        if len(keep) >= max_out:
            break
        suppressed |= iou[i] > iou_threshold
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
