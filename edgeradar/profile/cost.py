"""What a counted graph costs: the record both counters (torch and ONNX) fill in.

``macs`` are multiply-accumulates of the dot-product ops (convolutions of any
dimension, transposed convolutions, linear layers, matrix products, einsum): fvcore's
convention, one fused multiply-add = 1 (``torch.utils.flop_counter`` counts 2).
Every other op is classified, never silently zero:

- ``elementwise``: arithmetic without a dot product (activations, normalisations,
  softmax, comparisons, reductions, the MF-KDE pair terms); one per output element (a
  reduction: per input element);
- ``movement``: ops that only move or index data (reshape, gather, the scatter into the
  BEV canvas, concatenation, casts);
- anything else is ``uncounted`` and listed by name.

``bytes_moved`` adds, for every op, the bytes of its inputs and outputs: the traffic of an
unfused execution where each op reads its inputs from memory and writes its outputs
back (the roofline estimate's assumption).
"""

from __future__ import annotations

import collections
import dataclasses

# one home for the op classes of both counters (aten names for torch, ONNX op types)
ELEMENTWISE_ATEN = frozenset(
    "add sub mul div rsub neg abs relu gelu sigmoid tanh softmax log_softmax log log10 log2 exp sqrt rsqrt pow "
    "atan2 atan cos sin floor ceil round clamp clamp_min clamp_max where ge gt le lt eq ne __and__ __or__ "
    "bitwise_not bitwise_and bitwise_or logical_not logical_and max min amax amin sum mean any all cumsum "
    "batch_norm layer_norm group_norm instance_norm masked_fill isnan isinf isfinite sign square reciprocal minimum "
    "maximum floor_divide remainder max_pool1d max_pool2d max_pool3d "
    "scatter_add index_add erf".split())
REDUCTION_ATEN = frozenset("sum mean max min amax amin any all".split())
# windowed maxima: one compare per output element and window position (the kernel's volume)
WINDOWED_ATEN = frozenset("max_pool1d max_pool2d max_pool3d".split())
WINDOWED_ONNX = frozenset(("MaxPool",))
MOVEMENT_ATEN = frozenset(
    "slice select unbind stack cat reshape view transpose permute unsqueeze squeeze flatten expand expand_as "
    "contiguous to type_as size Int ScalarImplicit IntImplicit FloatImplicit zeros ones full zeros_like ones_like "
    "full_like empty empty_like arange index index_put index_put_ scatter scatter_ gather argsort sort topk "
    "numpy_T t repeat clone detach copy_ lift_fresh alias split chunk new_zeros new_full new_ones "
    "scalar_tensor nonzero masked_select pad constant_pad_nd index_select narrow".split())
MAC_ONNX = frozenset(("Conv", "ConvTranspose", "Gemm", "MatMul", "Einsum"))
ELEMENTWISE_ONNX = frozenset(
    "Add Sub Mul Div Neg Abs Relu Gelu Sigmoid Tanh Softmax LogSoftmax Log Exp Sqrt Reciprocal Pow Erf Atan Cos Sin "
    "Floor Ceil Round Clip Where Greater GreaterOrEqual Less LessOrEqual Equal And Or Not Xor IsNaN IsInf Sign "
    "Max Min Mean Sum CumSum BatchNormalization LayerNormalization GroupNormalization InstanceNormalization "
    "ReduceSum ReduceMax ReduceMin ReduceMean ReduceProd ReduceL2 ArgMax ArgMin TopK LeakyRelu HardSigmoid "
    "Mod BitShift Selu Elu Softplus Trilu MaxPool".split())
REDUCTION_ONNX = frozenset(
    "ReduceSum ReduceMax ReduceMin ReduceMean ReduceProd ReduceL2 ArgMax ArgMin CumSum TopK".split())
MOVEMENT_ONNX = frozenset(
    "Reshape Transpose Gather GatherND GatherElements ScatterND ScatterElements Scatter Concat Slice Squeeze "
    "Unsqueeze Expand Cast CastLike Shape Size Range ConstantOfShape Constant Identity Tile Split Pad NonZero Flatten "
    "Compress OneHot Resize Upsample DepthToSpace SpaceToDepth".split())
MAC_ATEN = frozenset("_convolution conv1d conv2d conv3d conv_transpose1d conv_transpose2d conv_transpose3d linear "
                     "addmm mm bmm baddbmm matmul einsum".split())


@dataclasses.dataclass
class NodeCost:
    """One op of a graph: its class, MACs, arithmetic elements and bytes read + written."""

    op: str
    kind: str          # "macs" | "elementwise" | "movement" | "uncounted"
    macs: int = 0
    elements: int = 0
    bytes: int = 0


@dataclasses.dataclass
class GraphCost:
    """Counts of one graph (detector or preprocessing) at one input (``frame`` says which)."""

    graph: str                 # "detector" | "preprocess"
    frame: str                 # e.g. "measured frame: 812 points" or "capacity: 6000 pillars"
    counter: str               # "fvcore" | "onnx"
    params: int
    nodes: list[NodeCost]
    param_note: str = ""
    other_initializer_values: int = 0
    weight_bytes: int = 0      # parameters, buffers and constants the graph holds

    @property
    def largest_op_bytes(self) -> int:
        return max((n.bytes for n in self.nodes), default=0)

    @property
    def memory_mb(self) -> float:
        """Lower bound on peak memory: the weights plus the largest op's inputs and outputs."""
        return (self.weight_bytes + self.largest_op_bytes) / 1e6

    @property
    def macs(self) -> int:
        return int(sum(n.macs for n in self.nodes))

    @property
    def elementwise(self) -> int:
        return int(sum(n.elements for n in self.nodes if n.kind == "elementwise"))

    @property
    def bytes_moved(self) -> int:
        return int(sum(n.bytes for n in self.nodes))

    def macs_by_op(self) -> dict[str, int]:
        out: collections.Counter = collections.Counter()
        for n in self.nodes:
            if n.kind == "macs":
                out[n.op] += n.macs
        return dict(out)

    def uncounted(self) -> dict[str, int]:
        """Ops no rule classifies: op -> occurrences (counted as nothing, and said so)."""
        return dict(collections.Counter(n.op for n in self.nodes if n.kind == "uncounted"))

    def to_dict(self) -> dict:
        return {"graph": self.graph, "frame": self.frame, "counter": self.counter, "params": self.params,
                "macs": self.macs, "elementwise_ops": self.elementwise, "bytes_moved": self.bytes_moved,
                "memory_mb": self.memory_mb, "macs_by_op": self.macs_by_op(), "uncounted_ops": self.uncounted(),
                **({"params_note": self.param_note} if self.param_note else {}),
                **({"other_initializer_values": self.other_initializer_values} if self.counter == "onnx" else {})}


def classify(op: str, macs_ops: frozenset, elementwise_ops: frozenset, movement_ops: frozenset) -> str:
    if op in macs_ops:
        return "macs"
    if op in elementwise_ops:
        return "elementwise"
    if op in movement_ops:
        return "movement"
    return "uncounted"
