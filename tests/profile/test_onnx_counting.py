"""ONNX counts against hand counts on small graphs; trainable weights told apart from other initializers."""

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from edgeradar.errors import FormatError
from edgeradar.profile import count_onnx_file


def _save(tmp_path, nodes, inputs, outputs, inits, name="g.onnx"):
    graph = helper.make_graph(nodes, "g", inputs, outputs, [numpy_helper.from_array(v, k) for k, v in inits.items()])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])
    path = tmp_path / name
    onnx.save(model, str(path))
    return path


def _f(*shape):
    return np.zeros(shape, dtype=np.float32)


def test_conv_with_bias_groups_and_dilation(tmp_path):
    # x (1, 8, 20, 20); Conv 8->12, k3, groups 4, dilation 2, pad 2: out (1, 12, 20, 20), each output 2*3*3 MACs
    node = helper.make_node("Conv", ["x", "w", "b"], ["y"], group=4, dilations=[2, 2], pads=[2, 2, 2, 2])
    path = _save(tmp_path, [node], [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 8, 20, 20])],
                 [helper.make_tensor_value_info("y", TensorProto.FLOAT, None)], {"w": _f(12, 2, 3, 3), "b": _f(12)})
    c = count_onnx_file(path)
    assert c.macs == 12 * 20 * 20 * 2 * 3 * 3
    assert c.params == 12 * 2 * 9 + 12


def test_conv_transpose(tmp_path):
    # ConvTranspose 16->8, k2, s2 on (1, 16, 5, 7): every input element meets 8*2*2 weights
    node = helper.make_node("ConvTranspose", ["x", "w"], ["y"], strides=[2, 2])
    path = _save(tmp_path, [node], [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 16, 5, 7])],
                 [helper.make_tensor_value_info("y", TensorProto.FLOAT, None)], {"w": _f(16, 8, 2, 2)})
    c = count_onnx_file(path)
    assert c.macs == 16 * 5 * 7 * 8 * 2 * 2 and c.params == 16 * 8 * 4


def test_grouped_conv_transpose_and_3d_conv(tmp_path):
    # ConvTranspose 8->6, groups 2, k3, s2 on (1, 8, 4, 5): every input element meets 6/2*3*3 weights;
    # a 3-D Conv (RTNH-style) 2->4 on (1, 2, 5, 6, 7), k3 pad 1: out (1, 4, 5, 6, 7), each output 2*27 MACs
    nodes = [helper.make_node("ConvTranspose", ["x", "wt"], ["y"], strides=[2, 2], group=2),
             helper.make_node("Conv", ["v", "w3", "b3"], ["z"], pads=[1, 1, 1, 1, 1, 1])]
    path = _save(tmp_path, nodes, [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 8, 4, 5]),
                                   helper.make_tensor_value_info("v", TensorProto.FLOAT, [1, 2, 5, 6, 7])],
                 [helper.make_tensor_value_info("y", TensorProto.FLOAT, None),
                  helper.make_tensor_value_info("z", TensorProto.FLOAT, None)],
                 {"wt": _f(8, 3, 3, 3), "w3": _f(4, 2, 3, 3, 3), "b3": _f(4)})
    c = count_onnx_file(path)
    assert c.macs_by_op() == {"ConvTranspose": 8 * 4 * 5 * 3 * 3 * 3, "Conv": 4 * 5 * 6 * 7 * 2 * 27}
    assert c.params == 8 * 3 * 9 + 4 * 2 * 27 + 4


def test_gemm_and_batched_matmul_at_a_stated_dim(tmp_path):
    # Gemm (N, 10) x (10, 6)^T... transB: w (6, 10); then batched attention-like MatMul (N, 6) x (6, N)
    nodes = [helper.make_node("Gemm", ["x", "w", "b"], ["h"], transB=1),
             helper.make_node("Transpose", ["h"], ["ht"], perm=[1, 0]),
             helper.make_node("MatMul", ["h", "ht"], ["s"])]
    path = _save(tmp_path, nodes, [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["n", 10])],
                 [helper.make_tensor_value_info("s", TensorProto.FLOAT, None)], {"w": _f(6, 10), "b": _f(6)})
    with pytest.raises(FormatError, match="input dims n have no fixed size; state a representative frame with --dim n=N"):
        count_onnx_file(path)
    c = count_onnx_file(path, dims={"n": 50})
    assert c.macs_by_op() == {"Gemm": 50 * 6 * 10, "MatMul": 50 * 50 * 6}
    assert c.params == 66 and "n=50" in c.frame


