"""Parameters and MACs of an ONNX file, without torch.

Shapes come from one of two sources, both per node:

- ``onnx.shape_inference`` (with data propagation) after the graph's symbolic input dims
  are fixed to stated values (:func:`shapes_by_inference`): enough for graphs whose
  shapes follow from their inputs;
- an onnxruntime run on given inputs with its profiler on (:func:`shapes_by_run`), which
  records every node's input and output shapes at that frame: graphs whose sizes depend
  on the data (the MF-KDE pair count, a pillar count that follows the occupied pillars).

MACs (one multiply-accumulate = 1, as fvcore): ``Conv`` output elements x C_in/groups x
kernel (the weight's shape after its first axis, so groups and dilation are included);
``ConvTranspose`` input elements x C_out/groups x kernel; ``Gemm`` M N K; ``MatMul``
(batched, the attention products included) output elements x K; two-operand ``Einsum``
the product of all index sizes. The other ops are classified as in :mod:`.cost`.

Parameters are the trainable weights, told apart from other initializers by where
they go: a constant (initializer or ``Constant``, through ``Cast`` / ``Identity`` /
``Transpose`` / ``Reshape`` / ``(Un)Squeeze`` / ``DequantizeLinear``) feeding the weight or
bias input of ``Conv`` / ``ConvTranspose`` / ``Gemm``, an operand of ``MatMul`` / ``Einsum``,
the scale and shift of a normalisation (not BatchNorm's running mean and variance), or the
bias ``Add`` right after such a ``MatMul``. Index tables, grid origins, anchors, the zero
canvas of the BEV scatter and feature statistics go nowhere of the kind and are reported
as ``other_initializer_values``. The dynamo exporter's optimiser folds an eval-mode
BatchNorm into the Conv (or the Gemm of a linear layer on 2-D input, as the pillar feature
nets' on the frame's points) before it and names the new bias ``<weight>_bias``; a BatchNorm
folded into a linear layer in a forward exports as ``Gemm(x, mul_*, sub_*)`` (``W * scale``,
``beta - mean * scale``). Such a bias stands for the BatchNorm's scale and shift, 2 x C_out
trained values, and is counted so. A norm after a product by a constant (the sparse convolutions'
and RTNH-style's height collapse) exports as ``MatMul * scale + shift``: a scale of one value per
channel of the product and the shift after it are counted as the norm's 2 x C_out trained values; a
scalar there (an attention scale) is not.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import onnx

from ..errors import FormatError
from .cost import ELEMENTWISE_ONNX, MAC_ONNX, MOVEMENT_ONNX, REDUCTION_ONNX, WINDOWED_ONNX, GraphCost, NodeCost, classify

WEIGHT_INPUTS = {"Conv": (1, 2), "ConvTranspose": (1, 2), "Gemm": (0, 1, 2), "MatMul": (0, 1), "Einsum": None,
                 "BatchNormalization": (1, 2), "LayerNormalization": (1, 2), "GroupNormalization": (1, 2),
                 "InstanceNormalization": (1, 2), "PRelu": (1,)}
PASS_THROUGH = frozenset(("Cast", "Identity", "Transpose", "Reshape", "Squeeze", "Unsqueeze", "DequantizeLinear"))
FOLDED_BIAS_SUFFIX = "_bias"
_ITEMSIZE = {"float": 4, "float16": 2, "double": 8, "bfloat16": 2, "int64": 8, "int32": 4, "int16": 2, "int8": 1,
             "uint8": 1, "bool": 1, "uint16": 2, "uint32": 4, "uint64": 8}

Shapes = dict  # node name -> ([(shape | None, dtype)], [(shape | None, dtype)])


def load_model(path: str | Path) -> onnx.ModelProto:
    """The graph with local functions inlined and every node named (names key the shapes)."""
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: ONNX file not found")
    try:
        model = onnx.load(str(path))
    except Exception as exc:
        raise FormatError(f"{path}: not a readable ONNX file ({str(exc).splitlines()[0][:120]})") from None
    if model.functions:
        from onnx import inliner

        model = inliner.inline_local_functions(model)
    seen: set[str] = set()
    for i, node in enumerate(model.graph.node):
        if not node.name or node.name in seen:
            node.name = f"{node.op_type}_{i}"
        seen.add(node.name)
    return model


def symbolic_dims(model: onnx.ModelProto) -> dict[str, list[str]]:
    """Graph input -> names of its dims that have no fixed size (initializers excluded)."""
    inits = {i.name for i in model.graph.initializer}
    out = {}
    for v in model.graph.input:
        if v.name in inits:
            continue
        dims = [d.dim_param or "?" for d in v.type.tensor_type.shape.dim if not d.HasField("dim_value")]
        if dims:
            out[v.name] = dims
    return out


def _elem_name(elem_type: int) -> str:
    name = onnx.helper.tensor_dtype_to_np_dtype(elem_type).name
    return {"float32": "float", "float64": "double"}.get(name, name)


def shapes_by_inference(model: onnx.ModelProto, dims: dict[str, int] | None = None) -> Shapes:
    """Per-node shapes from ONNX shape inference with symbolic input dims fixed to ``dims``."""
    m = onnx.ModelProto()
    m.CopyFrom(model)
    dims = dims or {}
    for v in m.graph.input:
        for d in v.type.tensor_type.shape.dim:
            if d.dim_param and d.dim_param in dims:
                d.dim_value = int(dims[d.dim_param])
    m = onnx.shape_inference.infer_shapes(m, data_prop=True)
    known: dict[str, tuple] = {}
    for v in list(m.graph.input) + list(m.graph.output) + list(m.graph.value_info):
        t = v.type.tensor_type
        shape = [d.dim_value if d.HasField("dim_value") else None for d in t.shape.dim] if t.HasField("shape") else None
        if shape is not None and any(s is None for s in shape):
            shape = None
        known[v.name] = (shape, _elem_name(t.elem_type) if t.elem_type else "float")
    known.update(_constant_shapes(m))
    return {n.name: ([known.get(i, (None, "float")) for i in n.input if i],
                     [known.get(o, (None, "float")) for o in n.output if o]) for n in m.graph.node}


def shapes_by_run(model: onnx.ModelProto, feeds: dict[str, np.ndarray]) -> Shapes:
    """Per-node shapes of one onnxruntime run on ``feeds`` (its profiler records them)."""
    return run_with_shapes(model, feeds)[0]


def run_with_shapes(model: onnx.ModelProto, feeds: dict[str, np.ndarray]) -> tuple[Shapes, dict[str, np.ndarray]]:
    """One onnxruntime run on ``feeds``: per-node shapes (from its profiler) and the graph's outputs by name."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL  # nodes stay the file's nodes
    opts.enable_profiling = True
    with tempfile.TemporaryDirectory(prefix="edgeradar-profile-") as tmp:
        opts.profile_file_prefix = os.path.join(tmp, "ort")
        sess = ort.InferenceSession(model.SerializeToString(), opts, providers=["CPUExecutionProvider"])
        names = {i.name for i in sess.get_inputs()}
        outputs = sess.run(None, {k: v for k, v in feeds.items() if k in names})
        events = json.loads(Path(sess.end_profiling()).read_text())
    consts = _constant_shapes(model)
    inputs_of = {n.name: [i for i in n.input if i] for n in model.graph.node}
    out: Shapes = {}
    for e in events:
        if e.get("cat") != "Node" or not e["name"].endswith("_kernel_time"):
            continue
        args = e["args"]

        def typed(entries):
            return [(list(v), k) for d in entries for k, v in d.items()]
        name = e["name"][:-len("_kernel_time")]
        out[name] = (_align_inputs(inputs_of.get(name, []), typed(args.get("input_type_shape", [])), consts),
                     typed(args.get("output_type_shape", [])))
    return out, {o.name: v for o, v in zip(sess.get_outputs(), outputs)}


