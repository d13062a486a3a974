"""Parameters and MACs of a torch module with fvcore, every op classified.

fvcore's ``FlopCountAnalysis`` counts one fused multiply-add as one (MACs), handles
convolutions (1/2/3-D, transposed, grouped), linear layers and matrix products, and
ignores a list of ops silently (``index_put``, ``cat``, ``relu``, ...). Here that list is
emptied and every aten op our five detectors and the preprocessing graphs use gets a
handle (:mod:`.cost` holds the classes): the dot-product ops keep fvcore's MAC count,
normalisations (fvcore counts BatchNorm and LayerNorm, which fold away at deployment and
which ``torch.utils.flop_counter`` does not count) become elementwise work, and the rest
is elementwise or data movement. An op without a handle is listed as uncounted.

fvcore's modules call ``torch.jit.script`` at import, which warns under torch >= 2.9;
:func:`_fvcore` imports it with those warnings (and fvcore's log lines) kept away from
the user.
"""

from __future__ import annotations

import logging
import warnings

import torch

from .cost import ELEMENTWISE_ATEN, MAC_ATEN, MOVEMENT_ATEN, REDUCTION_ATEN, WINDOWED_ATEN, GraphCost, NodeCost, classify

_ITEMSIZE = {"Float": 4, "Double": 8, "Half": 2, "BFloat16": 2, "Long": 8, "Int": 4, "Short": 2, "Char": 1,
             "Byte": 1, "Bool": 1}


def _fvcore():
    """fvcore.nn, imported without its DeprecationWarnings; its loggers set to errors only."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import fvcore.nn as fvnn
        from fvcore.nn import jit_handles
    for name in ("fvcore", "fvcore.nn.jit_analysis", "iopath"):
        logging.getLogger(name).setLevel(logging.ERROR)
    return fvnn, jit_handles


def parameter_count(module: torch.nn.Module) -> int:
    """Trainable parameters (fvcore's ``parameter_count``: shared ones once, buffers excluded)."""
    fvnn, _ = _fvcore()
    return int(fvnn.parameter_count(module)[""])


def _numel(shape) -> int:
    n = 1
    for d in shape:
        n *= int(d)
    return n


def _value_bytes(values) -> int:
    total = 0
    for v in values:
        t = v.type()
        if not isinstance(t, torch._C.TensorType) or not v.isCompleteTensor():
            continue
        total += _numel(t.sizes()) * _ITEMSIZE.get(t.scalarType() or "Float", 4)
    return total


def _int_list(v) -> list[int]:
    """A traced int-list argument: a constant, or a ``prim::ListConstruct`` of constants."""
    value = v.toIValue()
    if value is None and v.node().kind() == "prim::ListConstruct":
        value = [i.toIValue() for i in v.node().inputs()]
    return [int(d) for d in value]


def _shape(v):
    return v.type().sizes() if isinstance(v.type(), torch._C.TensorType) and v.isCompleteTensor() else None


def _handle(op: str, kind: str, record: list, mac_handle=None):
    def handle(inputs, outputs):
        counted = mac_handle(inputs, outputs) if mac_handle is not None else 0
        macs = int(sum(counted.values()) if isinstance(counted, dict) else counted)  # conv's handle: a Counter
        if kind == "elementwise":
            shapes = [_shape(v) for v in (inputs[:1] if op in REDUCTION_ATEN else outputs[:1])]
            elements = _numel(shapes[0]) if shapes and shapes[0] is not None else 0
            if op in WINDOWED_ATEN:  # kernel_size, the op's second argument
                elements *= _numel(_int_list(inputs[1]))
        else:
            elements = 0
        record.append(NodeCost(op.lstrip("_"), kind, macs, elements, _value_bytes(inputs) + _value_bytes(outputs)))
        return macs
    return handle


def _matmul_macs(inputs, outputs) -> int:
    """Output elements x K; fvcore's own handle fails on a 1-D operand (a matrix-vector product)."""
    a, y = _shape(inputs[0]), _shape(outputs[0])
    return _numel(y) * int(a[-1]) if a is not None and y is not None else 0


def count_module(module: torch.nn.Module, inputs: tuple, graph: str, frame: str) -> GraphCost:
    """Count ``module(*inputs)`` (traced at exactly these inputs): params, MACs per op, the rest classified."""
    fvnn, jh = _fvcore()
    mac_handles = {"_convolution": jh.conv_flop_jit, "addmm": jh.addmm_flop_jit, "bmm": jh.bmm_flop_jit,
                   "einsum": jh.einsum_flop_jit, "matmul": _matmul_macs, "mm": _matmul_macs,
                   "linear": jh.linear_flop_jit, "baddbmm": jh.addmm_flop_jit}
    record: list[NodeCost] = []
    fca = fvnn.FlopCountAnalysis(module.eval(), inputs)
    fca.unsupported_ops_warnings(False).uncalled_modules_warnings(False).tracer_warnings("none")
    fca._ignored_ops = set()  # nothing silent: every aten op needs a handle or is listed as uncounted
    handles = {}
    for op in MAC_ATEN | ELEMENTWISE_ATEN | MOVEMENT_ATEN:
        kind = classify(op, MAC_ATEN, ELEMENTWISE_ATEN, MOVEMENT_ATEN)
        if kind == "macs" and op not in mac_handles:
            continue  # conv1d/linear variants are traced as _convolution / linear
        handles[f"aten::{op}"] = _handle(op, kind, record, mac_handles.get(op))
    fca.set_op_handle(**handles)
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fca.total()
    for op, n in fca.unsupported_ops().items():
        record.extend(NodeCost(op.split("::")[-1], "uncounted") for _ in range(n))
    held = sum(t.numel() * t.element_size() for t in list(module.parameters()) + list(module.buffers()))
    return GraphCost(graph=graph, frame=frame, counter="fvcore", params=parameter_count(module), nodes=record,
                     weight_bytes=int(held))
