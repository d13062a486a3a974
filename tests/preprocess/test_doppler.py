import numpy as np
import torch

from edgeradar.preprocess.doppler import DopplerReduce, doppler_reduce


def test_mean_power_and_power_weighted_doppler():
    rng = np.random.default_rng(0)
    v = np.linspace(-1.9, 1.9, 8)
    drae = rng.exponential(size=(8, 5, 4, 3)).astype(np.float32)
    drae[:, 0, 0, 0] = 0  # an empty cell: Doppler 0
    cube = doppler_reduce(drae, v)
    np.testing.assert_allclose(cube[0], drae.mean(axis=0), rtol=1e-6)  # every bin, no rescaling
    with np.errstate(invalid="ignore"):
        weighted = np.einsum("d,drae->rae", v, drae.astype(np.float64)) / drae.sum(axis=0)
    np.testing.assert_allclose(cube[1, 1:], weighted[1:], rtol=1e-5, atol=1e-6)
    assert cube[1, 0, 0, 0] == 0
    torch_cube = DopplerReduce(v)(torch.as_tensor(drae)).numpy()
    np.testing.assert_allclose(torch_cube, cube, rtol=1e-5, atol=1e-6)
