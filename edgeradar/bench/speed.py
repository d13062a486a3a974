"""``edgeradar bench speed``: the preprocessing methods side by side, in one process.

``--only tensor``: on one full-size K-Radar tensor (64 x 256 x 107 x 37 float32):

- ``memory_pass``: ``np.sum`` over the tensor, the floor any method that reads the
  tensor pays;
- per method (P3DP, percentile, CA-CFAR): the numpy/scipy reference (from the 4D
  tensor, Doppler reduction included), the torch module and its ONNX graph in
  onnxruntime.

``--only points``: MF-KDE at several points per frame (reference, torch, ONNX) and the
log-log slope of cost against points.

``--only detectors``: every registered detector's ONNX graph against torch eager on the
same frame, and the graph's latency against occupied pillars (:func:`bench_detectors`).

``--only nms``: the runtime's rotated NMS in rounds against box by box (:mod:`.nms`).

Contenders run interleaved (A B C A B C ...) so drift hits all alike; medians are
reported with ratios to the memory pass and to the reference.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import torch

from ..data.axes import kradar_axes
from ..preprocess.tensor_methods import TENSOR_METHODS, extract_points, tensor_module
from ..sim import SceneModel, SequenceScene, TensorRenderer, weather_model
from ..sim.dataset import frame_rng, scene_rng
from .common import interleaved, machine_info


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
        timings = interleaved(contenders, repeat)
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


def _bench_frames(points_per_frame: int, seed: int, frames: int = 5):
    """5 frames of a simulated sequence, filled up (or subsampled) to ``points_per_frame`` each.

    Extra points are uniform inside the paper's ROI (clutter), in each frame's own sensor frame.
    """
    from edgeradar_runtime import Frame

    from ..geometry import PAPER_ROI
    from ..sim import render_points
    from ..sim.config import PointSensorModel

    rng = np.random.default_rng(seed)
    scene = SequenceScene(SceneModel(), frames, scene_rng(seed, 0))
    out = []
    for i in range(frames):
        fr = scene.frame(i)
        pts = render_points(fr, PointSensorModel(), weather_model("normal"), frame_rng(seed, 0, i))
        if len(pts) > points_per_frame:
            pts = pts[rng.choice(len(pts), points_per_frame, replace=False)]
        extra = points_per_frame - len(pts)
        if extra > 0:
            lo, hi = PAPER_ROI.as_array()[:3], PAPER_ROI.as_array()[3:]
            xyz = rng.uniform(lo, hi, (extra, 3))
            cols = np.column_stack([xyz, rng.uniform(-15, 5, extra), rng.normal(0, 1, extra)])
            pts = np.concatenate([pts, cols.astype(np.float32)])
        out.append(Frame(pts.astype(np.float32), fr.ego_pose, fr.time_s))
    return out[::-1]  # current first


def bench_points(repeat: int = 7, seed: int = 0, exporter: str = "dynamo", sizes=(300, 1000, 5000),
                 method: str = "mfkde") -> dict:
    """MF-KDE (5 frames) at several points-per-frame: cKDTree reference, torch module, ONNX graph."""
    from edgeradar_runtime import pack_frames

    from edgeradar.export import export_module, onnx_session

    from ..preprocess.point_methods import point_config, point_module, process_frames

    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            frames = _bench_frames(n, seed)
            config = point_config(method)
            module = point_module(method, config)
            inputs = pack_frames(frames, config.frames, n)
            tensors = tuple(torch.as_tensor(inputs[k]) for k in ("points", "counts", "poses", "timestamps"))
            path = export_module(module, tensors, Path(tmp) / f"{method}_{n}.onnx",
                                 input_names=["points", "counts", "poses", "timestamps"],
                                 output_names=["features", "valid"], exporter=exporter)
            sess = onnx_session(path)
            feeds = {k: inputs[k] for k in ("points", "counts", "poses", "timestamps")}

            def torch_run(module=module, tensors=tensors):
                with torch.inference_mode():
                    module(*tensors)

            t = interleaved({
                "reference": lambda frames=frames: process_frames(frames, method, config, backend="reference"),
                "torch": torch_run,
                "onnx": lambda sess=sess, feeds=feeds: sess.run(None, feeds),
            }, repeat)
            aligned = len(process_frames(frames, method, config, backend="reference"))
            results[str(n)] = {"points_per_frame": n, "aligned_points": aligned,
                               **{f"{k}_ms": v["median_ms"] for k, v in t.items()},
                               "onnx_vs_reference": t["onnx"]["median_ms"] / t["reference"]["median_ms"]}
    ms = np.array([[r["aligned_points"], r["reference_ms"], r["onnx_ms"]] for r in results.values()])
    growth = {name: float(np.polyfit(np.log(ms[:, 0]), np.log(ms[:, col]), 1)[0])
              for name, col in (("reference", 1), ("onnx", 2))}
    return {"benchmark": "speed", "only": "points", "method": method, "frames": 5, "exporter": exporter,
            "repeat": repeat, "machine": machine_info(), "methods": results,
            "loglog_slope_vs_points": growth}


OCCUPANCY = (0.1, 0.25, 0.5, 1.0)  # shares of max_pillars occupied in bench_detectors' frames
# a frame with one occupied pillar: what every frame pays whatever it holds (it includes a model's
# dense BEV backbone and head and the grid-sized steps); the rest of a frame's time follows the frame
FLOOR_PILLARS = 1
POINTS_PER_PILLAR = 8              # about what P3DP leaves per occupied pillar on a full-size frame (7.9 measured)


def occupied_frame(grid, roi, pillars: int, features: tuple[str, ...], seed: int = 0) -> np.ndarray:
    """Points in ``pillars`` distinct random BEV cells, :data:`POINTS_PER_PILLAR` per cell (inside the cell)."""
    rng = np.random.default_rng(seed)
    ny, nx = grid.shape(roi)
    (x0, _), (y0, _) = grid.ranges(roi)
    cells = rng.choice(ny * nx, pillars, replace=False)
    cell = np.repeat(cells, POINTS_PER_PILLAR)
    n = len(cell)
    xy = np.column_stack([(cell % nx + rng.uniform(0.05, 0.95, n)) * grid.pillar_size_m + x0,
                          (cell // nx + rng.uniform(0.05, 0.95, n)) * grid.pillar_size_m + y0])
    z = rng.uniform(roi.z_min_m + 0.1, roi.z_max_m - 0.1, n)
    rest = rng.normal(0.0, 1.0, (n, len(features) - 3))
    pts = np.column_stack([xy, z, rest]).astype(np.float32)
    for name, col in (("power", features.index("power") if "power" in features else -1),
                      ("dt", features.index("dt") if "dt" in features else -1)):
        if col >= 0:
            pts[:, col] = np.abs(pts[:, col]) * 1e12 if name == "power" else -0.1 * rng.integers(0, 5, n)
    return pts


def _ratio(num: float, den: float) -> float | None:
    """``num / den``, or None (JSON null) where the denominator is not positive (timing noise)."""
    return num / den if den > 0 else None


def bench_detectors(repeat: int = 5, seed: int = 0, models=None, occupancy=OCCUPANCY,
                    exporter: str = "dynamo") -> dict:
    """Every detector (default config, full-size grid): ONNX graph vs torch eager on the same frame
    at full capacity, and the ONNX graph's latency against occupied pillars.

    Frames: ``occupancy`` shares of ``max_pillars`` occupied, :data:`POINTS_PER_PILLAR` points
    each, on the point features (x, y, z, v_r, rcs, rho, dt: every model reads them). Weights are
    the untrained initial ones (latency does not depend on their values). ``memory_pass_ms``: one
    ``np.sum`` over a full-size K-Radar tensor, in the same run, the yardstick of the real-time
    targets. ``floor_ms``: the whole graph on a frame with :data:`FLOOR_PILLARS` occupied pillar,
    the cost every frame pays (it includes any dense backbone and head, and the grid-sized steps
    of the pillarization: occupancy, cumulative sum, canvas); ``floor_share_at_<lo>_pillars``: the
    floor over the time at the lowest occupancy; ``above_floor_at_<lo>_vs_<hi>_pillars``: the time
    above the floor at the lowest occupancy over the time above it at the highest, the share of
    the frame-dependent cost a sparse frame still pays (slightly negative where timing noise puts
    the lowest occupancy under the floor; null where it puts the highest at or under it).
    """
    from edgeradar.export import export_module, onnx_session

    from ..geometry import PAPER_ROI
    from ..models import MODELS, GridConfig, build_model
    from ..models.features import POINT_FEATURES

    grid = GridConfig()
    names = list(dict.fromkeys(models or MODELS.names()))
    for name in names:
        MODELS.get(name)  # an unknown name is refused before anything is exported
    counts = [max(1, int(round(share * grid.max_pillars))) for share in occupancy]
    # ascending occupancy, so each round runs the frames in one fixed order (a set's order is not one)
    frames = {n: occupied_frame(grid, PAPER_ROI, n, POINT_FEATURES, seed) for n in sorted({FLOOR_PILLARS, *counts})}
    full = frames[max(counts)]
    tensor = np.random.default_rng(seed).exponential(1.0, kradar_axes().shape).astype(np.float32)
    contenders = {"memory_pass": lambda: np.sum(tensor)}
    torch.manual_seed(seed)
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            model = build_model(name, None, POINT_FEATURES, None, grid, PAPER_ROI).eval()
            x = torch.as_tensor(full)
            mask = torch.ones(len(full), dtype=torch.bool)
            path = export_module(model, (x, mask), Path(tmp) / f"{name}.onnx", input_names=["points", "mask"],
                                 output_names=["cls_logits", "box_deltas", "dir_logits", "dropped"],
                                 dynamic_axes={"points": {0: "num_points"}, "mask": {0: "num_points"}},
                                 exporter=exporter)
            sess = onnx_session(path)

            def torch_run(model=model, x=x, mask=mask):
                with torch.inference_mode():
                    model(x, mask)

            for n, pts in frames.items():
                feeds = {"points": pts, "mask": np.ones(len(pts), dtype=bool)}
                contenders[f"{name}/onnx/{n}"] = lambda s=sess, f=feeds: s.run(None, f)
            contenders[f"{name}/torch"] = torch_run   # after its graphs: OpenMP may keep torch's workers spinning
        timings = interleaved(contenders, repeat, warmup=1)
    mem = timings["memory_pass"]["median_ms"]
    out = {"benchmark": "speed", "only": "detectors", "repeat": repeat, "machine": machine_info(),
           "max_pillars": grid.max_pillars, "points_per_pillar": POINTS_PER_PILLAR, "pillars": counts,
           "floor_pillars": FLOOR_PILLARS,
           "memory_pass_ms": mem, "methods": {}}
    lo, hi = min(counts), max(counts)
    for name in names:
        onnx_full = timings[f"{name}/onnx/{hi}"]["median_ms"]
        torch_ms = timings[f"{name}/torch"]["median_ms"]
        onnx_lo = timings[f"{name}/onnx/{lo}"]["median_ms"]
        floor = timings[f"{name}/onnx/{FLOOR_PILLARS}"]["median_ms"]
        row = {"onnx_ms": onnx_full, "torch_ms": torch_ms, "onnx_speedup_vs_torch": torch_ms / onnx_full,
               "onnx_vs_memory_pass": onnx_full / mem,
               f"onnx_ms_at_{lo}_vs_{hi}_pillars": onnx_lo / onnx_full,
               "floor_ms": floor, f"floor_share_at_{lo}_pillars": floor / onnx_lo,
               # the part of the time that follows the frame: above the floor, at lo against hi
               f"above_floor_at_{lo}_vs_{hi}_pillars": _ratio(onnx_lo - floor, onnx_full - floor)}
        for n in counts:
            row[f"onnx_ms_at_{n}_pillars"] = timings[f"{name}/onnx/{n}"]["median_ms"]
        out["methods"][name] = row
    out["timings"] = timings
    return out
