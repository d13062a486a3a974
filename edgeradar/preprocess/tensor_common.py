"""What the three tensor methods (P3DP, percentile, CA-CFAR) share.

- **Input**: a DRAE tensor ``(D, R, A, E)`` with its bin axes, or the Doppler-reduced
  cube ``(2, R, A, E)`` (:mod:`.doppler`); which one is decided where it enters
  (:mod:`.tensor_input`), and each graph is built for that form (:class:`TensorFront`).
- **Validity** is checked on the Doppler-reduced cube, in both forms alike: a cell whose
  Doppler-mean power or Doppler is NaN/Inf, or whose mean power is negative, is an error
  (NaN and Inf in any Doppler bin propagate into the mean, so they are always caught; a
  single negative bin inside a positive mean is not: radar power is |FFT|^2 >= 0, and the
  file readers check every cell).
- **ROI** (paper eq. 1) on the cell centres, K-Radar sign convention. Only ROI cells can
  be selected and every ranking is among ROI cells; percentages are of the ROI cell
  count, ``k = floor(count * percent / 100)``. Filters (DoG, CFAR windows) run over the
  whole (R, A, E) grid.
- **Output**: float32 ``(N, 5)``: x, y, z, power (the cell's Doppler-mean power, before
  any normalisation), doppler (power-weighted mean, m/s), rows sorted by flat cell
  index in (R, A, E) order; ``with_density`` appends P3DP's density (:func:`dog_density`)
  as a sixth column.
"""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache

import numpy as np
import scipy.ndimage
import torch

from ..data.axes import RadarAxes
from ..errors import InputError
from ..geometry import PAPER_ROI, Roi
from .graph_ops import take
from .tensor_input import CUBE_KIND, INPUT_KINDS, TENSOR_KIND

POINT_COLUMNS = ("x", "y", "z", "power", "doppler")
DENSITY_COLUMN = "density"
GAUSSIAN_TRUNCATE = 3.0  # scipy.ndimage.gaussian_filter's truncate, as the paper's DoG uses
DB_FLOOR = 1e-12  # linear floor before 10 log10
DENSITY_DOMAINS = ("db", "linear")  # what the DoG sees: P_norm in dB, or linear
ROI_TILE_BINS = 24  # range bins per tile of the graphs' filters (RoiFilterDifference), chosen by measurement


@dataclasses.dataclass(frozen=True, eq=False)
class TensorGrid:
    """Cell geometry of a (R, A, E) grid: Cartesian centres, ranges, ROI mask and indices."""

    axes: RadarAxes
    roi: Roi
    xyz: np.ndarray          # (R, A, E, 3) float64
    range_m: np.ndarray      # (R,) float64
    roi_mask: np.ndarray     # (R, A, E) bool
    roi_index: np.ndarray    # (n_roi,) int64 flat indices, ascending

    @property
    def cells_shape(self) -> tuple[int, int, int]:
        return self.axes.shape[1:]  # type: ignore[return-value]

    @property
    def roi_count(self) -> int:
        return int(self.roi_index.size)

    def count_of(self, percent: float) -> int:
        """``floor(roi_count * percent / 100)`` (exact in integers for the paper's percentages)."""
        return int(math.floor(self.roi_count * percent / 100 + 1e-9))


@lru_cache(maxsize=8)
def _grid_cached(axes_key: tuple, roi: Roi) -> TensorGrid:
    axes = _AXES_BY_KEY[axes_key]
    xyz = axes.cell_xyz()
    mask = roi.contains(xyz)
    if not mask.any():
        raise InputError(f"ROI {roi.as_array().tolist()} contains no cell of the {axes.shape[1:]} grid")
    idx = np.flatnonzero(mask).astype(np.int64)
    return TensorGrid(axes, roi, xyz, axes.range_m.copy(), mask, idx)


_AXES_BY_KEY: dict[tuple, RadarAxes] = {}


def tensor_grid(axes: RadarAxes, roi: Roi = PAPER_ROI) -> TensorGrid:
    """The (cached) grid of ``axes`` with ``roi``; raises if the ROI holds no cell."""
    key = tuple(np.round(np.concatenate([axes.range_m, axes.azimuth_deg, axes.elevation_deg, axes.doppler_mps]), 9))
    _AXES_BY_KEY[key] = axes
    return _grid_cached(key, roi)


