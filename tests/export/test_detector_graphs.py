"""Detector graphs with a dynamic pillar count: onnxruntime equals torch at any occupancy, empty frames included."""

import numpy as np
import onnx
import pytest
import torch

from edgeradar.bench.speed import occupied_frame
from edgeradar.export import export_module, onnx_session
from edgeradar.geometry import PAPER_ROI
from edgeradar.models import MODELS, GridConfig, build_model
from edgeradar.models.features import POINT_FEATURES

from ..conftest import SMALL

GRID = GridConfig(max_pillars=400, max_points_per_pillar=8)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(MODELS.names()))
def test_graph_matches_torch_at_every_occupancy(name, tmp_path):
    torch.manual_seed(0)
    model = build_model(name, SMALL[name], POINT_FEATURES, None, GRID, PAPER_ROI).eval()
    full = occupied_frame(GRID, PAPER_ROI, 600, POINT_FEATURES, seed=1)   # more pillars than the capacity
    path = export_module(model, (torch.as_tensor(full), torch.ones(len(full), dtype=torch.bool)), tmp_path / "m.onnx",
                         input_names=["points", "mask"], output_names=["cls", "box", "dir", "dropped"],
                         dynamic_axes={"points": {0: "num_points"}, "mask": {0: "num_points"}})
    assert any(n.op_type == "NonZero" for n in onnx.load(str(path)).graph.node)  # the count comes from the frame
    sess = onnx_session(path)
    sparse = occupied_frame(GRID, PAPER_ROI, 40, POINT_FEATURES, seed=2)
    crowded = np.concatenate([sparse, sparse[::-1]])   # 16 points in each of 40 pillars: 8 past max_points_per_pillar
    cases = {"over capacity": (full, np.ones(len(full), bool)), "a tenth": (sparse, np.ones(len(sparse), bool)),
             "crowded pillars": (crowded, np.ones(len(crowded), bool)),
             "all masked": (sparse, np.zeros(len(sparse), bool)), "no points": (sparse[:0], np.ones(0, bool))}
    for label, (pts, mask) in cases.items():
        got = sess.run(None, {"points": pts, "mask": mask})
        with torch.inference_mode():
            want = [o.numpy() for o in model(torch.as_tensor(pts), torch.as_tensor(mask))]
        for g, w in zip(got[:3], want[:3]):
            assert g.shape == w.shape and np.isfinite(g).all(), label
            np.testing.assert_allclose(g, w, atol=1e-4, rtol=1e-3, err_msg=label)
        np.testing.assert_array_equal(got[3], want[3], err_msg=label)
    assert got[3].tolist() == [0, 0]
    if hasattr(model, "pillarize"):  # pillar models (RTNH-style's voxel grid has no pillar capacity)
        over = sess.run(None, {"points": full, "mask": np.ones(len(full), bool)})[3]
        # 200 pillars past the capacity are dropped, and their 8 points each with them
        assert over[1] == 600 - GRID.max_pillars and over[0] == 8 * (600 - GRID.max_pillars)
        assert sess.run(None, {"points": crowded, "mask": np.ones(len(crowded), bool)})[3].tolist() == [40 * 8, 0]
