"""MF-KDE: multi-frame alignment plus a kernel-density feature per point (paper section III-B).

After alignment (:mod:`.align`), every point i gets::

    rho_i = 1 / (N (2 pi)^(3/2) h^3) * sum_j exp(-|p_i - p_j|^2 / (2 h^2))      over |p_i - p_j| <= 3h

with N the number of aligned points, j over all of them (i included), distances in
x, y, z and ``h`` the bandwidth in metres. Without the truncation this is
scikit-learn's Gaussian ``KernelDensity(bandwidth=h).score_samples`` (exp of it) on the
aligned cloud; the 3h cut drops kernel values below exp(-4.5) = 1.1 % of the peak.
The point feature vector is the paper's eq. (5): ``[x, y, z, v, r, rho]`` (+ ``dt``).

Two forms:

- reference: a k-d tree (``scipy.spatial.cKDTree.sparse_distance_matrix``, radius 3h),
  O(M log M + M K) for M points with K neighbours on average;
- graph (:class:`GridKDE`): exact neighbour pairs from a grid of 3h cubes and a sort,
  with a data-dependent pair count: plain ONNX ops, no tree, no capacity to outgrow.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch
from scipy.spatial import cKDTree

from .._config import ValidatedConfig, positive
from .align import ALIGNED_FRAMES, FRAME_COUNT
from ..errors import ConfigError
from ..geometry import PAPER_ROI, Roi
from .graph_ops import take

KDE_CUTOFF_SIGMAS = 3.0
DEFAULT_BANDWIDTH_M = 0.5  # chosen by measurement: docs/point_preprocessing.md
KDE_SUBDIVISIONS = 2  # GridKDE's cubes per 3h, chosen by measurement: docs/point_preprocessing.md


@dataclasses.dataclass(frozen=True)
class MFKDEConfig(ValidatedConfig):
    """MF-KDE.

    Parameters
    ----------
    frames : int, default=5
        Frames aligned (the paper aligns 5).
    bandwidth_m : float, default=0.5
        Kernel bandwidth h in metres (chosen by measurement, docs/point_preprocessing.md).
    """

    frames: int = ALIGNED_FRAMES
    bandwidth_m: float = DEFAULT_BANDWIDTH_M

    _constraints = {
        "frames": FRAME_COUNT,
        "bandwidth_m": positive(),
    }


def kde_normaliser(n: int, h: float) -> float:
    return 1.0 / (n * (2 * math.pi) ** 1.5 * h ** 3)


def kde_density(xyz: np.ndarray, bandwidth_m: float, cutoff_sigmas: float = KDE_CUTOFF_SIGMAS) -> np.ndarray:
    """Reference density of every point among ``xyz`` ((M, 3), metres)."""
    if bandwidth_m <= 0 or not np.isfinite(bandwidth_m):
        raise ConfigError(f"kde_density.bandwidth_m: expected a number > 0, got {bandwidth_m!r}")
    xyz = np.asarray(xyz, dtype=np.float64)
    n = len(xyz)
    if n == 0:
        return np.zeros(0)
    tree = cKDTree(xyz)
    pairs = tree.sparse_distance_matrix(tree, cutoff_sigmas * bandwidth_m, output_type="ndarray")
    # the 'ndarray' output holds (i, j, distance) with self-pairs (distance 0) included
    weights = np.exp(-0.5 * (pairs["v"] / bandwidth_m) ** 2)
    sums = np.bincount(pairs["i"], weights=weights, minlength=n)
    return sums * kde_normaliser(n, bandwidth_m)


class GridKDE(torch.nn.Module):
    """Exportable truncated Gaussian KDE over a fixed-size, masked point set.

    Exact neighbour pairs without a tree, in five steps that export to plain ONNX ops:

    1. cut the ROI into cubes of side 3h / s (``subdivisions`` s, plus s padding cubes per
       side), so every neighbour within 3h of a point lies within s cubes of its own along
       each axis; number the cubes with z fastest, so each (x, y) column of 2s + 1 cubes is
       one contiguous run;
    2. sort the points by cube (padding points go to a bin after the last cube) and
       count points per cube (scatter-add, cumulative sum: the start of every cube in
       sorted order);
    3. for each point take its own column's run and the "forward" columns' runs
       (dx > 0, or dx = 0 and dy > 0, for |dx|, |dy| <= s); the other columns are some
       other point's forward columns, so every pair of points in different columns is
       met exactly once;
    4. enumerate the candidate pairs of all runs (a data-dependent count: a range,
       and a scatter + cumulative sum that maps each pair to its run);
    5. weight each pair ``exp(-d^2 / 2h^2)`` if ``d <= 3h`` and add it to the point (its
       pairs are contiguous: differences of a float64 running sum) and, for forward
       columns, to its neighbour too (scatter-add; own-column pairs are met from both ends).

    Work is O(M log M + pairs), like the k-d tree; pairs are the points within the
    candidate cubes: with s = 2 (the default, by measurement) about half the candidates of
    s = 1 for 13 runs a point instead of 5. Per pair only vector ops (coordinates gathered
    one axis at a time). Returns ``(rho, 0)``.
    """

    def __init__(self, bandwidth_m: float, roi: Roi = PAPER_ROI, cutoff_sigmas: float = KDE_CUTOFF_SIGMAS,
                 subdivisions: int = KDE_SUBDIVISIONS):
        super().__init__()
        if subdivisions < 1:
            raise ConfigError(f"GridKDE.subdivisions: expected an integer >= 1, got {subdivisions!r}")
        self.h = float(bandwidth_m)
        sub = int(subdivisions)
        self.radius_sq = (cutoff_sigmas * self.h) ** 2
        cell = cutoff_sigmas * self.h / sub
        lo = np.array([roi.x_min_m, roi.y_min_m, roi.z_min_m]) - sub * cell        # sub padding cubes a side
        dims = np.ceil((np.array([roi.x_max_m, roi.y_max_m, roi.z_max_m]) - lo) / cell).astype(np.int64) + sub
        self.nx, self.ny, self.nz = (int(d) for d in dims)
        self.cells = self.nx * self.ny * self.nz
        self.run_cubes = 2 * sub + 1
        columns = [(0, 0)] + [(dx, dy) for dx in range(-sub, sub + 1) for dy in range(-sub, sub + 1)
                              if dx > 0 or (dx == 0 and dy > 0)]
        self.runs = len(columns)
        self.register_buffer("origin", torch.tensor(lo, dtype=torch.float32))
        self.inv_cell = 1.0 / cell
        self.register_buffer("offsets", torch.tensor([(dx * self.ny + dy) * self.nz - sub for dx, dy in columns],
                                                     dtype=torch.int64))
        self.register_buffer("forward_column", torch.tensor([0.0] + [1.0] * (self.runs - 1)))
        self.register_buffer("zero", torch.zeros(1, dtype=torch.int64))
        self.register_buffer("dims_min", torch.tensor([sub] * 3, dtype=torch.int64))
        self.register_buffer("dims_max", torch.tensor([self.nx - 1 - sub, self.ny - 1 - sub, self.nz - 1 - sub],
                                                      dtype=torch.int64))

    def forward(self, xyz: torch.Tensor, valid: torch.Tensor):
        m = xyz.shape[0]
        idx = torch.floor((xyz - self.origin) * self.inv_cell).to(torch.int64)
        idx = torch.minimum(torch.maximum(idx, self.dims_min), self.dims_max)          # interior cubes only
        cube = (idx[:, 0] * self.ny + idx[:, 1]) * self.nz + idx[:, 2]
        cube = torch.where(valid, cube, torch.full_like(cube, self.cells))             # a bin for padding
        order = torch.argsort(cube)
        cube_sorted, valid_sorted = cube[order], valid[order]
        xs, ys, zs = (xyz[:, k][order] for k in range(3))
        counts = torch.zeros(self.cells + 1, dtype=torch.int64).scatter_add(0, cube, torch.ones_like(cube))
        starts = torch.cat([torch.zeros(1, dtype=torch.int64), torch.cumsum(counts, 0)])  # (cells + 2,)
        # (runs, M) then transposed: onnxruntime broadcasts a long inner axis much faster than (M, 1) + (runs,)
        low = torch.clamp(self.offsets.unsqueeze(1) + cube_sorted.unsqueeze(0), min=0, max=self.cells - 1).t()
        run_start = take(starts, low.reshape(-1)).reshape(m, self.runs)
        run_len = take(starts, torch.clamp(low + self.run_cubes, max=self.cells + 1).reshape(-1)).reshape(m, self.runs) \
            - run_start
        run_len = (run_len * valid_sorted.unsqueeze(1).to(torch.int64)).reshape(-1)
        ends = torch.cumsum(run_len, 0)
        offs = ends - run_len
        # per-run tables, indexed by run + 1 (a dummy first entry saves a subtraction per pair)
        base = torch.cat([self.zero, run_start.reshape(-1) - offs])      # sorted position of pair t: t + base
        owner = torch.cat([self.zero, torch.arange(m).unsqueeze(1).expand(m, self.runs).reshape(-1)])
        forward = torch.cat([self.zero.to(torch.float32), self.forward_column.unsqueeze(0).expand(m, self.runs).reshape(-1)])
        pair = torch.arange(ends[-1])
        marks = torch.zeros(ends[-1] + 1, dtype=torch.int64).scatter_add(0, offs, torch.ones_like(offs))
        run1 = torch.cumsum(marks[:-1], 0)                        # run + 1 of each pair
        i = take(owner, run1)                                    # both in sorted order
        j = pair + take(base, run1)
        dx, dy, dz = (take(c, j) - take(c, i) for c in (xs, ys, zs))
        d2 = dx * dx + dy * dy + dz * dz
        # a 0/1 factor, not Where: onnxruntime's Where measured ~4x slower than Cast + Mul here
        w = torch.exp(d2 * (-0.5 / self.h ** 2)) * (d2 <= self.radius_sq).to(torch.float32)
        # a point's own pairs are contiguous (runs are ordered by owner): sum them as differences of a
        # float64 running sum; its neighbours' forward pairs arrive by scatter-add
        running = torch.cat([torch.zeros(1, dtype=torch.float64), torch.cumsum(w.to(torch.float64), 0)])
        first = offs.reshape(m, self.runs)[:, 0]
        last = ends.reshape(m, self.runs)[:, -1]
        own = (running[last] - running[first]).to(torch.float32)
        sums = own.scatter_add(0, j, w * take(forward, run1))
        sums = torch.zeros(m, dtype=torch.float32).scatter(0, order, sums)            # back to input order
        n = valid.sum().to(torch.float32)
        norm = 1.0 / (torch.clamp(n, min=1.0) * (2 * math.pi) ** 1.5 * self.h ** 3)
        rho = torch.where(valid, sums * norm, torch.zeros_like(sums))
        return rho, torch.zeros((), dtype=torch.int64)
