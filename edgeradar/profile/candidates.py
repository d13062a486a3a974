"""Candidates (bundles, checkpoints, bare ONNX files): their graphs counted at a frame and at capacity.

Every candidate is counted twice, both labelled:

- at its **representative frame**: for a bundle or checkpoint a simulated frame of its kind
  (seed 0 of the export parity frames: a full-size K-Radar tensor, or a multi-frame point
  history), pushed through its own preprocessing; for a bare ONNX file its declared shapes
  with the symbolic dims stated (``--dim NAME=N``);
- at **capacity**: the detector fed ``max_pillars`` occupied pillars of
  ``max_points_per_pillar`` points each (the graph's largest load); point preprocessing fed
  every frame slot full (the current frame's points resampled with 5 cm jitter). A tensor
  preprocessing graph has one fixed shape, so its capacity is its frame.

The detectors' pillar tables hold the frame's occupied pillars (a data-dependent dim), so
the two counts differ; shapes come from running (or tracing) the graph at each input, so
nothing here is tied to a fixed pillar count.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable

import numpy as np

from edgeradar_runtime.bundle_format import MODEL_INPUTS, POINT_INPUTS, POINT_OUTPUTS, TENSOR_INPUT

from ..errors import FormatError
from ..geometry import Roi
from ..models import GridConfig
from .cost import GraphCost

FRAME_SEED = 0
JITTER_M = 0.05


@dataclasses.dataclass
class Counted:
    name: str
    path: str
    kind: str                       # "bundle" | "checkpoint" | "onnx"
    model: str | None
    preprocess: str | None
    frame: dict[str, GraphCost]     # graph -> cost at the representative frame
    capacity: dict[str, GraphCost]  # graph -> cost at capacity
    stages: dict[str, Callable[[], object]]  # for measuring here, in order
    timing: str                     # what the stages run (onnxruntime or torch)


def discover(paths: list[Path]) -> list[Path]:
    """The candidates given, or every bundle (folder with manifest.json) under the current folder."""
    if paths:
        return list(paths)
    found = sorted(p.parent for p in Path(".").rglob("manifest.json") if (p.parent / "model.onnx").is_file())
    if not found:
        raise FormatError("profile: no candidates given and no bundle (folder with manifest.json) under the "
                          "current folder")
    return found


NOT_CANDIDATES = (".json", ".toml", ".html", ".npy", ".mat")  # what a profile command line holds besides candidates


def kind_of(path: Path) -> str:
    if path.is_dir():
        if not (path / "manifest.json").is_file():
            raise FormatError(f"{path}: a folder without manifest.json (not an edgeradar bundle)")
        return "bundle"
    if path.suffix == ".onnx":
        return "onnx"
    if not path.exists():
        raise FormatError(f"{path}: candidate not found")
    if path.suffix in NOT_CANDIDATES:  # e.g. a second file after --measured, which takes one per flag
        raise FormatError(f"{path}: a {path.suffix} file is not a candidate (a checkpoint, a bundle folder or a "
                          f".onnx file); --measured and --eval take one file each, repeated per file")
    return "checkpoint"


def occupied_pillars(points: np.ndarray, mask: np.ndarray, grid: GridConfig, roi: Roi) -> int:
    ny, nx = grid.shape(roi)
    (x0, _), (y0, _) = grid.ranges(roi)
    ix = np.floor((points[:, 0] - x0) / grid.pillar_size_m)
    iy = np.floor((points[:, 1] - y0) / grid.pillar_size_m)
    ok = np.asarray(mask, bool) & (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    return int(len(np.unique(iy[ok] * nx + ix[ok])))


def capacity_points(grid: GridConfig, roi: Roi, sample: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``max_pillars`` pillar cells inside the ROI, ``max_points_per_pillar`` points each.

    Coordinates at the cell centres (mid-height); the other feature columns take the
    median of the representative frame's valid points.
    """
    ny, nx = grid.shape(roi)
    (x0, _), (y0, _) = grid.ranges(roi)
    iy, ix = np.divmod(np.arange(nx * ny), nx)
    xyz = np.column_stack([x0 + (ix + 0.5) * grid.pillar_size_m, y0 + (iy + 0.5) * grid.pillar_size_m,
                           np.full(nx * ny, 0.5 * (roi.z_min_m + roi.z_max_m))])
    xyz = xyz[roi.contains(xyz)][:grid.max_pillars]
    valid = sample[np.asarray(mask, bool)]
    rest = np.median(valid[:, 3:], axis=0) if len(valid) else np.zeros(sample.shape[1] - 3)
    pts = np.column_stack([xyz, np.tile(rest, (len(xyz), 1))]).astype(np.float32)
    return np.repeat(pts, grid.max_points_per_pillar, axis=0)


