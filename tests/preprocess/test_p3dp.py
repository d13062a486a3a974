import math

import numpy as np
import pytest
import scipy.ndimage
import torch

from edgeradar.geometry import Roi
from edgeradar.preprocess.p3dp import P3DPConfig, p3dp_density, p3dp_reference
from edgeradar.preprocess.tensor_common import (DogDensity, RoiFilterDifference, gaussian_kernel, nearest_filter_matrix,
                                                 range_normalize, roi_tiles, tensor_grid)
from edgeradar.preprocess.tensor_input import tensor_input
from edgeradar.preprocess.tensor_methods import extract_points

from .helpers import MEDIUM, assert_same_points, simulated_tensor


def test_gaussian_kernel_is_scipys():
    rng = np.random.default_rng(1)
    x = rng.normal(size=41)
    for sigma in (0.7, 1.0, 2.0, 3.3):
        k = gaussian_kernel(sigma)
        want = scipy.ndimage.gaussian_filter1d(x, sigma, mode="nearest", truncate=3.0)
        r = len(k) // 2
        padded = np.pad(x, r, mode="edge")
        got = np.convolve(padded, k[::-1], mode="valid")
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("tile_bins", [1, 5, 16, 1000])
@pytest.mark.parametrize("sigmas", [(1.0, 2.0), (0.8, 2.5)])
def test_roi_filters_equal_scipy_gaussian_filter(sigmas, tile_bins):
    """The graph's filters (replicate padding as banded matrices, axis by axis, on ROI tiles) are
    scipy's mode='nearest' filters at every ROI cell, grid borders and tile borders included."""
    _, axes, _ = simulated_tensor(2)
    for roi in (None, Roi(x_min_m=5, x_max_m=40, y_min_m=-8, y_max_m=8, z_min_m=-2, z_max_m=4)):
        grid = tensor_grid(axes) if roi is None else tensor_grid(axes, roi)
        x = np.random.default_rng(2).normal(size=grid.cells_shape) * 10
        ks = [gaussian_kernel(s) for s in sigmas]
        filt = RoiFilterDifference([(k, k, k) for k in ks], grid, tile_bins)
        got = filt(torch.as_tensor(x, dtype=torch.float32)).numpy()[filt.roi_pos.numpy()]
        g0, g1 = (scipy.ndimage.gaussian_filter(x, s, mode="nearest", truncate=3.0) for s in sigmas)
        np.testing.assert_allclose(got, (g0 - g1)[grid.roi_mask], atol=2e-5)


def test_roi_tiles_cover_the_roi_and_read_their_neighbourhood():
    _, axes, _ = simulated_tensor(2)
    grid = tensor_grid(axes)
    tiles = roi_tiles(grid.roi_mask, (2, 3, 1), 7)
    covered = np.zeros(grid.cells_shape, dtype=int)
    for t in tiles:
        covered[tuple(slice(lo, hi) for lo, hi in t.out)] += 1
        for (lo, hi), (rlo, rhi), r, n in zip(t.out, t.read, (2, 3, 1), grid.cells_shape):
            assert (rlo, rhi) == (max(0, lo - r), min(n, hi + r))
        assert t.out[0][1] - t.out[0][0] <= 7
    assert (covered[grid.roi_mask] == 1).all()        # every ROI cell in exactly one tile
    assert covered.sum() < covered.size                # far bins: tiles narrower than the grid


@pytest.mark.parametrize("domain", ["db", "linear"])
def test_torch_density_equals_reference_density(domain):
    drae, axes, _ = simulated_tensor(4)
    grid = tensor_grid(axes)
    cube = tensor_input(drae, axes, "t").checked_cube()
    config = P3DPConfig(domain=domain)
    want = p3dp_density(cube, grid, config)[grid.roi_mask]
    density = DogDensity(1.0, 2.0, domain, grid)
    got = density.at(torch.as_tensor(cube[0]), torch.arange(grid.roi_count)).numpy()
    scale = np.abs(want).max()
    np.testing.assert_allclose(got, want, atol=2e-5 * scale if domain == "linear" else 1e-4)


