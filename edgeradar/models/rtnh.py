"""RTNH-style voxel detector for tensor-derived points (after K-Radar's RTNH, Paek et al. 2022).

K-Radar's RTNH: 0.4 m voxels, 3 sparse-conv stages (64 / 128 / 256, strides 1 / 2 / 2),
each collapsed in height by a conv whose kernel spans Z, upsampled by transposed convs
and concatenated (768 channels) into an anchor head. Here the stages are **sparse** as
RTNH's (:mod:`.sparse`: gather-GEMM convolutions on the frame's active voxels, which export
to ONNX as Gather, ScatterND, NonZero and MatMul), with a strided first convolution in
every stage (stride 2 / 2 / 2, then a submanifold one) and smaller widths (16 / 32 / 64) so
it trains on a CPU. The cost of the 3-D stages follows the frame's occupied voxels, not the
grid; only the BEV maps after the height collapse (and the 2-D head) are dense.

Voxel features: mean of the encoded point features and of the point offsets to the voxel
centre, then a linear layer (RTNH-wide's "simplified PointNet").
"""

from __future__ import annotations

import dataclasses
import math

import torch
from torch import nn

from .._config import Interval, Triple, ValidatedConfig
from .detector import Detector
from .head import AnchorHead
from .sparse import (SparseConvBlock, SparseToBEV, SparseVolume, coords_of_padded, padded_index, padded_shape,
                     row_table)


@dataclasses.dataclass(frozen=True)
class RTNHConfig(ValidatedConfig):
    voxel_channels: int = 16
    channels: tuple[int, int, int] = (16, 32, 64)
    upsample_channels: int = 64

    _constraints = {"voxel_channels": Interval(1, 1024, integer=True), "channels": Triple(Interval(1, 1024, integer=True)),
                    "upsample_channels": Interval(1, 1024, integer=True)}


class RTNH(Detector):
    name = "rtnh"
    config_type = RTNHConfig
    revision = 2
    revision_note = "sparse 3-D convolutions; revision 1 ran dense Conv3d over the voxel grid"
    capacity_bound = ("its voxels are not capped by max_pillars, and the capacity frame fills one voxel layer, "
                      "fewer voxels than a real frame's")

    def __init__(self, config, features, stats, grid, roi):
        super().__init__(config, features, stats, grid, roi)
        self.ny, self.nx = self.bev_shape
        self.size = grid.pillar_size_m
        self.nz = 8 * math.ceil((roi.z_max_m - roi.z_min_m) / self.size / 8)  # 20 -> 24 for three stride-2 stages
        (x0, _), (y0, _) = grid.ranges(roi)
        self.register_buffer("origin", torch.tensor([x0, y0, roi.z_min_m], dtype=torch.float32))
        c_in = len(self.features) + 3
        self.voxel_fc = nn.Sequential(nn.Linear(c_in, config.voxel_channels), nn.ReLU())
        self.stages, self.to_bev, self.ups = nn.ModuleList(), nn.ModuleList(), nn.ModuleList()
        prev, z = config.voxel_channels, self.nz
        for i, c in enumerate(config.channels):
            self.stages.append(nn.Sequential(SparseConvBlock(prev, c, 2), SparseConvBlock(c, c, 1)))
            z = (z + 1) // 2
            self.to_bev.append(SparseToBEV(c, z))
            k = 2 ** i
            up = nn.Conv2d(c, config.upsample_channels, 1, bias=False) if k == 1 else \
                nn.ConvTranspose2d(c, config.upsample_channels, k, stride=k, bias=False)
            self.ups.append(nn.Sequential(up, nn.BatchNorm2d(config.upsample_channels), nn.ReLU()))
            prev = c
        self.anchor_spec = self.make_anchor_spec()
        self.head = AnchorHead(3 * config.upsample_channels, self.anchor_spec.per_cell)

    def encode(self, points, mask):
        """One frame -> (its occupied voxels as a :class:`SparseVolume`, dropped (2,) zeros)."""
        xyz = points[:, :3]
        idx = torch.floor((xyz - self.origin) / self.size).to(torch.int64)
        inside = mask & (idx[:, 0] >= 0) & (idx[:, 0] < self.nx) & (idx[:, 1] >= 0) & (idx[:, 1] < self.ny) \
            & (idx[:, 2] >= 0) & (idx[:, 2] < self.nz)
        shape = (1, self.nz, self.ny, self.nx)
        zyx = torch.stack([torch.zeros_like(idx[:, 0]), idx[:, 2], idx[:, 1], idx[:, 0]], dim=1)
        # voxels are numbered in the padded grid the convolutions look neighbours up in; points
        # outside the grid go to its first cell, a padding cell (never active: they weigh 0)
        cell = torch.where(inside, padded_index(zyx, shape), torch.zeros_like(idx[:, 0]))
        num = torch.zeros(math.prod(padded_shape(shape))).index_add(0, cell, inside.to(xyz.dtype))
        occupied = torch.nonzero(num > 0)[:, 0]                                           # (V,) ascending
        # row + 1 of each occupied voxel (0: empty): one table over the grid, the only grid-sized
        # work besides the counts; it is also the volume's look-up table for the first convolution
        rows = row_table(occupied, num.shape[0])
        centre = (idx.to(xyz.dtype) + 0.5) * self.size + self.origin
        feats = torch.cat([self.encoder(points), xyz - centre], dim=1) * inside.unsqueeze(1).to(xyz.dtype)
        sums = torch.zeros(occupied.shape[0] + 1, feats.shape[1]).index_add(0, rows[cell], feats)
        mean = sums[1:] / num[occupied].unsqueeze(1)
        volume = SparseVolume(coords_of_padded(occupied, shape), self.voxel_fc(mean), shape, rows)
        return volume, torch.zeros(2, dtype=torch.int64)

    def batch_canvases(self, volumes):
        """Frames' voxels -> one volume, each frame's batch index in the first coordinate."""
        if len(volumes) == 1:
            return volumes[0]
        coords = torch.cat([torch.cat([torch.full_like(v.coords[:, :1], b), v.coords[:, 1:]], dim=1)
                            for b, v in enumerate(volumes)])
        _, nz, ny, nx = volumes[0].shape
        return SparseVolume(coords, torch.cat([v.feats for v in volumes]), (len(volumes), nz, ny, nx))

    def head_maps(self, volume):
        outs = []
        for stage, to_bev, up in zip(self.stages, self.to_bev, self.ups):
            volume = stage(volume)
            outs.append(up(to_bev(volume)))
        return self.head(torch.cat(outs, dim=1))