def _constant_shapes(model: onnx.ModelProto) -> dict[str, tuple]:
    out = {i.name: (list(i.dims), _elem_name(i.data_type)) for i in model.graph.initializer}
    for n in model.graph.node:
        if n.op_type == "Constant" and n.attribute and n.attribute[0].name == "value":
            t = n.attribute[0].t
            out[n.output[0]] = (list(t.dims), _elem_name(t.data_type))
    return out


def _align_inputs(names: list[str], profiled: list, consts: dict) -> list:
    """The profiler leaves out constant inputs a kernel pre-packed (ConvTranspose's weight): take constants'
    shapes from the file and the profiled entries, in order, for the rest."""
    if len(profiled) == len(names):
        return [consts.get(n, p) for n, p in zip(names, profiled)]
    out, k = [], 0
    for i, n in enumerate(names):
        if n in consts:
            remaining_dynamic = sum(1 for m in names[i + 1:] if m not in consts)
            if k < len(profiled) and profiled[k][0] == consts[n][0] and len(profiled) - k > remaining_dynamic:
                k += 1
            out.append(consts[n])
        else:
            out.append(profiled[k] if k < len(profiled) else (None, "float"))
            k += 1
    return out


def _numel(shape) -> int:
    return int(np.prod(shape, dtype=np.int64)) if shape is not None else 0


