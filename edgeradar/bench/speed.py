"""``edgeradar bench speed``: the preprocessing methods side by side, in one process.

``--only tensor``: on one full-size K-Radar tensor (64 x 256 x 107 x 37 float32):

- ``memory_pass``: ``np.sum`` over the tensor, the floor any method that reads the
  tensor pays;
- per method (P3DP, percentile, CA-CFAR): the numpy/scipy reference (from the 4D
  tensor, Doppler reduction included), the torch module and its ONNX graph in
  onnxruntime.

Contenders run interleaved (A B C A B C ...) so drift hits all alike; medians are
reported with ratios to the memory pass and to the reference.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from ..data.axes import kradar_axes
from ..preprocess.tensor_methods import TENSOR_METHODS, extract_points, tensor_module
from ..sim import SceneModel, SequenceScene, TensorRenderer, weather_model
from ..sim.dataset import frame_rng, scene_rng
from .common import machine_info


def _interleaved(contenders: dict, repeat: int, warmup: int = 1) -> dict:
    for _ in range(warmup):
        for fn in contenders.values():
            fn()
    times = {name: [] for name in contenders}
    for _ in range(repeat):
        for name, fn in contenders.items():
            t0 = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - t0) * 1000)
    return {name: {"median_ms": statistics.median(t), "min_ms": min(t), "max_ms": max(t)} for name, t in times.items()}


def bench_tensor(repeat: int = 7, seed: int = 0, exporter: str = "dynamo", methods=None) -> dict:
    from edgeradar.export import export_module, onnx_session

    axes = kradar_axes()
    scene = SequenceScene(SceneModel(), 1, scene_rng(seed, 0))
    drae, _ = TensorRenderer(axes).render(scene.frame(0), weather_model("normal"), frame_rng(seed, 0, 0))
    x = torch.as_tensor(drae)
    methods = list(methods or TENSOR_METHODS.names())
    contenders = {"memory_pass": lambda: np.sum(drae)}
    with tempfile.TemporaryDirectory() as tmp:
        sessions = {}
        for m in methods:
            module = tensor_module(axes, m)
            path = export_module(module, (x,), Path(tmp) / f"{m}.onnx", input_names=["tensor"],
                                 output_names=["points", "invalid"], exporter=exporter)
            sessions[m] = onnx_session(path)

            def torch_run(module=module):
                with torch.inference_mode():
                    module(x)

            contenders[f"{m}/reference"] = lambda m=m: extract_points(drae, axes, m, backend="reference")
            contenders[f"{m}/torch"] = torch_run
            contenders[f"{m}/onnx"] = lambda s=sessions[m]: s.run(None, {"tensor": drae})
        timings = _interleaved(contenders, repeat)
    mem = timings["memory_pass"]["median_ms"]
    out = {"benchmark": "speed", "only": "tensor", "shape": list(axes.shape), "exporter": exporter,
           "repeat": repeat, "machine": machine_info(), "memory_pass_ms": mem, "methods": {}}
    for m in methods:
        ref, tor, onx = (timings[f"{m}/{k}"]["median_ms"] for k in ("reference", "torch", "onnx"))
        out["methods"][m] = {
            "reference_ms": ref, "torch_ms": tor, "onnx_ms": onx,
            "onnx_vs_memory_pass": onx / mem, "reference_vs_memory_pass": ref / mem,
            "torch_vs_memory_pass": tor / mem, "onnx_speedup_vs_reference": ref / onx,
        }
    out["timings"] = timings
    return out
