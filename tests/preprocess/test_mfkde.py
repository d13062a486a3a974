import math

import numpy as np
import pytest
import torch

from edgeradar.errors import ConfigError
from edgeradar.geometry import PAPER_ROI
from edgeradar.preprocess.mfkde import GridKDE, MFKDEConfig, kde_density


def brute_force(xyz, h):
    d = np.linalg.norm(xyz[:, None] - xyz[None], axis=2)
    w = np.where(d <= 3 * h, np.exp(-0.5 * (d / h) ** 2), 0.0)
    return w.sum(1) / (len(xyz) * (2 * math.pi) ** 1.5 * h ** 3)


def test_reference_equals_the_formula():
    rng = np.random.default_rng(0)
    xyz = np.concatenate([rng.normal([20, 0, 0], 0.6, (80, 3)), rng.uniform([1, -15, -1], [70, 15, 5], (120, 3))])
    for h in (0.3, 0.5, 1.5):
        np.testing.assert_allclose(kde_density(xyz, h), brute_force(xyz, h), rtol=1e-12)


def test_equals_sklearn_kernel_density_without_truncation():
    from sklearn.neighbors import KernelDensity

    rng = np.random.default_rng(1)
    xyz = rng.normal([30, 2, 0], 0.2, (60, 3))  # every pair within 3h for h = 1: truncation never applies
    h = 1.0
    assert np.linalg.norm(xyz[:, None] - xyz[None], axis=2).max() < 3 * h
    want = np.exp(KernelDensity(kernel="gaussian", bandwidth=h).fit(xyz).score_samples(xyz))
    np.testing.assert_allclose(kde_density(xyz, h), want, rtol=1e-9)


@pytest.mark.parametrize("subdivisions", [1, 2, 3])
@pytest.mark.parametrize("h", [0.25, 0.5, 1.0])
def test_grid_kde_graph_equals_reference(h, subdivisions):
    rng = np.random.default_rng(2)
    centres = rng.uniform([2, -14, -1], [70, 14, 2], (25, 3))
    xyz = np.concatenate([centres[rng.integers(0, 25, 600)] + rng.normal(0, 0.7, (600, 3)),
                          rng.uniform([0.1, -15.9, -1.9], [72.9, 15.9, 5.9], (400, 3))])
    xyz = xyz[PAPER_ROI.contains(xyz)]
    # points exactly on cube boundaries of the graph's grid
    cell = 3 * h
    xyz[:20, 0] = np.round(xyz[:20, 0] / cell) * cell
    padded = np.concatenate([xyz, np.zeros((37, 3))]).astype(np.float32)
    valid = np.r_[np.ones(len(xyz), bool), np.zeros(37, bool)]
    rho, _ = GridKDE(h, subdivisions=subdivisions)(torch.as_tensor(padded), torch.as_tensor(valid))
    want = kde_density(padded[valid].astype(np.float64), h)
    np.testing.assert_allclose(rho.numpy()[valid], want, rtol=1e-4)
    assert np.all(rho.numpy()[~valid] == 0)


def test_grid_kde_edge_cases():
    kde = GridKDE(0.5)
    rho, _ = kde(torch.zeros((4, 3)), torch.zeros(4, dtype=torch.bool))
    assert torch.all(rho == 0)
    one = torch.tensor([[10.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    rho, _ = kde(one, torch.tensor([True, False]))
    assert rho[0].item() == pytest.approx(1 / ((2 * math.pi) ** 1.5 * 0.5 ** 3), rel=1e-5)
    assert kde_density(np.zeros((0, 3)), 0.5).shape == (0,)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_bandwidth_must_be_positive(bad):
    with pytest.raises(ConfigError, match="bandwidth_m: expected a number in \\(0, inf\\)"):
        MFKDEConfig(bandwidth_m=bad)
    with pytest.raises(ConfigError, match="bandwidth_m"):
        kde_density(np.ones((3, 3)), bad)