def node_macs(node: onnx.NodeProto, ins: list, outs: list) -> int | None:
    """MACs of one dot-product node from its shapes (None when a shape is unknown)."""
    shape = lambda k, side=ins: side[k][0] if k < len(side) else None  # noqa: E731
    op = node.op_type
    if op == "Conv":
        w, y = shape(1), shape(0, outs)
        return None if w is None or y is None else _numel(y) * _numel(w[1:])
    if op == "ConvTranspose":
        x, w = shape(0), shape(1)
        return None if w is None or x is None else _numel(x) * _numel(w[1:])
    if op == "Gemm":
        a, y = shape(0), shape(0, outs)
        if a is None or y is None:
            return None
        trans_a = next((at.i for at in node.attribute if at.name == "transA"), 0)
        return _numel(y) * int(a[0] if trans_a else a[1])
    if op == "MatMul":
        a, y = shape(0), shape(0, outs)
        return None if a is None or y is None else _numel(y) * int(a[-1])
    if op == "Einsum":
        eq = next(at.s.decode() for at in node.attribute if at.name == "equation").replace(" ", "")
        operands = eq.split("->")[0].split(",")
        if len(operands) != 2 or "." in eq or any(shape(k) is None for k in range(2)):
            return None
        sizes = {}
        for k, labels in enumerate(operands):
            sizes.update(zip(labels, shape(k)))
        return _numel(list(sizes.values()))
    return 0


def _bytes(entries) -> int:
    return sum(_numel(s) * _ITEMSIZE.get(t, 4) for s, t in entries if s is not None)


def count_nodes(model: onnx.ModelProto, shapes: Shapes) -> list[NodeCost]:
    nodes = []
    for node in model.graph.node:
        if node.op_type == "Constant":
            continue
        ins, outs = shapes.get(node.name, ([], []))
        kind = classify(node.op_type, MAC_ONNX, ELEMENTWISE_ONNX, MOVEMENT_ONNX)
        macs = node_macs(node, ins, outs) if kind == "macs" else 0
        if macs is None:
            kind, macs = "uncounted", 0
        elements = 0
        if kind == "elementwise":
            side = ins if node.op_type in REDUCTION_ONNX else outs
            elements = _numel(side[0][0]) if side and side[0][0] is not None else 0
            if node.op_type in WINDOWED_ONNX:
                elements *= _numel(next(a.ints for a in node.attribute if a.name == "kernel_shape"))
        nodes.append(NodeCost(node.op_type, kind, int(macs), elements, _bytes(ins) + _bytes(outs)))
    return nodes


def _folded_in_forward(weight: str | None, bias: str) -> bool:
    """A linear layer whose eval forward folds a BatchNorm (``PFNLayer``): torch.export names the folded
    constants after their ops, ``W * scale`` a ``mul`` and ``beta - mean * scale`` a ``sub``."""
    return weight is not None and weight.startswith("mul") and bias.startswith("sub")


def _per_channel(shape, weight_shape: tuple) -> bool:
    """A constant of one value per channel of the product: (N,) or (1, ..., N) with N one of the weight's
    dims (N = C_out: the last dim of the (K, N) matrix, or the first of a Conv kernel reshaped into one),
    not a scalar (an attention scale)."""
    n = _numel(shape)
    return n > 1 and shape[-1] == n and n in weight_shape


