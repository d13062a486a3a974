"""The detector template: a list of stages, as OpenPCDet's ``Detector3DTemplate``.

Every detector is ``features -> pillar (or voxel) encoder -> BEV canvas -> backbone -> anchor
head``. Subclasses provide the encoder (``encode``: one frame's points to a canvas) and
declare their config; the template provides the batched training forward and the
single-frame export forward::

    forward(points (M, C) float32, mask (M,) bool) -> cls_logits (A, H', W'),
                                                      box_deltas (A*9, H', W'),
                                                      dir_logits (A*2, H', W'),
                                                      dropped (2,) int64  [points, pillars]
"""

from __future__ import annotations


import torch
from torch import nn

from edgeradar_runtime.bundle_format import AnchorSpec

from ..geometry import PAPER_ROI
from .backbone import BEVBackbone
from .features import FeatureEncoder
from .grid import GridConfig
from .head import SEDAN_ANCHOR, SEDAN_Z, AnchorHead


class Detector(nn.Module):
    """Base class; ``config`` is the model's frozen config dataclass."""

    name = "detector"
    # the architecture's revision: a change that makes earlier weights meaningless raises it, and
    # checkpoints and experiment caches record it (a checkpoint of another revision is refused)
    revision = 1
    revision_note = "the first"
    # why max_pillars x max_points_per_pillar does not bound the graph's cost, or None where it does
    # (the profiler's capacity count says so)
    capacity_bound: str | None = None

    def __init__(self, config, features: tuple[str, ...], stats: dict | None, grid: GridConfig, roi=PAPER_ROI):
        super().__init__()
        self.config = config
        self.features = tuple(features)
        self.grid = grid
        self.roi = roi
        self.encoder = FeatureEncoder(self.features, stats)
        self.bev_shape = grid.shape(roi)

    # subclasses: build self.bev_channels, self.backbone, self.head via _finish
    def _finish(self, bev_channels: int, channels, layers, upsample: int) -> None:
        self.backbone = BEVBackbone(bev_channels, channels, layers, upsample)
        self.anchor_spec = self.make_anchor_spec()
        self.head = AnchorHead(self.backbone.out_channels, self.anchor_spec.per_cell)

    def make_anchor_spec(self) -> AnchorSpec:
        h, w = self.bev_shape
        (x0, x1), (y0, y1) = self.grid.ranges(self.roi)
        return AnchorSpec((h // 2, w // 2), (x0, x1), (y0, y1), SEDAN_ANCHOR, SEDAN_Z)

    def encode(self, points: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One frame -> (canvas (C, H, W), dropped (2,) int64)."""
        raise NotImplementedError

    def batch_canvases(self, canvases: list) -> torch.Tensor:
        """Frames' encodings -> the head's batched input (dense canvases: a stack)."""
        return torch.stack(canvases)

    def head_maps(self, canvas: torch.Tensor):
        return self.head(self.backbone(canvas))

    def forward(self, points: torch.Tensor, mask: torch.Tensor):
        canvas, dropped = self.encode(points, mask)
        cls, box, direction = self.head_maps(self.batch_canvases([canvas]))
        return cls[0], box[0], direction[0], dropped

    def forward_batch(self, points: list[torch.Tensor], masks: list[torch.Tensor]):
        """Training forward over a list of frames; ``last_dropped`` keeps (points, pillars) dropped."""
        encoded = [self.encode(p, m) for p, m in zip(points, masks)]
        self.last_dropped = torch.stack([d for _, d in encoded]).sum(0).detach()
        return self.head_maps(self.batch_canvases([c for c, _ in encoded]))

    def describe(self) -> dict:
        return {"name": self.name, "revision": self.revision, "config": self.config.to_dict(),
                "features": list(self.features),
                "grid": self.grid.to_dict(), "bev_shape": list(self.bev_shape),
                "anchors": self.anchor_spec.to_dict()}
