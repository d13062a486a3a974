"""``edgeradar export --precision fp32|fp16|int8``: the detector graph's arithmetic.

Only the detector graph (``model.onnx``) changes precision. The preprocessing graphs (P3DP,
percentile, CA-CFAR, MF-KDE and the other point methods) stay float32 and keep the strict
parity check: they choose which points exist (a top-k of powers, a density threshold, cell
indices), so a rounding there is a different point cloud, not a slightly different number,
and they hold no learned weights to gain from. Inside the detector the pillarization (cell
indices from coordinates, the pillar table, its sort and scatter) stays float32 too; what
changes is the learned part: the convolutions, linear maps and attention products and what
follows them.

- ``fp32``: the exported graph as it is (the default).
- ``fp16``: onnxruntime's own float16 converter (``onnxruntime.transformers.float16``, the
  one onnxconverter-common ships; no extra dependency) with the graph's inputs and outputs
  kept float32. Converted: every node that takes, directly or through other nodes, the
  output of a convolution, linear map or matrix product (:data:`WEIGHTED_OPS`); not the
  pillarization before them (coordinates of 100 m in float16 are 0.06 m apart), nor
  scatters that add (onnxruntime's CPU kernels refuse float16 there).
- ``int8``: onnxruntime's static quantization (``onnxruntime.quantization.quantize_static``)
  in the QDQ format: int8 weights per output channel, uint8 activations with ranges
  calibrated on detector inputs of training frames (:mod:`.calibration`; min-max, or
  ``--calibration-method percentile``: :data:`CALIBRATION_METHODS`), for the
  convolutions (:data:`INT8_OPS`) except the head's output layers (:func:`output_layers`, the
  convolutions that write the score, box and direction maps, kept float32: on the
  simulator's PointPillars + MF-KDE quantizing them too cost 3.6 BEV AP points, keeping them
  0.3; docs/export.md#precision); onnxruntime fuses each QuantizeLinear / DequantizeLinear
  pair around a convolution into ``QLinearConv`` when it loads the graph.

Lower precisions cannot meet float32's parity tolerances; their check is
:data:`LOWER_PRECISION_BOUNDS` (:func:`.parity.check_parity`), reported under
``parity.lower_precision``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import sys
from pathlib import Path
from typing import Callable

import numpy as np
import onnx

from edgeradar.registry import Registry
from edgeradar_runtime.bundle_format import MODEL_INPUTS

WEIGHTED_OPS = ("Conv", "ConvTranspose", "Gemm", "MatMul")
# int8: the convolutions only. Quantizing the linear maps and attention products too made the
# RadarPillar-Net detector 1.13x slower than float32 on onnxruntime's CPU provider (their
# QuantizeLinear / DequantizeLinear around small per-point matrices cost more than the
# integer products save); convolutions alone: 0.91x (docs/export.md#precision).
INT8_OPS = ("Conv", "ConvTranspose")
# --calibration-method (names: bundle_format.CALIBRATION_METHODS) -> onnxruntime's CalibrationMethod and the
# options passed with it, set here rather than left to onnxruntime's defaults. minmax: each tensor's observed
# range. percentile: +-the PERCENTILE-th percentile of |x| over a histogram of the frames, within the observed
# range (for the non-negative activations after a ReLU: [0, that percentile]); rare outliers no longer
# stretch the range
PERCENTILE = 99.999
ONNXRUNTIME_CALIBRATION = {
    "minmax": ("MinMax", {}),
    "percentile": ("Percentile", {"CalibPercentile": PERCENTILE, "CalibTensorRangeSymmetric": True}),
}


@dataclasses.dataclass(frozen=True)
class LowerPrecisionBounds:
    """What export requires of a lower-precision detector against the float32 torch model, on the parity frames.

    - ``score_atol``: largest difference of any anchor's score (sigmoid of ``cls_logits``);
    - ``confident_recall``: the share of the torch model's *confident* boxes (score at least
      the threshold + ``score_atol``, so within the score bound they cannot fall below the
      threshold) that the bundle finds too, a box matched to one whose BEV centre lies within
      ``match_m`` (one to one, nearest first). Boxes nearer the threshold may come and go
      with any rounding; their share is reported (``box_agreement``) but not bounded.
    """

    score_atol: float
    confident_recall: float
    match_m: float = 0.5

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Calibration:
    """What int8 calibrates on: detector inputs (``(N, C)`` float32 points) and a :data:`CALIBRATION_METHODS` name."""

    frames: list
    method: str  # checked by export_bundle before any work


@dataclasses.dataclass(frozen=True)
class Precision:
    """One ``--precision``: how the detector graph is rewritten and what its parity check requires."""

    name: str
    convert: Callable[[Path, Calibration | None], dict] | None  # rewrites model.onnx in place; returns the details
    needs_calibration: bool
    bounds: LowerPrecisionBounds | None                  # None: float32 parity tolerances
    description: str


@contextlib.contextmanager
def _quiet_quantizer():
    """onnxruntime's quantizer logs advice on the root logger ('consider pre-processing') and its histogram
    calibrators print their progress to stdout, where it would break ``--json``: the advice is dropped and the
    progress goes to stderr; errors still raise. Both are process-wide while it runs (``sys.stdout`` and the
    root logger's level): another thread's prints go to stderr meanwhile."""
    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        root.setLevel(level)


def _weighted_descendants(graph: onnx.GraphProto) -> set[str]:
    """Names of the nodes that are weighted ops or read (transitively) what one wrote (graph nodes are topologically sorted)."""
    tainted: set[str] = set()
    names = set()
    for node in graph.node:
        if node.op_type in WEIGHTED_OPS or any(i in tainted for i in node.input):
            names.add(node.name)
            tainted.update(node.output)
    return names


def _adds_by_scatter(node: onnx.NodeProto) -> bool:
    if node.op_type not in ("ScatterND", "ScatterElements"):
        return False
    reduction = next((a.s.decode() for a in node.attribute if a.name == "reduction"), "none")
    return reduction != "none"


def _drop_float16_round_trips(graph: onnx.GraphProto) -> int:
    """Cast(X -> float16) -> Cast(-> float32) becomes Cast(X -> float32); returns how many.

    The converter casts every output of a kept-float32 node to float16 and back at the next
    kept node: in the pillarization that rounded coordinates to float16 (0.06 m at 100 m)
    on the way between two float32 nodes.
    """
    producer = {o: n for n in graph.node for o in n.output}
    outputs = {o.name for o in graph.output}
    rewired = 0
    for node in graph.node:
        first = producer.get(node.input[0]) if node.op_type == "Cast" else None
        if first is None or first.op_type != "Cast":
            continue
        if _cast_to(first) == onnx.TensorProto.FLOAT16 and _cast_to(node) == onnx.TensorProto.FLOAT:
            node.input[0] = first.input[0]
            rewired += 1
    used = {i for n in graph.node for i in n.input} | outputs
    keep = [n for n in graph.node if n.op_type != "Cast" or any(o in used for o in n.output)]
    del graph.node[:]
    graph.node.extend(keep)
    return rewired


def _cast_to(node: onnx.NodeProto) -> int:
    return next(a.i for a in node.attribute if a.name == "to")


def to_fp16(model_path: Path, calibration: Calibration | None = None) -> dict:
    from onnxruntime.transformers.float16 import DEFAULT_OP_BLOCK_LIST, convert_float_to_float16
    from onnxruntime.transformers.onnx_model import OnnxModel

    model = onnx.load(str(model_path))
    convert = _weighted_descendants(model.graph)
    block = [n.name for n in model.graph.node if n.name not in convert or _adds_by_scatter(n)]
    half = convert_float_to_float16(model, keep_io_types=True, node_block_list=block,
                                    op_block_list=list(DEFAULT_OP_BLOCK_LIST))
    round_trips = _drop_float16_round_trips(half.graph)
    OnnxModel.graph_topological_sort(half.graph)  # the converter appends its casts after their readers
    del half.graph.value_info[:]  # the converter leaves some stale (float32 where it wrote float16); inferred anew
    onnx.save(half, str(model_path))
    return {"converter": "onnxruntime.transformers.float16 (keep_io_types)",
            "nodes_float16": len(model.graph.node) - len(block), "nodes_float32": len(block),
            "float16_round_trips_removed": round_trips,
            "casts": sum(n.op_type == "Cast" for n in half.graph.node)}


def _calibration_reader(frames: list[np.ndarray]):
    """onnxruntime's CalibrationDataReader over detector inputs (``(N, C)`` float32 point arrays)."""
    from onnxruntime.quantization import CalibrationDataReader

    class Frames(CalibrationDataReader):
        def __init__(self):
            self._it = iter(frames)

        def get_next(self):
            pts = next(self._it, None)
            if pts is None:
                return None
            pts = np.ascontiguousarray(pts, dtype=np.float32)
            return {MODEL_INPUTS[0]: pts, MODEL_INPUTS[1]: np.ones(len(pts), dtype=bool)}

    return Frames()


def output_layers(graph: onnx.GraphProto) -> list[str]:
    """The weighted nodes whose result reaches a graph output through no other weighted node (the head's last layers)."""
    outputs = {o.name for o in graph.output}
    readers: dict[str, list[onnx.NodeProto]] = {}
    for node in graph.node:
        for i in node.input:
            readers.setdefault(i, []).append(node)
    reaches: dict[str, bool] = {}

    def reaches_output(tensor: str) -> bool:
        if tensor not in reaches:
            reaches[tensor] = tensor in outputs or any(
                n.op_type not in WEIGHTED_OPS and any(reaches_output(o) for o in n.output)
                for n in readers.get(tensor, []))
        return reaches[tensor]

    return [n.name for n in graph.node if n.op_type in WEIGHTED_OPS and any(reaches_output(o) for o in n.output)]


def to_int8(model_path: Path, calibration: Calibration | None = None) -> dict:
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static

    if calibration is None or not calibration.frames:
        raise ValueError("int8 quantization needs calibration frames")
    method, options = ONNXRUNTIME_CALIBRATION[calibration.method]
    out = model_path.with_name(model_path.stem + ".int8.onnx")
    keep_float = output_layers(onnx.load(str(model_path), load_external_data=False).graph)
    with _quiet_quantizer():
        quantize_static(str(model_path), str(out), _calibration_reader(calibration.frames),
                        quant_format=QuantFormat.QDQ, op_types_to_quantize=list(INT8_OPS), per_channel=True,
                        activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                        calibrate_method=getattr(CalibrationMethod, method), nodes_to_exclude=keep_float,
                        extra_options=options)
    out.replace(model_path)
    ops = [n.op_type for n in onnx.load(str(model_path), load_external_data=False).graph.node]
    return {"quantizer": "onnxruntime.quantization.quantize_static", "format": "QDQ",
            "weights": "int8, per output channel", "activations": "uint8, per tensor",
            "calibration_method": calibration.method,
            "onnxruntime_calibration": {"method": method, **options},
            "op_types": list(INT8_OPS), "float32_nodes": keep_float,
            "quantize_nodes": ops.count("QuantizeLinear")}


PRECISION_METHODS: Registry[Precision] = Registry("precision")
PRECISION_METHODS.register("fp32", Precision("fp32", None, False, None, "float32 throughout"))
PRECISION_METHODS.register("fp16", Precision(
    "fp16", to_fp16, False, LowerPrecisionBounds(score_atol=0.01, confident_recall=0.95),
    "float16 detector after the pillarization; inputs, outputs and the pillarization float32"))
PRECISION_METHODS.register("int8", Precision(
    "int8", to_int8, True, LowerPrecisionBounds(score_atol=0.15, confident_recall=0.8),
    "static int8 (QDQ) convolutions, the head's output convolutions kept float32, calibrated on training frames"))