def trainable_weights(model: onnx.ModelProto) -> tuple[int, int, str]:
    """(trainable weight values, other initializer values, note): the rule in the module docstring."""
    g = model.graph
    consts = {name: shape for name, (shape, _) in _constant_shapes(model).items()}
    producer = {o: n for n in g.node for o in n.output}

    def source(name):
        while name not in consts and name in producer and producer[name].op_type in PASS_THROUGH:
            name = producer[name].input[0]
        return name if name in consts else None

    weights: set[str] = set()
    folded = 0
    matmul_out = set()
    width = {}   # output of a MatMul by a constant -> that constant's shape
    scaled = {}  # output of such a product times a per-channel constant -> the same shape
    for n in g.node:
        slots = WEIGHT_INPUTS.get(n.op_type, ())
        slots = range(len(n.input)) if slots is None else slots
        for k in slots:
            if k < len(n.input) and (s := source(n.input[k])) is not None:
                weights.add(s)
                if n.op_type in ("Conv", "ConvTranspose", "Gemm") and k == 2 and s == n.input[1] + FOLDED_BIAS_SUFFIX:
                    folded += _numel(consts[s])  # a folded BatchNorm: scale and shift, C_out each
                if n.op_type == "Gemm" and k == 2 and _folded_in_forward(source(n.input[1]), s):
                    folded += _numel(consts[s])
                if n.op_type == "MatMul":
                    matmul_out.add(n.output[0])
                    if k == 1:
                        width[n.output[0]] = tuple(consts[s])
    for n in g.node:  # (x @ W) * scale + shift: a norm on a product (the sparse convolutions' and BEV collapse's)
        if n.op_type == "Mul" and len(n.input) == 2 and (n.input[0] in width or n.input[1] in width):
            product, other = (n.input[0], n.input[1]) if n.input[0] in width else (n.input[1], n.input[0])
            if (s := source(other)) is not None and _per_channel(consts[s], width[product]):
                weights.add(s)
                scaled[n.output[0]] = width[product]
    for n in g.node:  # MatMul + Add: the bias of a linear layer on a 3-D input; Mul + Add: that norm's shift
        if n.op_type == "Add" and len(n.input) == 2:
            a, b = n.input
            if a in matmul_out or b in matmul_out:
                if (s := source(b if a in matmul_out else a)) is not None:
                    weights.add(s)
            elif a in scaled or b in scaled:
                product, other = (a, b) if a in scaled else (b, a)
                if (s := source(other)) is not None and _per_channel(consts[s], scaled[product]):
                    weights.add(s)
    trained = sum(_numel(consts[w]) for w in weights)
    other = sum(_numel(v) for k, v in consts.items() if k not in weights)
    note = (f"{folded} of these stand for BatchNorm scales folded into the Conv or linear layer before them"
            if folded else "")
    return trained + folded, other, note


def initializer_bytes(model: onnx.ModelProto) -> int:
    return sum(_numel(i.dims) * _ITEMSIZE.get(_elem_name(i.data_type), 4) for i in model.graph.initializer)


def count_onnx(model: onnx.ModelProto, shapes: Shapes, graph: str, frame: str) -> GraphCost:
    params, other, note = trainable_weights(model)
    if graph == "preprocess" and params:
        note = "constants in weight positions (fixed filter taps such as P3DP's Gaussians); none is trained"
    return GraphCost(graph=graph, frame=frame, counter="onnx", params=params, nodes=count_nodes(model, shapes),
                     param_note=note, other_initializer_values=other, weight_bytes=initializer_bytes(model))


def random_feeds(model: onnx.ModelProto, dims: dict[str, int], seed: int = 0) -> dict[str, np.ndarray]:
    """Inputs at ``dims`` for a graph that only runs (floats ~ N(0, 1), integers 0, booleans True)."""
    rng = np.random.default_rng(seed)
    inits = {i.name for i in model.graph.initializer}
    feeds = {}
    for v in model.graph.input:
        if v.name in inits:
            continue
        t = v.type.tensor_type
        shape = [d.dim_value if d.HasField("dim_value") else int(dims[d.dim_param]) for d in t.shape.dim]
        dtype = onnx.helper.tensor_dtype_to_np_dtype(t.elem_type)
        if dtype == np.bool_:
            feeds[v.name] = np.ones(shape, dtype=bool)
        elif np.issubdtype(dtype, np.floating):
            feeds[v.name] = rng.normal(size=shape).astype(dtype)
        else:
            feeds[v.name] = np.zeros(shape, dtype=dtype)
    return feeds


def count_onnx_file(path: str | Path, graph: str = "detector", dims: dict[str, int] | None = None,
                    feeds: dict[str, np.ndarray] | None = None, frame: str | None = None) -> GraphCost:
    """Count a bare ONNX file: at ``feeds`` (a run), else at its declared shapes with ``dims`` fixed.

    A symbolic dim without a value is an error naming it; where inference leaves a
    dot-product node's shape unknown (data-dependent sizes) the graph is run on random
    inputs at ``dims`` and the frame label says so.
    """
    model = load_model(path)
    if feeds is not None:
        return count_onnx(model, shapes_by_run(model, feeds), graph, frame or "given inputs")
    dims = dict(dims or {})
    missing = sorted({d for ds in symbolic_dims(model).values() for d in ds} - set(dims))
    if missing:
        raise FormatError(f"{path}: input dims {', '.join(missing)} have no fixed size; state a representative "
                          f"frame with --dim {missing[0]}=N")
    stated = ", ".join(f"{k}={v}" for k, v in sorted(dims.items()))
    label = frame or ("declared shapes" + (f" at {stated}" if dims else ""))
    cost = count_onnx(model, shapes_by_inference(model, dims), graph, label)
    if any(n.kind == "uncounted" and n.op in MAC_ONNX for n in cost.nodes):
        cost = count_onnx(model, shapes_by_run(model, random_feeds(model, dims)), graph,
                          label + " (data-dependent shapes from an onnxruntime run on random inputs)")
    return cost
