"""Pillars: exportable pillarization, the pillar feature net and the scatter to BEV.

Pillarization is part of every pillar detector's forward, so one graph goes from points
to head maps. With capacities (``GridConfig``) and plain ops (scatter-add, NonZero,
cumulative sum, argsort, scatter, gather):

1. cell of each point: ``iy * W + ix`` on the BEV grid; masked or out-of-grid points go
   to a bin past the last cell;
2. non-empty cells numbered in cell order (cumulative sum of the occupancy): the pillar
   slot; cells past ``max_pillars`` are dropped;
3. each point's rank inside its pillar, in input order (stable sort by cell); points past
   ``max_points_per_pillar`` are dropped;
4. the (P, max_points, C) table, its point mask, and each pillar's cell, where P is the
   number of pillars the frame really has (at most ``max_pillars``): the occupied cells
   come from a NonZero, so the pillar feature net, the attention and the scatter cost
   what the frame holds, not the capacity (``docs/models.md``). Every row of the table
   is a real pillar; only points inside a pillar are padded (``mask``). The table is one
   gather of whole rows: ``source`` names the point in each of the P x max_points slots
   (M, an appended zero row, for a padding slot), scattered once from the kept points'
   slots.

Dropped points and pillars are counted (``PillarTable.dropped_points`` /
``dropped_pillars``); the Python API and the runtime report them.

Point decoration (PointPillars): raw features plus the offset to the mean of the pillar's
points (3) and to the pillar centre (3).
"""

from __future__ import annotations

import dataclasses

import torch

from ..geometry import PAPER_ROI, Roi
from ..preprocess.graph_ops import take
from .grid import GridConfig


@dataclasses.dataclass
class PillarTable:
    """One frame's pillars: P real pillars (at most ``max_pillars``), N point slots each.

    Per-point work runs on the M input points (``points``); :meth:`gather` lays any
    per-point values out by pillar, (P, N, K), zeros in the padding slots.
    """

    points: torch.Tensor          # (M, C) decorated point features (0 for dropped points)
    source: torch.Tensor          # (P*N,) int64 point in each slot of the flat table (M: padding)
    mask: torch.Tensor            # (P, N) bool: the slot holds a point
    cell: torch.Tensor            # (P,) int64 BEV cell of each pillar, ascending
    dropped_points: torch.Tensor  # () int64
    dropped_pillars: torch.Tensor  # () int64

    def gather(self, values: torch.Tensor) -> torch.Tensor:
        """(M, K) per-point values -> (P, N, K) by pillar and rank (0 for padding)."""
        p, n = self.mask.shape
        # one gather of whole rows (the padding slots read an appended zero row): a scatter of the
        # rows into a zeroed table cost 3 passes over it (docs/models.md)
        padded = torch.cat([values, values.new_zeros(1, values.shape[1])])
        return take(padded, self.source).reshape(p, n, values.shape[1])

    @property
    def features(self) -> torch.Tensor:
        """(P, N, C) decorated point features by pillar."""
        return self.gather(self.points)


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
        # the frame's pillars: occupied cells in cell order, at most max_pillars (P is the graph's
        # NonZero count, so everything below costs what the frame holds, not the capacity)
        pillar_cell = torch.nonzero(occupied)[:self.p_max, 0]                            # (P,)
        p = pillar_cell.shape[0]
        n_pillars = occupied.sum()
        n_kept = torch.clamp(n_pillars, max=self.p_max)                                  # P, as a tensor
        slot_of_cell = torch.cumsum(occupied.to(torch.int64), 0) - 1                     # (cells,)
        slot = torch.cat([slot_of_cell, n_kept.reshape(1)])[cell]
        slot = torch.where(slot < n_kept, slot, n_kept)                                  # P: dropped
        # rank of each point in its cell, in input order
        point = torch.arange(m, dtype=torch.int64)
        order = torch.argsort(cell * (m + 1) + point)                                    # stable by construction
        starts = torch.cumsum(counts, 0) - counts
        rank_sorted = point - starts[cell[order]]
        rank = torch.zeros(m, dtype=torch.int64).scatter(0, order, rank_sorted)
        kept = (slot < n_kept) & (rank < self.n_max)
        # each point's slot in the flat (P*N) table; a dropped point gets its own slot past the
        # table (P*N + its index), so the scatter below never writes one index twice
        row = torch.where(kept, slot * self.n_max + rank, p * self.n_max + point)
        # decoration: offsets to the pillar's mean point and to its centre
        w = kept.to(xyz.dtype).unsqueeze(1)
        sums = torch.zeros(p + 1, 3).index_add(0, slot, xyz * w)
        num = torch.zeros(p + 1).index_add(0, slot, kept.to(xyz.dtype))
        mean = sums / torch.clamp(num, min=1.0).unsqueeze(1)
        centre = torch.stack([(ix.to(xyz.dtype) + 0.5) * self.size + self.origin[0],
                              (iy.to(xyz.dtype) + 0.5) * self.size + self.origin[1],
                              torch.full_like(xyz[:, 2], self.z_center)], dim=1)
        decorated = torch.cat([feats, xyz - mean[slot], xyz - centre], dim=1) * w
        source = torch.full((p * self.n_max + m,), m, dtype=torch.int64).scatter(0, row, point)[:p * self.n_max]
        return PillarTable(
            points=decorated, source=source,
            mask=(source < m).reshape(p, self.n_max), cell=pillar_cell,
            dropped_points=(inside & ~kept).sum(),
            dropped_pillars=n_pillars - n_kept,
        )


class PFNLayer(torch.nn.Module):
    """PointPillars' pillar feature net layer: Linear (no bias) -> BN -> ReLU -> max over points.

    The linear map, norm and ReLU are per point, so they run on the frame's M points and only
    their outputs are laid out by pillar for the max (ReLU output >= 0: the zeros of the
    padding slots are neutral for it).
    """

    def __init__(self, c_in: int, c_out: int):
        super().__init__()
        self.linear = torch.nn.Linear(c_in, c_out, bias=False)
        self.norm = torch.nn.BatchNorm1d(c_out, eps=1e-3, momentum=0.1)

    def point_features(self, x: torch.Tensor) -> torch.Tensor:
        """(M, C_in) points -> (M, C_out): on the frame's points, whose count is the graph's input size."""
        y = self.linear(x)
        if self.training and len(y) < 2:  # batch statistics need 2+ points; a frame without them trains nothing here
            return torch.relu(y)
        return torch.relu(self.norm(y))

    def forward(self, table: PillarTable) -> torch.Tensor:
        """(P, C_out) pillar features."""
        return table.gather(self.point_features(table.points)).max(dim=1).values


def scatter_to_bev(pillar_features: torch.Tensor, cell: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
    """(P, C) pillar features to a (C, H, W) canvas at their (distinct) cells."""
    h, w = shape
    c = pillar_features.shape[1]
    canvas = torch.zeros(h * w, c).index_put((cell,), pillar_features)
    return canvas.transpose(0, 1).reshape(c, h, w)
