"""Pillars: exportable pillarization, the pillar feature net and the scatter to BEV.

Pillarization is part of every pillar detector's forward, so one graph goes from points
to head maps. With fixed capacities (``GridConfig``) and plain ops (scatter-add,
cumulative sum, argsort, ScatterND):

1. cell of each point: ``iy * W + ix`` on the BEV grid; masked or out-of-grid points go
   to a bin past the last cell;
2. non-empty cells numbered in cell order (cumulative sum of the occupancy): the pillar
   slot; cells past ``max_pillars`` are dropped;
3. each point's rank inside its pillar, in input order (stable sort by cell); points past
   ``max_points_per_pillar`` are dropped;
4. the (max_pillars, max_points, C) table, its point mask, and each pillar's cell.

Dropped points and pillars are counted (``PillarTable.dropped_points`` /
``dropped_pillars``); the Python API and the runtime report them.

Point decoration (PointPillars): raw features plus the offset to the mean of the pillar's
points (3) and to the pillar centre (3).
"""

from __future__ import annotations

import dataclasses

import torch

from ..geometry import PAPER_ROI, Roi
from .grid import GridConfig


@dataclasses.dataclass
class PillarTable:
    features: torch.Tensor        # (P, N, C) decorated point features (0 for padding)
    mask: torch.Tensor            # (P, N) bool
    cell: torch.Tensor            # (P,) int64 BEV cell of each pillar (H*W for empty slots)
    valid: torch.Tensor           # (P,) bool
    point_slot: torch.Tensor      # (M,) int64 pillar slot of each input point (P for dropped)
    point_kept: torch.Tensor      # (M,) bool
    dropped_points: torch.Tensor  # () int64
    dropped_pillars: torch.Tensor  # () int64


class Pillarizer(torch.nn.Module):
    """Points (M, 3) xyz + (M, C) features + (M,) mask -> :class:`PillarTable`."""

    def __init__(self, grid: GridConfig, roi: Roi = PAPER_ROI):
        super().__init__()
        self.ny, self.nx = grid.shape(roi)
        (x0, _), (y0, _) = grid.ranges(roi)
        self.size = grid.pillar_size_m
        self.cells = self.nx * self.ny
        self.p_max, self.n_max = grid.max_pillars, grid.max_points_per_pillar
        self.register_buffer("origin", torch.tensor([x0, y0], dtype=torch.float32))
        self.z_center = 0.5 * (roi.z_min_m + roi.z_max_m)

    def forward(self, xyz: torch.Tensor, feats: torch.Tensor, mask: torch.Tensor) -> PillarTable:
        m = xyz.shape[0]
        ij = torch.floor((xyz[:, :2] - self.origin) / self.size).to(torch.int64)
        ix, iy = ij[:, 0], ij[:, 1]
        inside = mask & (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        cell = torch.where(inside, iy * self.nx + ix, torch.full_like(ix, self.cells))
        counts = torch.zeros(self.cells + 1, dtype=torch.int64).scatter_add(0, cell, torch.ones_like(cell))
        occupied = counts[:self.cells] > 0
        slot_of_cell = torch.cumsum(occupied.to(torch.int64), 0) - 1                     # (cells,)
        n_pillars = occupied.sum()
        slot_of_cell = torch.cat([slot_of_cell, torch.full((1,), self.p_max, dtype=torch.int64)])
        slot = slot_of_cell[cell]
        slot = torch.where(inside & (slot < self.p_max), slot, torch.full_like(slot, self.p_max))
        # rank of each point in its cell, in input order
        order = torch.argsort(cell * (m + 1) + torch.arange(m, dtype=torch.int64))       # stable by construction
        starts = torch.cumsum(counts, 0) - counts
        rank_sorted = torch.arange(m, dtype=torch.int64) - starts[cell[order]]
        rank = torch.zeros(m, dtype=torch.int64).scatter(0, order, rank_sorted)
        kept = (slot < self.p_max) & (rank < self.n_max)
        flat = torch.where(kept, slot * self.n_max + rank, torch.full_like(slot, self.p_max * self.n_max))
        # decoration: offsets to the pillar's mean point and to its centre
        w = kept.to(xyz.dtype).unsqueeze(1)
        sums = torch.zeros(self.p_max + 1, 3).index_add(0, slot, xyz * w)
        num = torch.zeros(self.p_max + 1).index_add(0, slot, kept.to(xyz.dtype))
        mean = sums / torch.clamp(num, min=1.0).unsqueeze(1)
        centre = torch.stack([(ix.to(xyz.dtype) + 0.5) * self.size + self.origin[0],
                              (iy.to(xyz.dtype) + 0.5) * self.size + self.origin[1],
                              torch.full_like(xyz[:, 2], self.z_center)], dim=1)
        decorated = torch.cat([feats, xyz - mean[slot], xyz - centre], dim=1) * w
        c = decorated.shape[1]
        table = torch.zeros(self.p_max * self.n_max + 1, c).index_put((flat,), decorated)
        tmask = torch.zeros(self.p_max * self.n_max + 1, dtype=torch.bool).index_put((flat,), kept)
        pillar_cell = torch.full((self.p_max + 1,), self.cells, dtype=torch.int64).index_put((slot,), cell)
        valid = torch.arange(self.p_max) < n_pillars
        return PillarTable(
            features=table[:-1].reshape(self.p_max, self.n_max, c),
            mask=tmask[:-1].reshape(self.p_max, self.n_max),
            cell=torch.where(valid, pillar_cell[:-1], torch.full_like(pillar_cell[:-1], self.cells)),
            valid=valid, point_slot=slot, point_kept=kept,
            dropped_points=(inside & ~kept).sum(),
            dropped_pillars=torch.clamp(n_pillars - self.p_max, min=0),
        )


class PFNLayer(torch.nn.Module):
    """PointPillars' pillar feature net layer: Linear (no bias) -> BN -> ReLU -> max over points."""

    def __init__(self, c_in: int, c_out: int):
        super().__init__()
        self.linear = torch.nn.Linear(c_in, c_out, bias=False)
        self.norm = torch.nn.BatchNorm1d(c_out, eps=1e-3, momentum=0.1)

    def point_features(self, x: torch.Tensor) -> torch.Tensor:
        p, n, _ = x.shape
        y = self.linear(x)
        y = self.norm(y.reshape(p * n, -1)).reshape(p, n, -1)
        return torch.relu(y)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        y = self.point_features(x)
        y = torch.where(mask.unsqueeze(2), y, torch.zeros_like(y))  # ReLU output >= 0: 0 is neutral for max
        return y.max(dim=1).values


def scatter_to_bev(pillar_features: torch.Tensor, cell: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
    """(P, C) pillar features to a (C, H, W) canvas at their cells (empty slots to a dropped column)."""
    h, w = shape
    c = pillar_features.shape[1]
    canvas = torch.zeros(h * w + 1, c).index_put((cell,), pillar_features)
    return canvas[:-1].transpose(0, 1).reshape(c, h, w)
