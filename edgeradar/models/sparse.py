"""Sparse 3-D convolution as gathers and one matrix product, so it exports to ONNX.

onnxruntime has no sparse convolution, and a dense ``Conv3d`` over the voxel grid costs the
grid, not the frame. Here a volume holds only its active sites, coordinates ``(V, 4)``
(batch, z, y, x) and features ``(V, C)``, and a 3 x 3 x 3 convolution is the gather-GEMM
of spconv (SECOND, Yan et al. 2018; submanifold convolutions, Graham et al. 2018):

1. output sites: a *submanifold* convolution (stride 1) keeps the input's sites; a *strided*
   one makes active every output whose 3 x 3 x 3 window holds an active input;
2. a look-up table over the input grid padded by one cell, one integer per cell, gives each
   site's row;
3. each output site gathers its 27 neighbours' rows (a zero row where a neighbour is empty)
   into ``(V_out, 27 C_in)`` and multiplies by the kernel laid out as ``(27 C_in, C_out)``.

At every active output site the result equals a dense ``Conv3d`` (no bias) over the volume
with zeros at empty sites; empty sites stay empty (zero), where a dense ``Conv3d -> BN ->
ReLU`` would fill them with ReLU(BN(0)). :func:`dense_reference` is that definition in dense
form, and the tests hold the two together. Only the look-up table (one int64 per cell) and
the occupancy a strided convolution pools from it (one float per cell) cost the grid.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import torch
import torch.nn.functional as F
from torch import nn


@dataclasses.dataclass
class SparseVolume:
    """Active sites of a (B, Z, Y, X) voxel volume: distinct coordinates, in ascending linear order."""

    coords: torch.Tensor             # (V, 4) int64: batch, z, y, x
    feats: torch.Tensor              # (V, C)
    shape: tuple[int, int, int, int]  # (B, Z, Y, X)

    _rows: torch.Tensor | None = dataclasses.field(default=None, repr=False)

    def linear(self) -> torch.Tensor:
        return linear_index(self.coords, self.shape)

    def with_feats(self, feats: torch.Tensor) -> "SparseVolume":
        """The same sites (and their look-up table) with new features."""
        return SparseVolume(self.coords, feats, self.shape, self._rows)

    def rows(self) -> torch.Tensor:
        """Row + 1 of every active cell of the padded grid, 0 for empty and padding cells; built once
        per set of sites, then read by the submanifold convolution on them and the strided one after."""
        if self._rows is None:
            self._rows = row_table(padded_index(self.coords, self.shape), math.prod(padded_shape(self.shape)))
        return self._rows

    def dense(self) -> torch.Tensor:
        """(B, C, Z, Y, X), zeros at empty sites (for references and tests)."""
        b, nz, ny, nx = self.shape
        c = self.feats.shape[1]
        grid = torch.zeros(b * nz * ny * nx, c, dtype=self.feats.dtype).index_put((self.linear(),), self.feats)
        return grid.reshape(b, nz, ny, nx, c).permute(0, 4, 1, 2, 3)


def row_table(cells: torch.Tensor, size: int) -> torch.Tensor:
    """(size,) int64: row + 1 of each of the distinct ``cells`` (V,), 0 elsewhere."""
    return torch.zeros(size, dtype=torch.int64).index_put(
        (cells,), torch.arange(cells.shape[0], dtype=torch.int64) + 1)


def linear_index(coords: torch.Tensor, shape) -> torch.Tensor:
    """(V, 4) (b, z, y, x) -> (V,) row-major index into (B, Z, Y, X)."""
    _, nz, ny, nx = shape
    return ((coords[:, 0] * nz + coords[:, 1]) * ny + coords[:, 2]) * nx + coords[:, 3]


def coords_of(linear: torch.Tensor, shape) -> torch.Tensor:
    """Inverse of :func:`linear_index`: (V,) -> (V, 4) (b, z, y, x)."""
    _, nz, ny, nx = shape
    return torch.stack([linear // (nx * ny * nz), (linear // (nx * ny)) % nz, (linear // nx) % ny, linear % nx], dim=1)


# Neighbours are found in a copy of the grid padded by one cell on each side, where the 27
# neighbours of any cell are fixed offsets of its index and never wrap to another row: one
# add per neighbour, no bounds checks. Padding cells are never active.
def padded_shape(shape) -> tuple[int, int, int, int]:
    b, nz, ny, nx = shape
    return (b, nz + 2, ny + 2, nx + 2)


def padded_index(coords: torch.Tensor, shape) -> torch.Tensor:
    """(V, 4) (b, z, y, x) -> (V,) index into the padded grid (ascending where the plain index is)."""
    return linear_index(coords + torch.tensor([0, 1, 1, 1], dtype=torch.int64), padded_shape(shape))


def coords_of_padded(padded: torch.Tensor, shape) -> torch.Tensor:
    """Inverse of :func:`padded_index`."""
    return coords_of(padded, padded_shape(shape)) - torch.tensor([0, 1, 1, 1], dtype=torch.int64)


def _neighbour_offsets(shape) -> torch.Tensor:
    """(27,) padded-index offsets of the 3 x 3 x 3 window, in Conv3d's weight order (kz, ky, kx)."""
    _, _, ny, nx = shape
    return torch.tensor([dz * (ny + 2) * (nx + 2) + dy * (nx + 2) + dx
                         for dz, dy, dx in itertools.product((-1, 0, 1), repeat=3)], dtype=torch.int64)