def points_from_indices(grid: TensorGrid, cube: np.ndarray, flat_index: np.ndarray,
                        density: np.ndarray | None = None) -> np.ndarray:
    """Assemble the (N, 5|6) output for the given flat cell indices (sorted here)."""
    flat_index = np.sort(np.asarray(flat_index, dtype=np.int64))
    xyz = grid.xyz.reshape(-1, 3)[flat_index]
    cols = [xyz, cube[0].reshape(-1)[flat_index, None], cube[1].reshape(-1)[flat_index, None]]
    if density is not None:
        cols.append(density.reshape(-1)[flat_index, None])
    return np.concatenate(cols, axis=1).astype(np.float32)


def top_k(values: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` largest values (any order); ties broken by lower index."""
    if k >= values.size:
        return np.arange(values.size)
    # stable: sort by (-value, index)
    return np.lexsort((np.arange(values.size), -values))[:k]


# ------------------------------------------------------------------ P3DP's density (eq. DoG)

def range_normalize(power: np.ndarray, range_m: np.ndarray) -> np.ndarray:
    """Paper eq. (2): ``P_norm = r^2 * P`` for a (R, A, E) power grid."""
    return power * (np.asarray(range_m, dtype=np.float64) ** 2)[:, None, None]


def density_domain(p_norm: np.ndarray, domain: str) -> np.ndarray:
    """X of the DoG: ``10 log10(max(P_norm, 1e-12))`` for ``db``, ``P_norm`` for ``linear``."""
    if domain not in DENSITY_DOMAINS:
        raise InputError(f"density domain: expected one of {', '.join(DENSITY_DOMAINS)}, got {domain!r}")
    if domain == "db":
        return 10.0 * np.log10(np.maximum(p_norm, DB_FLOOR))
    return np.asarray(p_norm, dtype=np.float64)


def dog_density(p_norm: np.ndarray, sigma1_cells: float, sigma2_cells: float, domain: str) -> np.ndarray:
    """P3DP's power density ``-|G(sigma1) * X - G(sigma2) * X|`` over the whole (R, A, E) grid.

    Gaussians exactly as ``scipy.ndimage.gaussian_filter(X, sigma, mode='nearest', truncate=3.0)``.
    Homogeneous regions (sidelobe ridges, road clutter) give values near 0 (high density);
    object surfaces and boundaries, where power changes sharply, give large negative values.
    """
    x = density_domain(p_norm, domain)
    g1 = scipy.ndimage.gaussian_filter(x, sigma1_cells, mode="nearest", truncate=GAUSSIAN_TRUNCATE)
    g2 = scipy.ndimage.gaussian_filter(x, sigma2_cells, mode="nearest", truncate=GAUSSIAN_TRUNCATE)
    return -np.abs(g1 - g2)


def gaussian_radius(sigma: float, truncate: float = GAUSSIAN_TRUNCATE) -> int:
    """Radius of ``scipy.ndimage.gaussian_filter1d``'s kernel: ``int(truncate * sigma + 0.5)``."""
    return int(truncate * float(sigma) + 0.5)


def gaussian_kernel(sigma: float, truncate: float = GAUSSIAN_TRUNCATE) -> np.ndarray:
    """The 1-D kernel ``scipy.ndimage.gaussian_filter1d`` uses (radius ``int(truncate * sigma + 0.5)``)."""
    radius = gaussian_radius(sigma, truncate)
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    w = np.exp(-0.5 * (x / sigma) ** 2)
    return w / w.sum()


# ------------------------------------------------------------------ torch building blocks

class CellGeometry(torch.nn.Module):
    """Cartesian coordinates of flat cell indices, computed from the three bin axes.

    Keeps the graph small: three short axis tables instead of a (R*A*E, 3) table.
    """

    def __init__(self, grid: TensorGrid):
        super().__init__()
        axes = grid.axes
        az = np.deg2rad(-axes.azimuth_deg)
        el = np.deg2rad(-axes.elevation_deg)
        _, r, a, e = axes.shape
        self.a_times_e = a * e
        self.e = e
        self.register_buffer("range_m", torch.tensor(np.array(axes.range_m), dtype=torch.float32))
        # per (azimuth, elevation) direction cosines, flattened (A*E, 3)
        dirs = np.stack(np.broadcast_arrays(np.cos(el)[None, :] * np.cos(az)[:, None],
                                            np.cos(el)[None, :] * np.sin(az)[:, None],
                                            np.sin(el)[None, :] * np.ones((a, 1))), -1).reshape(-1, 3)
        self.register_buffer("directions", torch.as_tensor(dirs, dtype=torch.float32))

    def forward(self, flat_index: torch.Tensor) -> torch.Tensor:
        r_idx = torch.div(flat_index, self.a_times_e, rounding_mode="floor")
        ae_idx = flat_index - r_idx * self.a_times_e
        return take(self.range_m, r_idx).unsqueeze(1) * take(self.directions, ae_idx)


def nearest_filter_matrix(n: int, kernel: np.ndarray) -> np.ndarray:
    """(n, n) matrix ``M`` with ``M @ x`` = the 1-D correlation of ``x`` (n,) with ``kernel``
    under replicate padding (``scipy.ndimage``'s ``mode='nearest'``): padded samples are copies
    of the edge ones, so their weights fold onto the first and last columns."""
    kernel = np.asarray(kernel, dtype=np.float64)
    r = len(kernel) // 2
    rows = np.repeat(np.arange(n), len(kernel))
    cols = np.clip(np.arange(n)[:, None] + np.arange(-r, r + 1)[None, :], 0, n - 1).reshape(-1)
    m = np.zeros((n, n))
    np.add.at(m, (rows, cols), np.tile(kernel, n))
    return m


@dataclasses.dataclass(frozen=True)
class Tile:
    """A box of the (R, A, E) grid filtered on its own: ``out`` the cells it gives, ``read`` the
    cells it reads (``out`` grown by the filter radius, clipped to the grid); (lo, hi) per axis."""

    out: tuple[tuple[int, int], ...]
    read: tuple[tuple[int, int], ...]

    @property
    def out_shape(self) -> tuple[int, int, int]:
        return tuple(hi - lo for lo, hi in self.out)  # type: ignore[return-value]


def roi_tiles(roi_mask: np.ndarray, radius: tuple[int, int, int], tile_bins: int) -> list[Tile]:
    """Cover the ROI cells of ``roi_mask`` (R, A, E) with boxes of ``tile_bins`` range bins each,
    every box the bounding box of its bins' ROI cells (far bins see a narrow azimuth and
    elevation extent of the ROI); segments without ROI cells are skipped."""
    rows = np.nonzero(roi_mask.any(axis=(1, 2)))[0]
    tiles = []
    for r0 in range(int(rows[0]), int(rows[-1]) + 1, tile_bins):
        seg = roi_mask[r0:r0 + tile_bins]
        if not seg.any():
            continue
        out = [(r0, r0 + int(np.nonzero(seg.any(axis=(1, 2)))[0][-1]) + 1)]
        for axis in (1, 2):
            hit = np.nonzero(seg.any(axis=tuple(a for a in (0, 1, 2) if a != axis)))[0]
            out.append((int(hit[0]), int(hit[-1]) + 1))
        read = [(max(0, lo - r), min(n, hi + r)) for (lo, hi), r, n in zip(out, radius, roi_mask.shape)]
        tiles.append(Tile(tuple(out), tuple(read)))
    return tiles


class RoiFilterDifference(torch.nn.Module):
    """``F0 * X - F1 * X`` at the ROI cells, for two separable 3-D filters with replicate padding.

    ``kernels``: two triples of odd-length 1-D kernels (range, azimuth, elevation). Each 1-D
    filter, padding included, is a linear map of its axis: a banded (n, n) matrix
    (:func:`nearest_filter_matrix`). The ROI is covered by tiles (:func:`roi_tiles`); a
    tile takes the rows of its output cells and the columns of the cells it reads from each
    matrix, exactly the full-grid filter at its cells, so a tile is three matrix products for
    both filters at once (range, then azimuth, then elevation) on its own small box: the
    full grid's dense (168 x 168) range product and the cells outside the ROI are not
    computed. ``forward(x)`` takes x over the first :attr:`read_bins` range bins and returns
    the tiles' outputs, flattened and concatenated; ``roi_pos`` maps the i-th ROI cell (in
    ``grid.roi_index`` order) to its place there.
    """

    def __init__(self, kernels, grid: "TensorGrid", tile_bins: int = ROI_TILE_BINS):
        super().__init__()
        if len(kernels) != 2:
            raise InputError(f"RoiFilterDifference: expected two filters, got {len(kernels)}")
        mats = []
        for triple in kernels:
            per_axis = []
            for axis, k in enumerate(triple):
                k = np.asarray(k, dtype=np.float64)
                if k.ndim != 1 or len(k) % 2 != 1:
                    raise InputError(f"RoiFilterDifference: kernels must be 1-D with odd length, got {k.shape}")
                per_axis.append(nearest_filter_matrix(grid.cells_shape[axis], k))
            mats.append(per_axis)
        radius = tuple(max(len(t[axis]) // 2 for t in kernels) for axis in range(3))
        self.tiles = roi_tiles(grid.roi_mask, radius, tile_bins)
        self.read_bins = max(t.read[0][1] for t in self.tiles)
        pos = np.full(grid.cells_shape, -1, dtype=np.int64)
        start = 0
        for i, t in enumerate(self.tiles):
            (r0, r1), (a0, a1), (e0, e1) = t.out
            (ri0, ri1), (ai0, ai1), (ei0, ei1) = t.read
            # range: (2 Ro, Ri); azimuth: (2, 1, Ao, Ai); elevation, from the right: (2, 1, Ei, Eo)
            mr = np.concatenate([m[0][r0:r1, ri0:ri1] for m in mats])
            ma = np.stack([m[1][a0:a1, ai0:ai1] for m in mats])[:, None]
            me = np.stack([m[2][e0:e1, ei0:ei1].T for m in mats])[:, None]
            for name, m in (("r", mr), ("a", ma), ("e", me)):
                self.register_buffer(f"m{name}{i}", torch.as_tensor(m, dtype=torch.float32))
            size = int(np.prod(t.out_shape))
            pos[r0:r1, a0:a1, e0:e1] = start + np.arange(size).reshape(t.out_shape)
            start += size
        roi_pos = pos.reshape(-1)[grid.roi_index]
        assert (roi_pos >= 0).all()  # every ROI cell lies in its range segment's bounding box
        self.register_buffer("roi_pos", torch.as_tensor(roi_pos))

    def tile(self, x: torch.Tensor, i: int) -> torch.Tensor:
        t = self.tiles[i]
        (ri0, ri1), (ai0, ai1), (ei0, ei1) = t.read
        ro, _, _ = t.out_shape
        y = x[ri0:ri1, ai0:ai1, ei0:ei1].reshape(ri1 - ri0, -1)
        y = torch.matmul(getattr(self, f"mr{i}"), y).reshape(2, ro, ai1 - ai0, ei1 - ei0)       # range
        y = torch.matmul(torch.matmul(getattr(self, f"ma{i}"), y), getattr(self, f"me{i}"))   # azimuth, elevation
        return (y[0] - y[1]).reshape(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.tile(x, i) for i in range(len(self.tiles))])

    def at(self, x: torch.Tensor, roi_positions: torch.Tensor) -> torch.Tensor:
        """The difference at the ROI cells ``roi_positions`` (indices into ``grid.roi_index``)."""
        return take(self(x), take(self.roi_pos, roi_positions))


class TensorFront(torch.nn.Module):
    """Graph front end shared by the tensor methods.

    ``input_kind='tensor'``: a DRAE tensor. The Doppler-mean power is the only full pass
    over the 4D input, one (1, D) @ (D, R*A*E) product (onnxruntime's matrix-vector kernel
    streams the tensor: measured faster than ``ReduceSum`` over the leading axis); the
    power-weighted Doppler is computed only at the selected cells, from their Doppler
    columns (a ``GatherElements``: measured ~3x faster than ``Gather`` along axis 1, and a
    (2, D) product giving power and Doppler moment at once was slower than both together,
    ``docs/preprocessing.md``).
    ``input_kind='cube'``: the (2, R, A, E) cube, read directly.
    """

    def __init__(self, axes: RadarAxes, input_kind: str):
        super().__init__()
        if input_kind not in INPUT_KINDS:
            raise InputError(f"input_kind: expected one of {', '.join(INPUT_KINDS)}, got {input_kind!r}")
        self.input_kind = input_kind
        self.bins = axes.shape[0]
        self.register_buffer("mean_weights", torch.full((1, self.bins), 1.0 / self.bins))
        self.register_buffer("doppler_mps", torch.tensor(np.array(axes.doppler_mps), dtype=torch.float32))

    def power(self, x: torch.Tensor) -> torch.Tensor:
        if self.input_kind == TENSOR_KIND:
            return torch.matmul(self.mean_weights, x.reshape(self.bins, -1)).reshape(x.shape[1:])
        return x[0]

    def doppler_at(self, x: torch.Tensor, flat: torch.Tensor, power_at: torch.Tensor) -> torch.Tensor:
        """Power-weighted mean Doppler (m/s) of the cells ``flat`` (0 where the power is 0)."""
        if self.input_kind == CUBE_KIND:
            return take(x[1].reshape(-1), flat)
        columns = torch.gather(x.reshape(self.bins, -1), 1, flat.unsqueeze(0).expand(self.bins, -1))   # (D, n)
        weighted = torch.matmul(self.doppler_mps.unsqueeze(0), columns)[0]
        return weighted / torch.clamp(power_at * self.bins, min=1e-30)

    def columns(self, x: torch.Tensor, power: torch.Tensor, flat: torch.Tensor, geometry: "CellGeometry") -> list:
        """The output columns x, y, z, power, doppler of the cells ``flat`` (a list to extend)."""
        pw = take(power.reshape(-1), flat)
        return [geometry(flat), pw.unsqueeze(1), self.doppler_at(x, flat, pw).unsqueeze(1)]

    def invalid(self, x: torch.Tensor, power: torch.Tensor) -> torch.Tensor:
        """1 if any Doppler-mean power (or, for a cube, Doppler) is NaN/Inf or negative, else 0.

        NaN and Inf anywhere in a cell's Doppler bins reach its mean power, hence the sum.
        """
        total = power.sum()
        if self.input_kind == CUBE_KIND:
            total = total + x[1].sum()
        bad = (~torch.isfinite(total)) | (power.min() < 0)
        return bad.to(torch.int64)


class DogDensity(torch.nn.Module):
    """Torch twin of :func:`dog_density` at the ROI cells of a grid (:class:`RoiFilterDifference`
    with the two Gaussians), from the Doppler-mean power: range normalisation (eq. 2) and the
    domain inside.

    ``abs_at`` returns ``|DoG|`` in internal units (natural log for ``db``: ranking is
    unchanged by the positive factor 10 / ln 10); ``unit_scale`` converts to the reference's
    units, so density = ``-abs_at * unit_scale`` (:meth:`at`).
    """

    def __init__(self, sigma1_cells: float, sigma2_cells: float, domain: str, grid: "TensorGrid"):
        super().__init__()
        if domain not in DENSITY_DOMAINS:
            raise InputError(f"DogDensity.domain: expected one of {', '.join(DENSITY_DOMAINS)}, got {domain!r}")
        k1, k2 = gaussian_kernel(sigma1_cells), gaussian_kernel(sigma2_cells)
        self.filters = RoiFilterDifference([(k1, k1, k1), (k2, k2, k2)], grid)
        self.domain = domain
        self.unit_scale = 10.0 / math.log(10.0) if domain == "db" else 1.0
        bins = self.filters.read_bins
        self.register_buffer("range_sq", torch.as_tensor(grid.range_m[:bins, None, None] ** 2, dtype=torch.float32))

    def normalise(self, power: torch.Tensor) -> torch.Tensor:
        """Eq. (2) on the range bins the filters read: ``r^2 P``, (read_bins, A, E). Range is the
        leading axis, so an ROI cell's flat index is the same here as in the full grid."""
        return power[:self.filters.read_bins] * self.range_sq

    def abs_at(self, p_norm: torch.Tensor, roi_positions: torch.Tensor) -> torch.Tensor:
        """``|DoG|`` of ``p_norm`` (:meth:`normalise`) at the ROI cells ``roi_positions``."""
        x = torch.log(torch.clamp(p_norm, min=DB_FLOOR)) if self.domain == "db" else p_norm
        return self.filters.at(x, roi_positions).abs()

    def at(self, power: torch.Tensor, roi_positions: torch.Tensor) -> torch.Tensor:
        """The density (reference units) of ``power`` (R, A, E) at the ROI cells ``roi_positions``."""
        return -self.abs_at(self.normalise(power), roi_positions) * self.unit_scale