def _full_history(history, max_points: int):
    from edgeradar_runtime import Frame

    rng = np.random.default_rng(FRAME_SEED)
    out = []
    for f in history:
        pts = np.resize(f.points, (max_points, 5)).copy()
        pts[:, :3] += rng.normal(0, JITTER_M, (max_points, 3)).astype(np.float32)
        out.append(Frame(pts, f.pose, f.timestamp))
    return out


def _axes(spec: dict, shape):
    from edgeradar.data.axes import RadarAxes, kradar_axes

    a = spec.get("axes")
    if a is None:
        axes = kradar_axes()
    else:
        axes = RadarAxes(*(np.asarray(a[k]) for k in ("doppler_mps", "range_m", "azimuth_deg", "elevation_deg")))
    if shape is not None and tuple(axes.shape) != tuple(shape):
        raise FormatError(f"bundle reads tensors of shape {tuple(shape)} but carries no axes for it")
    return axes


def _frame_label(points, mask, grid, roi, what: str) -> str:
    n = int(np.asarray(mask, bool).sum())
    return (f"{what}: {n} points, {occupied_pillars(points, mask, grid, roi)} pillars occupied "
            f"(capacity {grid.max_pillars})")


def _capacity_label(grid: GridConfig, model: str) -> str:
    from edgeradar.models import MODELS

    label = f"capacity: {grid.max_pillars} pillars x {grid.max_points_per_pillar} points"
    bound = MODELS.get(model).capacity_bound
    return label if bound is None else f"{label} (not a bound for {model}: {bound})"


def count_bundle(bundle: Path) -> Counted:
    from edgeradar.export.parity import simulated_point_histories, simulated_tensor_frames
    from edgeradar_runtime import Pipeline, pack_frames, postprocess

    from .onnx_counting import count_onnx, load_model, run_with_shapes

    pipe = Pipeline(bundle)
    man = pipe.manifest
    pre_spec, grid, roi = man["preprocess"], GridConfig.from_dict(man["model"]["grid"]), Roi.from_dict(man["roi"])
    pre_graph = load_model(bundle / pre_spec["graph"])
    det_graph = load_model(bundle / man["model"]["graph"])
    if pipe.kind == "points":
        n, p = pre_spec["frames"], pre_spec["max_points"]
        history = simulated_point_histories(n, (FRAME_SEED,), p)[0]
        pre_feeds = pack_frames(history, n, p)
        pre_cap_feeds = pack_frames(_full_history(history, p), n, p)
        pre_cap_label = f"capacity: {n} frames x {p} points (resampled, {JITTER_M} m jitter)"
        what = f"simulated {n}-frame history (seed {FRAME_SEED})"
    else:
        axes = _axes(pre_spec, pre_spec.get("shape"))
        pre_feeds = {TENSOR_INPUT: simulated_tensor_frames(axes, (FRAME_SEED,))[0]}
        pre_cap_feeds, pre_cap_label = None, "capacity: the same fixed tensor shape"
        what = f"simulated {'x'.join(map(str, axes.shape))} tensor (seed {FRAME_SEED})"
    pre_shapes, pre_out = run_with_shapes(pre_graph, pre_feeds)
    points = pre_out[pre_spec["outputs"][0]["name"]]
    mask = pre_out[POINT_OUTPUTS[1]] if POINT_OUTPUTS[1] in pre_out else np.ones(len(points), bool)
    det_feeds = dict(zip(MODEL_INPUTS, (points, mask)))
    label = _frame_label(points, mask, grid, roi, what)
    cap = capacity_points(grid, roi, points, mask)
    frame = {"preprocess": count_onnx(pre_graph, pre_shapes, "preprocess", what),
             "detector": count_onnx(det_graph, run_with_shapes(det_graph, det_feeds)[0], "detector", label)}
    cap_feeds = dict(zip(MODEL_INPUTS, (cap, np.ones(len(cap), bool))))
    if pre_cap_feeds is None:  # one fixed input shape: capacity is the frame
        pre_cap = dataclasses.replace(frame["preprocess"], frame=pre_cap_label)
    else:
        pre_cap = count_onnx(pre_graph, run_with_shapes(pre_graph, pre_cap_feeds)[0], "preprocess", pre_cap_label)
    capacity = {"preprocess": pre_cap,
                "detector": count_onnx(det_graph, run_with_shapes(det_graph, cap_feeds)[0], "detector",
                                       _capacity_label(grid, man["model"]["name"]))}
    heads: list = []
    stages = {"preprocess": lambda: pipe.pre.run(None, pre_feeds),
              "detector": lambda: heads.__setitem__(slice(None), pipe.model.run(None, det_feeds)),
              "postprocess": lambda: postprocess(heads[0], heads[1], heads[2], pipe.anchors, pipe.post)}
    return Counted(bundle.name, str(bundle), "bundle", man["model"]["name"], pre_spec["method"], frame, capacity,
                   stages, "onnxruntime (the bundle's graphs, edgeradar_runtime post-processing)")


