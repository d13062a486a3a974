"""Every detector builds, runs one frame and one training step, on the features it declares."""

import numpy as np
import pytest
import torch

from edgeradar.geometry import PAPER_ROI
from edgeradar.models import MODELS, GridConfig, build_model
from edgeradar.models.features import POINT_FEATURES, TENSOR_FEATURES, TENSOR_FEATURES_DENSITY
from edgeradar.models.head import HeadConfig, assign_targets, detection_loss
from edgeradar.models.pillars import Pillarizer

CASES = [("pointpillars", POINT_FEATURES), ("pointpillars", TENSOR_FEATURES), ("radarpillars", POINT_FEATURES),
         ("radarpillars", TENSOR_FEATURES_DENSITY), ("rpfa", TENSOR_FEATURES), ("mfnet", POINT_FEATURES),
         ("rtnh", TENSOR_FEATURES)]


def _points(features, n=800, seed=0):
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(0.5, 72, n), rng.uniform(-15, 15, n), rng.uniform(-1.5, 3, n),
                           rng.normal(size=(n, len(features) - 3))]).astype(np.float32)
    if "power" in features:
        pts[:, 3] = np.abs(pts[:, 3]) * 1e12
    if "dt" in features:
        pts[:, 6] = -0.1 * rng.integers(0, 5, n)
    return pts


@pytest.mark.slow
@pytest.mark.parametrize("name, features", CASES)
def test_forward_and_training_step(name, features):
    torch.manual_seed(0)
    model = build_model(name, None, features, None, GridConfig(max_pillars=1500), PAPER_ROI)
    pts = torch.as_tensor(_points(features))
    cls, box, direction, dropped = model(pts, torch.ones(len(pts), dtype=torch.bool))
    h, w = model.anchor_spec.bev_shape
    assert cls.shape == (2, h, w) and box.shape == (18, h, w) and direction.shape == (4, h, w)
    assert dropped.shape == (2,)
    boxes = np.array([[20.0, 2.0, -0.15, 4.5, 1.8, 1.5, 0.3]])
    targets = assign_targets(model.anchor_spec, boxes, np.array([[3.0, 0.0]]), HeadConfig())
    batch = {k: torch.as_tensor(v[None]) for k, v in targets.items()}
    model.train()
    loss, parts = detection_loss(model.forward_batch([pts], [torch.ones(len(pts), dtype=torch.bool)]), batch, HeadConfig())
    loss.backward()
    assert np.isfinite(float(loss.detach())) and parts["box"] > 0
    assert all(p.grad is not None for p in model.head.parameters())


def test_registry_lists_models_and_refuses_unknown():
    assert set(MODELS.names()) == {"pointpillars", "radarpillars", "rpfa", "mfnet", "rtnh"}
    from edgeradar.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown model 'yolo'; expected one of pointpillars"):
        build_model("yolo", None, POINT_FEATURES, None, GridConfig(), PAPER_ROI)
    with pytest.raises(ValueError, match="needs the dt feature"):
        build_model("mfnet", None, TENSOR_FEATURES, None, GridConfig(), PAPER_ROI)


def test_radarpillars_size_is_the_papers_order():
    model = build_model("radarpillars", None, POINT_FEATURES, None, GridConfig(), PAPER_ROI)
    n = sum(p.numel() for p in model.parameters())
    assert 0.1e6 < n < 0.4e6  # the paper reports 0.27 M; uniform 32 channels


def test_pillarizer_capacities_are_counted_not_silent():
    grid = GridConfig(max_pillars=10, max_points_per_pillar=2)
    p = Pillarizer(grid)
    xyz = torch.tensor([[10.1, 0.1, 0.0]] * 5 + [[10.2 + 0.4 * k, 5.0, 0.0] for k in range(20)])
    table = p(xyz, torch.zeros(len(xyz), 1), torch.ones(len(xyz), dtype=torch.bool))
    # 21 pillars, 10 kept (cell order: the y = 0.1 pillar first); 3 points beyond 2 in it, 11 in dropped pillars
    assert int(table.dropped_points) == 3 + 11
    assert int(table.dropped_pillars) == 11
    assert int(table.mask.sum()) == 2 + 9
    assert table.features.shape[:2] == (10, 2) and table.cell.shape == (10,)


