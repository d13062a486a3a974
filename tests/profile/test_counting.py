"""Torch counts (fvcore + handles) against FlopCounterMode and against the exported ONNX, all five models."""

import subprocess
import sys

import numpy as np
import pytest
import torch
from torch.utils.flop_counter import FlopCounterMode

from edgeradar.export.onnx_export import export_module
from edgeradar.geometry import PAPER_ROI
from edgeradar.models import GridConfig, build_model
from edgeradar.models.features import POINT_FEATURES, TENSOR_FEATURES
from edgeradar.profile import count_module, count_onnx_file
from tests.conftest import SMALL
from tests.models.test_models import _points

MODELS = [("pointpillars", POINT_FEATURES), ("radarpillars", POINT_FEATURES), ("rpfa", TENSOR_FEATURES),
          ("mfnet", POINT_FEATURES), ("rtnh", TENSOR_FEATURES)]


def _model(name, features, config=SMALL):
    """A small untrained model with trained-like BatchNorm statistics and no all-zero parameter (as after training;
    the exporter folds BatchNorm into real biases and drops all-zero ones)."""
    torch.manual_seed(0)
    model = build_model(name, config.get(name), features, None, GridConfig(max_pillars=200), PAPER_ROI).eval()
    for m in model.modules():
        if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
            with torch.no_grad():
                m.weight.uniform_(0.5, 1.5), m.bias.uniform_(-0.2, 0.2)
                m.running_mean.uniform_(-0.1, 0.1), m.running_var.uniform_(0.5, 2.0)
    with torch.no_grad():  # no parameter exactly at its init (all-zero biases, unit LayerNorm scales get dropped)
        for p in model.parameters():
            p.add_(torch.empty_like(p).uniform_(-0.01, 0.01))
    pts = torch.as_tensor(_points(features, n=300))
    return model, (pts, torch.ones(len(pts), dtype=torch.bool))


@pytest.mark.parametrize("name, features", MODELS)
def test_fvcore_macs_are_half_of_flop_counter_mode_and_nothing_is_uncounted(name, features):
    model, inputs = _model(name, features)
    cost = count_module(model, inputs, "detector", "test frame")
    with FlopCounterMode(display=False) as fc, torch.no_grad():
        model(*inputs)
    assert cost.macs > 0 and cost.macs * 2 == fc.get_total_flops()
    assert cost.params == sum(p.numel() for p in model.parameters())
    assert cost.uncounted() == {}
    kinds = {n.op: n.kind for n in cost.nodes}
    assert kinds["relu"] == "elementwise"
    assert kinds.get("index_put", "movement") == "movement"  # the scatter into the BEV canvas (pillar models)


@pytest.mark.slow
@pytest.mark.parametrize("name, features, config", [(n, f, SMALL) for n, f in MODELS] + [
    ("rtnh", TENSOR_FEATURES, {})])  # default widths: kernels past the 8,192 values the exporter folds
def test_torch_and_onnx_counts_agree(tmp_path, name, features, config):
    model, inputs = _model(name, features, config)
    torch_cost = count_module(model, inputs, "detector", "test frame")
    path = export_module(model, inputs, tmp_path / "m.onnx", input_names=["points", "mask"],
                         output_names=["cls_logits", "box_deltas", "dir_logits", "dropped"],
                         dynamic_axes={"points": {0: "num_points"}, "mask": {0: "num_points"}})
    # the pillar count follows the frame (a data-dependent dim): both counters at the same input
    onnx_cost = count_onnx_file(path, feeds={"points": inputs[0].numpy(), "mask": inputs[1].numpy()})
    assert onnx_cost.macs == torch_cost.macs
    assert onnx_cost.params == torch_cost.params
    assert onnx_cost.other_initializer_values > 0 and onnx_cost.uncounted() == {}
    declared = count_onnx_file(path, dims={"num_points": len(inputs[0])})  # without the frame: said so
    assert declared.macs > 0 and "num_points=300" in declared.frame


def test_an_op_without_a_handle_is_listed_not_zero():
    class Odd(torch.nn.Module):
        def forward(self, x):
            return torch.cumprod(torch.nn.functional.linear(x, torch.ones(3, 4)), dim=1)

    cost = count_module(Odd(), (torch.ones(2, 4),), "detector", "x")
    assert cost.uncounted() == {"cumprod": 1} and cost.macs == 2 * 3 * 4


def test_fvcore_import_warnings_stay_out_of_the_terminal():
    code = "from edgeradar.profile.counting import parameter_count; import torch; print(parameter_count(torch.nn.Linear(2, 3)))"
    proc = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "9" and proc.stderr == ""


def test_matrix_vector_products_are_counted():
    class MatVec(torch.nn.Module):
        def forward(self, x, v):
            return torch.matmul(x, v).sum() + torch.matmul(v, x.t()).sum()

    cost = count_module(MatVec(), (torch.ones(5, 3), torch.ones(3)), "preprocess", "x")
    assert cost.macs_by_op() == {"matmul": 5 * 3 + 3 * 5}


def test_torch_counts_match_hand_counts_on_small_layers():
    class Small(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.conv = torch.nn.Conv2d(8, 12, 3, groups=4, dilation=2, padding=2)  # with bias
            self.up = torch.nn.ConvTranspose2d(12, 6, 2, stride=2, groups=2, bias=False)
            self.conv3 = torch.nn.Conv3d(1, 2, 3, padding=1)
            self.fc = torch.nn.Linear(6, 5)

        def forward(self, x):
            y = self.up(self.conv(x))                                  # (1, 6, 20, 20)
            z = self.conv3(y[:, :1, :4, :4].unsqueeze(1))              # (1, 2, 1, 4, 4)
            h = self.fc(y.flatten(2).transpose(1, 2))                  # (1, 400, 5)
            return h @ h.transpose(1, 2), z                            # (1, 400, 400)

    small = Small().eval()
    cost = count_module(small, (torch.ones(1, 8, 10, 10),), "detector", "x")
    conv, conv_transpose, conv3 = 12 * 10 * 10 * 2 * 9, 12 * 10 * 10 * 3 * 4, 2 * 1 * 4 * 4 * 27
    assert cost.macs_by_op() == {"convolution": conv + conv_transpose + conv3,  # fvcore: one name for all three
                                 "linear": 400 * 5 * 6, "matmul": 400 * 400 * 5}
    alone = count_module(small.up, (torch.ones(1, 12, 10, 10),), "detector", "x")
    assert alone.macs == conv_transpose
    assert cost.params == (12 * 2 * 9 + 12) + 12 * 3 * 4 + (2 * 27 + 2) + (6 * 5 + 5)