def test_stages_as_the_paper_states():
    drae, axes, _ = simulated_tensor(5, MEDIUM)
    grid = tensor_grid(axes)
    cube = tensor_input(drae, axes, "t").checked_cube()
    config = P3DPConfig()
    pts = p3dp_reference(cube, grid, config, with_density=True)
    n_roi = int(grid.roi_mask.sum())
    k = math.floor(n_roi * 10 / 100)
    assert len(pts) == math.floor(k * 0.5)
    # every kept point is an ROI cell and one of the top-10 % by r^2 P
    assert grid.roi.contains(pts[:, :3].astype(np.float64) + 0).all()
    r = np.linalg.norm(pts[:, :3], axis=1)
    p_norm = range_normalize(cube[0].astype(np.float64), grid.range_m)
    threshold = np.sort(p_norm[grid.roi_mask])[-k]
    assert (pts[:, 3] * r ** 2 >= threshold * (1 - 1e-4)).all()
    # and among the candidates, the kept half has the lowest density
    density = p3dp_density(cube, grid, config)
    cand = np.argsort(p_norm[grid.roi_mask])[-k:]
    cand_density = density[grid.roi_mask][cand]
    cut = np.sort(cand_density)[len(pts) - 1]
    assert (pts[:, 5] <= cut + 1e-9).all()
    # power column is the cell's Doppler-mean power before normalisation; rows sorted by cell index
    from scipy.spatial import cKDTree

    _, flat = cKDTree(grid.xyz.reshape(-1, 3)).query(pts[:, :3].astype(np.float64))
    assert np.all(np.diff(flat) > 0)
    np.testing.assert_array_equal(pts[:, 3], cube[0].reshape(-1)[flat])


def test_filters_see_true_neighbours_across_the_roi_border():
    """A strong cell just outside the ROI changes the density of its ROI neighbour (no masking)."""
    drae, axes, _ = simulated_tensor(6)
    grid = tensor_grid(axes)
    cube = tensor_input(drae, axes, "t").checked_cube()
    inside = np.argwhere(grid.roi_mask & ~scipy.ndimage.binary_erosion(grid.roi_mask))
    border = None
    for r, a, e in inside:
        for da, de in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            aa, ee = a + da, e + de
            if 0 <= aa < grid.roi_mask.shape[1] and 0 <= ee < grid.roi_mask.shape[2] and not grid.roi_mask[r, aa, ee]:
                border = (r, a, e, aa, ee)
                break
        if border:
            break
    assert border is not None
    r, a, e, aa, ee = border
    before = p3dp_density(cube, grid, P3DPConfig())[r, a, e]
    cube2 = cube.copy()
    cube2[0, r, aa, ee] *= 1e4
    after = p3dp_density(cube2, grid, P3DPConfig())[r, a, e]
    assert after != pytest.approx(before)
    pts_ref = extract_points(cube2, axes, "p3dp", backend="reference", with_density=True)
    pts_torch = extract_points(cube2, axes, "p3dp", backend="torch", with_density=True)
    assert_same_points(pts_torch, pts_ref)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("domain", ["db", "linear"])
def test_torch_graph_matches_reference(seed, domain):
    drae, axes, _ = simulated_tensor(seed)
    config = P3DPConfig(domain=domain)
    ref = extract_points(drae, axes, "p3dp", config, backend="reference", with_density=True)
    got = extract_points(drae, axes, "p3dp", config, backend="torch", with_density=True)
    assert_same_points(got, ref)
    cube = tensor_input(drae, axes, "t").checked_cube()  # the cube input gives the same points
    assert_same_points(extract_points(cube, axes, "p3dp", config, backend="torch", with_density=True), ref)


def test_parameters_are_honoured():
    drae, axes, _ = simulated_tensor(7)
    grid = tensor_grid(axes)
    base = extract_points(drae, axes, "p3dp", backend="reference")
    more = extract_points(drae, axes, "p3dp", P3DPConfig(k_percent=20, keep=25), backend="reference")
    assert len(more) == math.floor(math.floor(grid.roi_count * 0.2) * 0.25)
    assert len(base) == math.floor(math.floor(grid.roi_count * 0.1) * 0.5)


def test_custom_roi():
    drae, axes, _ = simulated_tensor(8)
    roi = Roi(x_min_m=5, x_max_m=40, y_min_m=-8, y_max_m=8, z_min_m=-2, z_max_m=4)
    pts = extract_points(drae, axes, "p3dp", backend="torch", roi=roi)
    assert roi.contains(pts[:, :3].astype(np.float64)).all()




def test_filter_matrix_is_replicate_padding():
    k = np.array([0.25, 0.5, 0.25])
    m = nearest_filter_matrix(4, k)
    np.testing.assert_allclose(m.sum(axis=1), 1.0)                    # edge weights fold onto the edge sample
    np.testing.assert_allclose(m[0], [0.75, 0.25, 0, 0])
    x = np.array([1.0, 5.0, -2.0, 3.0])
    np.testing.assert_allclose(m @ x, np.convolve(np.pad(x, 1, mode="edge"), k[::-1], mode="valid"))
