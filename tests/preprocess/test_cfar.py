import itertools

import numpy as np
import pytest

from edgeradar.preprocess.cfar import CFARConfig, cfar_threshold
from edgeradar.preprocess.tensor_methods import extract_points

from .helpers import assert_same_points, simulated_tensor


def test_alpha_and_training_cell_count():
    c = CFARConfig()
    assert c.training_cell_count == 13 ** 3 - 5 ** 3
    n = c.training_cell_count
    assert c.alpha == pytest.approx(n * (1e-3 ** (-1 / n) - 1))
    c2 = CFARConfig(guard_cells=(4, 2, 2), train_cells=(4, 2, 2), pfa=0.0005)
    assert c2.training_cell_count == 17 * 9 * 9 - 9 * 5 * 5  # K-Radar RTNH+ window: 1,152 cells
    assert c2.alpha == pytest.approx(c2.training_cell_count * (0.0005 ** (-1 / c2.training_cell_count) - 1))


def test_threshold_equals_brute_force_window_sums():
    rng = np.random.default_rng(3)
    p = rng.exponential(size=(9, 8, 7))
    cfg = CFARConfig(guard_cells=(1, 1, 0), train_cells=(2, 1, 2), pfa=0.01)
    thr = cfar_threshold(p, cfg)
    g, t = np.array(cfg.guard_cells), np.array(cfg.train_cells)
    for r, a, e in itertools.product(range(9), range(8), range(7)):
        total = 0.0
        for dr, da, de in itertools.product(*(range(-(gg + tt), gg + tt + 1) for gg, tt in zip(g, t))):
            if abs(dr) <= g[0] and abs(da) <= g[1] and abs(de) <= g[2]:
                continue  # guard window, cell under test included
            rr, aa, ee = (min(max(v, 0), n - 1) for v, n in ((r + dr, 9), (a + da, 8), (e + de, 7)))  # replicate
            total += p[rr, aa, ee]
        assert thr[r, a, e] == pytest.approx(cfg.alpha * total / cfg.training_cell_count, rel=1e-9)


def test_planted_target_in_exponential_noise_is_detected():
    from edgeradar.data.axes import RadarAxes

    axes = RadarAxes.uniform((4, 64, 27, 9))
    rng = np.random.default_rng(4)
    cube = np.stack([rng.exponential(size=(64, 27, 9)), np.zeros((64, 27, 9))]).astype(np.float32)
    cube[0, 30, 13, 4] = 1e3
    pts = extract_points(cube, axes, "cfar", backend="reference")
    xyz = axes.cell_xyz()[30, 13, 4]
    assert np.any(np.all(np.abs(pts[:, :3] - xyz) < 1e-3, axis=1))
    # and the false-alarm rate in pure noise is near Pfa
    cube[0, 30, 13, 4] = 1.0
    pts = extract_points(cube, axes, "cfar", CFARConfig(pfa=0.01), backend="reference")
    from edgeradar.preprocess.tensor_common import tensor_grid

    rate = len(pts) / tensor_grid(axes).roi_count
    assert 0.002 < rate < 0.03


@pytest.mark.parametrize("seed", [20, 21])
def test_torch_graph_matches_reference(seed):
    drae, axes, _ = simulated_tensor(seed)
    for cfg in (CFARConfig(), CFARConfig(guard_cells=(1, 2, 1), train_cells=(3, 2, 2), pfa=1e-2)):
        assert_same_points(extract_points(drae, axes, "cfar", cfg, backend="torch", with_density=True),
                           extract_points(drae, axes, "cfar", cfg, backend="reference", with_density=True))