def count_checkpoint(path: Path) -> Counted:
    import torch

    from edgeradar.export.parity import simulated_point_histories, parity_frames
    from edgeradar.predict import Predictor
    from edgeradar.preprocess.point_methods import point_module
    from edgeradar.preprocess.tensor_methods import tensor_module
    from edgeradar_runtime import pack_frames
    from edgeradar_runtime.bundle_format import DEFAULT_MAX_POINTS

    from .counting import count_module

    pred = Predictor(path)
    ck, spec = pred.ckpt, pred.spec
    grid, roi = GridConfig.from_dict(ck["model"]["grid"]), Roi.from_dict(ck["model"]["roi"])
    if spec["kind"] == "tensor":
        axes = _axes(spec, None)
        fr = parity_frames(ck, axes, (FRAME_SEED,))[0]
        pre = tensor_module(axes, spec["method"], pred.pre_config, input_kind="tensor",
                            with_density=spec["with_density"], roi=roi)
        pre_in = (torch.as_tensor(fr["tensor"]),)
        pre_cap_in, pre_cap_label = None, "capacity: the same fixed tensor shape"
        what = f"simulated {'x'.join(map(str, axes.shape))} tensor (seed {FRAME_SEED})"
    else:
        n = pred.pre_config.frames
        fr = parity_frames(ck, None, (FRAME_SEED,))[0]
        pre = point_module(spec["method"], pred.pre_config, roi=roi)
        pre_in = tuple(torch.as_tensor(fr["packed"][k]) for k in POINT_INPUTS)
        history = simulated_point_histories(n, (FRAME_SEED,), DEFAULT_MAX_POINTS)[0]
        full = pack_frames(_full_history(history, DEFAULT_MAX_POINTS), n, DEFAULT_MAX_POINTS)
        pre_cap_in = tuple(torch.as_tensor(full[k]) for k in POINT_INPUTS)
        pre_cap_label = f"capacity: {n} frames x {DEFAULT_MAX_POINTS} points (resampled, {JITTER_M} m jitter)"
        what = f"simulated {n}-frame history (seed {FRAME_SEED})"
    pts = np.ascontiguousarray(fr["model_points"], dtype=np.float32)
    mask = np.ones(len(pts), bool)
    cap = capacity_points(grid, roi, pts, mask)
    det_in = (torch.as_tensor(pts), torch.as_tensor(mask))
    frame = {"preprocess": count_module(pre, pre_in, "preprocess", what),
             "detector": count_module(pred.model, det_in, "detector", _frame_label(pts, mask, grid, roi, what))}
    if pre_cap_in is None:  # one fixed input shape: capacity is the frame
        pre_cap = dataclasses.replace(frame["preprocess"], frame=pre_cap_label)
    else:
        pre_cap = count_module(pre, pre_cap_in, "preprocess", pre_cap_label)
    capacity = {"preprocess": pre_cap,
                "detector": count_module(pred.model, (torch.as_tensor(cap), torch.ones(len(cap), dtype=torch.bool)),
                                         "detector", _capacity_label(grid, ck["model"]["name"]))}

    def run(module, inputs):
        with torch.inference_mode():
            return module(*inputs)
    stages = {"preprocess": lambda: run(pre, pre_in), "detector": lambda: run(pred.model, det_in)}
    return Counted(path.stem, str(path), "checkpoint", ck["model"]["name"], spec["method"], frame, capacity, stages,
                   "torch (the checkpoint's modules; export it to measure the onnxruntime graphs)")


def count_bare_onnx(path: Path, dims: dict[str, int]) -> Counted:
    import onnxruntime as ort

    from .onnx_counting import count_onnx_file, load_model, random_feeds

    cost = count_onnx_file(path, dims=dims)
    feeds = random_feeds(load_model(path), dims)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return Counted(path.stem, str(path), "onnx", None, None, {"detector": cost}, {"detector": cost},
                   {"detector": lambda: sess.run(None, feeds)},
                   "onnxruntime on random inputs at the stated dims (no preprocessing graph)")


def count_candidate(path: Path, dims: dict[str, int] | None = None) -> Counted:
    kind = kind_of(Path(path))
    if kind == "bundle":
        return count_bundle(Path(path))
    if kind == "onnx":
        return count_bare_onnx(Path(path), dims or {})
    return count_checkpoint(Path(path))