def test_pillar_table_holds_the_frames_pillars_not_the_capacity():
    p = Pillarizer(GridConfig(max_pillars=6000, max_points_per_pillar=4))
    xyz = torch.tensor([[10.1, 0.1, 0.0], [10.15, 0.12, 1.0], [30.3, -4.1, 0.5], [50.0, 20.0, 0.0]])  # last: off grid
    table = p(xyz, torch.ones(len(xyz), 2), torch.tensor([True, True, True, True]))
    assert table.features.shape == (2, 4, 2 + 6) and table.mask.sum(1).tolist() == [1, 2]  # cell order: y = -4.1 first
    ny, nx = GridConfig().shape()
    assert table.cell.tolist() == sorted(table.cell.tolist()) and all(0 <= c < nx * ny for c in table.cell.tolist())
    empty = p(xyz, torch.ones(len(xyz), 2), torch.zeros(len(xyz), dtype=torch.bool))
    assert empty.features.shape == (0, 4, 8) and int(empty.dropped_points) == 0


def _reference_table(cells: np.ndarray, values: np.ndarray, max_pillars: int, max_points: int) -> np.ndarray:
    """The pillar table as the module docstring defines it, by loops: occupied cells in cell order
    (the first ``max_pillars``), each cell's points in input order (the first ``max_points``)."""
    pillars = sorted(set(cells[cells >= 0].tolist()))[:max_pillars]
    table = np.zeros((len(pillars), max_points, values.shape[1]), np.float32)
    for slot, cell in enumerate(pillars):
        for rank, i in enumerate(np.flatnonzero(cells == cell)[:max_points]):
            table[slot, rank] = values[i]
    return table


def test_pillar_table_lays_points_out_by_cell_and_input_order():
    grid = GridConfig(max_pillars=30, max_points_per_pillar=3)
    p = Pillarizer(grid)
    rng = np.random.default_rng(3)
    (x0, _), (y0, _) = grid.ranges()
    # 60 points in about 39 cells of an 8 x 8 patch: crowded cells (points past 3 dropped), cells
    # past the 30th dropped, one masked point and one off the grid
    ij = rng.integers(0, 8, (60, 2))
    ij[[4, 9, 20, 33, 50]] = 0  # five more points in the first cell, the first pillar
    xyz = np.column_stack([x0 + (ij[:, 0] + 0.5) * grid.pillar_size_m, y0 + (ij[:, 1] + 0.5) * grid.pillar_size_m,
                           rng.uniform(-1, 1, 60)]).astype(np.float32)
    xyz[7, 0] = -50.0
    mask = np.ones(60, bool)
    mask[11] = False
    values = rng.uniform(1, 2, (60, 5)).astype(np.float32)
    table = p(torch.as_tensor(xyz), torch.zeros(60, 1), torch.as_tensor(mask))
    nx = grid.shape()[1]
    cells = np.where(mask & (xyz[:, 0] > x0), ij[:, 1] * nx + ij[:, 0], -1)
    expected = _reference_table(cells, values, 30, 3)
    # both capacities overflow: more than 30 occupied cells, and kept pillars with more than 3 points
    occupied = sorted(set(cells[cells >= 0].tolist()))
    assert len(occupied) > 30 and max((cells == c).sum() for c in occupied[:30]) > 3
    assert int(table.dropped_points) == (cells >= 0).sum() - (expected[..., 0] > 0).sum() > 0
    got = table.gather(torch.as_tensor(values)).numpy()
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(table.mask.numpy(), expected[..., 0] > 0)


@pytest.mark.parametrize("name, features", CASES)
def test_empty_frame_gives_finite_maps(name, features):
    model = build_model(name, None, features, None, GridConfig(max_pillars=1500), PAPER_ROI).eval()
    pts = torch.as_tensor(_points(features, n=5))
    with torch.inference_mode():
        outs = model(pts, torch.zeros(len(pts), dtype=torch.bool))
    assert all(bool(torch.isfinite(o.float()).all()) for o in outs[:3]) and outs[3].tolist() == [0, 0]