def strided_shape(shape, stride: int) -> tuple[int, int, int, int]:
    """Output shape of a 3 x 3 x 3, padding 1 convolution at ``stride``."""
    b, *dims = shape
    return (b, *((n - 1) // stride + 1 for n in dims))


def strided_sites(volume: SparseVolume, stride: int) -> SparseVolume:
    """The output sites (no features) of a 3 x 3 x 3, padding 1 convolution at ``stride``: the
    outputs whose window holds an active input, a max-pool of the occupancy of the padded grid
    (its look-up table, so nothing else is laid out over the grid)."""
    occupancy = (volume.rows() > 0).to(torch.float32).reshape(volume.shape[0], 1, *padded_shape(volume.shape)[1:])
    reached = F.max_pool3d(occupancy, 3, stride=stride)  # the padded grid's border is the padding
    out_shape = strided_shape(volume.shape, stride)
    sites = torch.nonzero(reached.reshape(-1) > 0)[:, 0]                             # ascending: the order holds
    return SparseVolume(coords_of(sites, out_shape), volume.feats[:0], out_shape)


def kernel_matrix(weight: torch.Tensor) -> torch.Tensor:
    """A ``Conv3d`` kernel (C_out, C_in, 3, 3, 3) as the (27 C_in, C_out) matrix of the gathered rows."""
    c_out, c_in = weight.shape[:2]
    return weight.permute(2, 3, 4, 1, 0).reshape(27 * c_in, c_out)


def sparse_conv3d(volume: SparseVolume, kernel: torch.Tensor, out: SparseVolume, stride: int) -> torch.Tensor:
    """(V_out, C_out) = the 3 x 3 x 3, padding 1 convolution (no bias) of ``volume`` at ``out``'s sites.

    ``kernel``: :func:`kernel_matrix` of a ``Conv3d`` weight. Output o reads inputs o * stride - 1 + k.
    """
    c_in = volume.feats.shape[1]
    scale = torch.tensor([1, stride, stride, stride], dtype=torch.int64)
    centre = padded_index(out.coords * scale, volume.shape)                           # input cell o * stride
    neighbours = (centre.unsqueeze(1) + _neighbour_offsets(volume.shape)).reshape(-1)  # (V_out * 27,)
    features = torch.cat([torch.zeros(1, c_in, dtype=volume.feats.dtype), volume.feats])
    table = torch.index_select(features, 0, torch.index_select(volume.rows(), 0, neighbours))  # (V_out * 27, C_in)
    return table.reshape(-1, 27 * c_in) @ kernel


class SparseConvBlock(nn.Module):
    """Conv3d (3 x 3 x 3, no bias) -> BatchNorm over the active sites -> ReLU.

    ``stride`` 1 is submanifold (sites kept), ``stride`` > 1 strided (sites grow, then shrink
    by the stride). The kernel is an ``nn.Conv3d``'s, so sizes and checkpoints read as one.
    """

    def __init__(self, c_in: int, c_out: int, stride: int):
        super().__init__()
        self.stride = stride
        self.conv = nn.Conv3d(c_in, c_out, 3, stride=stride, padding=1, bias=False)
        self.norm = nn.BatchNorm1d(c_out)

    def forward(self, volume: SparseVolume) -> SparseVolume:
        out = volume if self.stride == 1 else strided_sites(volume, self.stride)
        y = sparse_conv3d(volume, kernel_matrix(self.conv.weight), out, self.stride)
        return out.with_feats(torch.relu(norm_sites(self.norm, y)))


def norm_sites(norm: nn.BatchNorm1d, y: torch.Tensor) -> torch.Tensor:
    """BatchNorm over the (V, C) active sites: batch statistics in training (the running ones for
    a batch of one site, which has none), the per-channel scale and shift at inference.

    At inference this is not a BatchNormalization node, whose size checks a frame without
    voxels would trip. Nor is the scale folded into the kernel: the exporter folds constants
    only up to 8,192 values, so kernel * scale would stay in the graph as a product and hide
    the weight from the profiler's ONNX counter, which knows ``(x @ W) * scale + shift``.
    """
    if norm.training and y.shape[0] > 1:
        return norm(y)
    scale = norm.weight * torch.rsqrt(norm.running_var + norm.eps)
    return y * scale + (norm.bias - norm.running_mean * scale)


class SparseToBEV(nn.Module):
    """Collapse Z as RTNH does: a ``Conv3d`` whose kernel spans the volume's height, on the
    active BEV columns (those with an active site), then BatchNorm over those columns and ReLU;
    the dense (B, C, Y, X) map has zeros at the other cells (spconv's ``.dense()``).

    Each active column lays its sites out as (Z*C) values, zeros at its empty heights, so the
    collapse is one matrix product over the frame's columns, not over the grid.
    """

    def __init__(self, channels: int, nz: int):
        super().__init__()
        self.nz = nz
        self.conv = nn.Conv3d(channels, channels, (nz, 1, 1), bias=False)
        self.norm = nn.BatchNorm1d(channels)

    def forward(self, volume: SparseVolume) -> torch.Tensor:
        b, nz, ny, nx = volume.shape
        if nz != self.nz:
            raise ValueError(f"SparseToBEV spans {self.nz} heights; the volume has {nz}")
        c = volume.feats.shape[1]
        c_out = self.conv.weight.shape[0]
        cells = b * ny * nx
        column = (volume.coords[:, 0] * ny + volume.coords[:, 2]) * nx + volume.coords[:, 3]   # (V,)
        active = torch.nonzero(torch.zeros(cells, dtype=torch.bool).index_put(
            (column,), torch.ones_like(column, dtype=torch.bool)))[:, 0]                       # (A,) ascending
        stacked = torch.zeros(active.shape[0] + 1, nz, c, dtype=volume.feats.dtype).index_put(
            (row_table(active, cells)[column], volume.coords[:, 1]), volume.feats)[1:]          # (A, Z, C)
        kernel = self.conv.weight.reshape(c_out, c, nz).permute(2, 1, 0).reshape(nz * c, c_out)
        y = torch.relu(norm_sites(self.norm, stacked.reshape(-1, nz * c) @ kernel))            # (A, C_out)
        maps = torch.zeros(cells, c_out, dtype=y.dtype).index_put((active,), y)
        return maps.reshape(b, ny, nx, c_out).permute(0, 3, 1, 2)


def dense_reference(volume: SparseVolume, blocks, to_bev: SparseToBEV) -> tuple[torch.Tensor, ...]:
    """The same network in dense form (eval mode): ``F.conv3d`` over the zero-filled volume, torch's
    batch norm with the running statistics, ReLU, then zeros outside the active mask (a strided
    block's mask: any active input in the window, a 3 x 3 x 3 max-pool). Returns (BEV map, the last
    block's dense features, its mask)."""
    x = volume.dense()
    mask = (torch.zeros_like(x[:, :1]).index_put(
        (volume.coords[:, 0], torch.zeros_like(volume.coords[:, 0]), *volume.coords[:, 1:].unbind(1)),
        torch.ones(len(volume.coords))) > 0).to(x.dtype)
    for block in blocks:
        if block.stride != 1:
            mask = F.max_pool3d(mask, 3, stride=block.stride, padding=1)
        x = torch.relu(_running_norm(block.norm, F.conv3d(x, block.conv.weight, stride=block.stride, padding=1)))
        x = x * mask
    bev = _running_norm(to_bev.norm, F.conv3d(x, to_bev.conv.weight).squeeze(2))
    columns = mask.amax(dim=2)  # (B, 1, Y, X): a column with an active site
    return torch.relu(bev) * columns, x, mask


def _running_norm(norm: torch.nn.modules.batchnorm._BatchNorm, y: torch.Tensor) -> torch.Tensor:
    return F.batch_norm(y, norm.running_mean, norm.running_var, norm.weight, norm.bias, False, 0.0, norm.eps)