def test_initializers_that_are_not_weights_are_not_parameters(tmp_path):
    # an index table feeding Gather and a zero canvas feeding ScatterND are initializers, not parameters;
    # a float16 weight reached through Cast is one
    nodes = [helper.make_node("Gather", ["table", "idx"], ["g"]),
             helper.make_node("Cast", ["w16"], ["w"], to=TensorProto.FLOAT),
             helper.make_node("MatMul", ["x", "w"], ["y"]),
             helper.make_node("ScatterND", ["canvas", "where", "y"], ["out"])]
    inits = {"table": np.arange(100, dtype=np.int64), "idx": np.zeros(3, np.int64), "w16": np.zeros((4, 5), np.float16),
             "canvas": _f(10, 5), "where": np.zeros((2, 1), np.int64)}
    path = _save(tmp_path, nodes, [helper.make_tensor_value_info("x", TensorProto.FLOAT, [2, 4])],
                 [helper.make_tensor_value_info("out", TensorProto.FLOAT, None),
                  helper.make_tensor_value_info("g", TensorProto.INT64, None)], inits)
    c = count_onnx_file(path)
    assert c.params == 20 and c.other_initializer_values == 100 + 3 + 50 + 2
    assert c.macs == 2 * 5 * 4
    kinds = {n.op: n.kind for n in c.nodes}
    assert kinds == {"Gather": "movement", "Cast": "movement", "MatMul": "macs", "ScatterND": "movement"}


def test_an_unknown_op_is_listed_as_uncounted(tmp_path):
    node = helper.make_node("Hardmax", ["x"], ["y"])
    path = _save(tmp_path, [node], [helper.make_tensor_value_info("x", TensorProto.FLOAT, [3, 4])],
                 [helper.make_tensor_value_info("y", TensorProto.FLOAT, None)], {})
    assert count_onnx_file(path).uncounted() == {"Hardmax": 1}


@pytest.mark.parametrize("scale_shape, counted", [((6,), 24 + 6 + 6), ((), 24), ((1,), 24)])
def test_a_norm_on_a_product_is_counted_an_attention_scale_is_not(tmp_path, scale_shape, counted):
    # (x @ W) * s + t: a per-channel s and t are a norm's scale and shift (trained); a scalar s is an attention
    # scale, and the t after it then is no norm's shift either
    nodes = [helper.make_node("MatMul", ["x", "w"], ["p"]), helper.make_node("Mul", ["p", "s"], ["q"]),
             helper.make_node("Add", ["q", "t"], ["y"])]
    path = _save(tmp_path, nodes, [helper.make_tensor_value_info("x", TensorProto.FLOAT, [3, 4])],
                 [helper.make_tensor_value_info("y", TensorProto.FLOAT, None)],
                 {"w": _f(4, 6), "s": np.full(scale_shape, 0.5, np.float32), "t": _f(6) + 1})
    c = count_onnx_file(path)
    assert c.params == counted and c.macs == 3 * 6 * 4
    assert c.params + c.other_initializer_values == 24 + int(np.prod(scale_shape)) + 6


def test_a_max_pool_counts_one_compare_per_window_position_in_both_counters(tmp_path):
    import torch

    from edgeradar.export.onnx_export import export_module
    from edgeradar.profile import count_module

    class Pool(torch.nn.Module):
        def forward(self, x):
            return torch.nn.functional.max_pool3d(x, 3, stride=2, padding=1)

    x = torch.rand(1, 2, 8, 8, 8)
    expected = 2 * 4 * 4 * 4 * 27  # output elements x kernel volume
    assert count_module(Pool(), (x,), "g", "x").elementwise == expected
    path = export_module(Pool(), (x,), tmp_path / "pool.onnx", input_names=["x"], output_names=["y"])
    assert count_onnx_file(path).elementwise == expected
