"""Half-precision weights: ``--fp16-weights``.

Every float32 initializer of at least ``min_elements`` values (the convolution and linear
weights; not the small constants of the pillarization, which float16 cannot hold) is
stored as float16 and cast back to float32 where it is used: the file halves while
onnxruntime's CPU kernels (float32) still run it; fp16 compute belongs to GPU / TensorRT
targets. The exporter folds batch norms into the weights, so the rounding cannot be
replayed on the torch side: parity of an fp16 bundle is checked against the float32 torch
model at fp16 tolerances (:data:`FP16_TOLERANCE`).
"""

from __future__ import annotations

import numpy as np
import onnx
from onnx import helper, numpy_helper


FP16_TOLERANCE = {"atol": 1e-2, "rtol": 1e-2, "boxes_atol": 2e-2}


def fp16_weights(model: onnx.ModelProto, min_elements: int = 1024) -> onnx.ModelProto:
    graph = model.graph
    new_inits, casts = [], []
    for init in graph.initializer:
        if init.data_type == onnx.TensorProto.FLOAT and int(np.prod(init.dims)) >= min_elements:
            arr = numpy_helper.to_array(init).astype(np.float16)
            half = numpy_helper.from_array(arr, name=init.name + "__fp16")
            new_inits.append(half)
            casts.append(helper.make_node("Cast", [half.name], [init.name], to=onnx.TensorProto.FLOAT,
                                          name=init.name + "__cast"))
        else:
            new_inits.append(init)
    del graph.initializer[:]
    graph.initializer.extend(new_inits)
    nodes = list(graph.node)
    del graph.node[:]
    graph.node.extend(casts + nodes)
    return model
