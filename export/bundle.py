"""``edgeradar export model.pt``: a deployable bundle the runtime reads without training code.

The bundle is a folder::

    preprocess.onnx   the checkpoint's preprocessing, parameters baked in
                      tensor methods: DRAE tensor (D, R, A, E) float32 -> points (N, C), invalid ()
                      point methods:  points (F, P, 5), counts (F,), poses (F, 4, 4) f64,
                                      timestamps (F,) f64 -> features (F*P, 7), valid (F*P,)
    model.onnx        the detector, pillarization included: points (M, C) f32, mask (M,) bool ->
                      cls_logits (A, H, W), box_deltas (A*9, H, W), dir_logits (A*2, H, W), dropped (2,)
    manifest.json     format version, I/O (names, dtypes, shapes, dynamic axes named), features, grid,
                      ROI, class, anchors and box coding, post-processing, training summary, sha256 of
                      each file, opset, exporters, versions, parity results
    reference/        ``--reference-frames N``: N simulated input frames and the torch side's boxes
                      on them (:mod:`.reference`), hashed under the manifest's ``reference``

The names (files, graph inputs and outputs, columns, format name and version, box coding)
are ``edgeradar_runtime.bundle_format``'s, the one definition both sides read.

and both graphs carry the key facts as ONNX metadata_props. The folder is built under a
temporary name; after writing, the torch modules and onnxruntime run on simulated frames
(:mod:`.parity`); if any raw output breaks ``allclose(atol=1e-4, rtol=1e-3)`` or the final
boxes differ, the files are kept under ``<out>.failed`` and the export fails.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import onnx
import onnxruntime
import torch

from edgeradar import __version__
from edgeradar._io import check_output, make_temporary_dir, refuse_overlap, replace_dir, write_json
from edgeradar.data.axes import RadarAxes
from edgeradar.geometry import Roi
from edgeradar.preprocess.point_methods import point_config, point_module
from edgeradar.preprocess.tensor_methods import method_config, tensor_module
from edgeradar.train.checkpoint import load_checkpoint, model_from_checkpoint
from edgeradar_runtime.bundle_format import (
    DEFAULT_MAX_POINTS, FORMAT_NAME, FORMAT_VERSION, MANIFEST, MODEL_GRAPH, MODEL_INPUTS, MODEL_OUTPUTS,
    POINT_INPUT_COLUMNS, POINT_INPUTS, POINT_OUTPUTS, PREPROCESS_GRAPH, TENSOR_INPUT, TENSOR_OUTPUTS,
    CALIBRATION_METHODS, DEFAULT_CALIBRATION_METHOD, DEFAULT_PRECISION, box_coding_entry, file_entry,
    precision_entry,
)
from edgeradar_runtime import write_reference

from .calibration import DEFAULT_CALIBRATION_FRAMES, calibration_folder, calibration_frames
from .fp16 import FP16_TOLERANCE, fp16_weights
from .onnx_export import DEFAULT_OPSET, PREFERRED_EXPORTER, ExportError, ParityError, export_module
from .parity import BOX_ATOL, check_parity, parity_frames
from .precision import PRECISION_METHODS, Calibration, Precision
from .reference import REFERENCE_SEED, default_reference_frames, onnx_detector, point_reference, tensor_reference


def checkpoint_axes(ckpt: dict) -> RadarAxes:
    """The radar axes a tensor checkpoint was trained on (K-Radar's when it records none)."""
    a = ckpt["preprocess"].get("axes")
    if a is None:
        from edgeradar.data.axes import kradar_axes

        return kradar_axes()
    return RadarAxes(np.asarray(a["doppler_mps"]), np.asarray(a["range_m"]), np.asarray(a["azimuth_deg"]),
                     np.asarray(a["elevation_deg"]))


def _set_metadata(path: Path, facts: dict) -> None:
    model = onnx.load(str(path))
    del model.metadata_props[:]
    for k, v in facts.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = k, v if isinstance(v, str) else json.dumps(v)
    model.producer_name, model.producer_version = "edgeradar", __version__
    onnx.save(model, str(path))


def _io(path: Path) -> dict:
    model = onnx.load(str(path), load_external_data=False)
    def describe(values):
        out = []
        for v in values:
            t = v.type.tensor_type
            shape = [d.dim_param if d.dim_param else d.dim_value for d in t.shape.dim]
            out.append({"name": v.name, "dtype": onnx.helper.tensor_dtype_to_np_dtype(t.elem_type).name,
                        "shape": shape})
        return out
    return {"inputs": describe(model.graph.input), "outputs": describe(model.graph.output)}


def _write_reference(folder: Path, ckpt: dict, axes, n: int, history_frames: int | None, max_points: int,
                     boxes_atol: float, precision: Precision) -> dict:
    """Simulated reference frames with the training side's boxes, written into ``folder``; the manifest entry.

    The boxes are the torch Predictor's; for a lower-precision bundle the torch
    preprocessing's and the bundle's own detector graph's in onnxruntime (the torch model's
    float32 boxes are not what that graph gives; what ``check`` tells is that a runtime
    reproduces the graph).
    """
    kind = ckpt["preprocess"]["kind"]
    detector, whose = None, "the torch Predictor"
    if precision.bounds is not None:
        detector = onnx_detector(folder / MODEL_GRAPH, ckpt)
        whose = f"the torch preprocessing and the {precision.name} {MODEL_GRAPH} in onnxruntime"
    if kind == "tensor":
        frames, expected = tensor_reference(ckpt, axes, n, detector)
        source = f"simulated tensors (seeds {REFERENCE_SEED}..{REFERENCE_SEED + n - 1}); boxes of {whose}"
    else:
        frames, expected = point_reference(ckpt, n, history_frames, max_points, detector)
        source = f"one simulated sequence (seed {REFERENCE_SEED}); boxes of {whose}"
    return write_reference(folder, kind, frames, expected, boxes_atol, source)


def _parity_summary(parity: dict) -> str:
    lower = parity.get("lower_precision")
    if lower is None:
        return f"max_abs {parity['max_abs']:.3g}, max_rel {parity['max_rel']:.3g}, boxes_equal {parity['boxes_equal']}"
    pre_ok = all(d["allclose"] for d in parity["preprocess"].values())
    b = lower["bounds"]
    return (f"{lower['precision']} detector: score error {lower['score_max_abs']:.3g} (bound {b['score_atol']}), "
            f"confident torch boxes found {lower['confident_recall']} of {lower['confident_boxes']} (bound "
            f"{b['confident_recall']}); preprocessing allclose {pre_ok}")


def export_bundle(checkpoint: str | Path, out: str | Path, *, opset: int = DEFAULT_OPSET, fp16: bool = False,
                  force: bool = False, max_points: int = DEFAULT_MAX_POINTS, exporters: dict | None = None,
                  parity_seeds: tuple[int, ...] = (0, 1, 2), reference_frames: int | None = None,
                  precision: str = DEFAULT_PRECISION, calibration: str | Path | None = None,
                  calibration_frame_count: int | None = None, calibration_method: str | None = None, cache_dir=None,
                  calib_default: bool = False) -> dict:
    """Write the bundle of ``checkpoint`` to ``out``; returns the manifest (parity included).

    ``reference_frames``: input frames stored with the torch side's boxes for
    ``edgeradar-runtime check`` (``None``: 6 for point bundles, 0 for tensor bundles).
    ``precision``: the detector graph's (:mod:`.precision`); ``int8`` calibrates on
    ``calibration_frame_count`` frames of ``calibration`` (default: the checkpoint's training
    dataset; :mod:`.calibration`, preprocessed through ``cache_dir`` as ``edgeradar train``),
    ranges by ``calibration_method`` (``bundle_format.CALIBRATION_METHODS``, default min-max).
    """
    prec = PRECISION_METHODS.get(precision)
    if fp16 and prec.name != DEFAULT_PRECISION:
        raise ExportError(f"export: --fp16-weights (float16 weights, float32 compute) and --precision {prec.name} exclude "
                          f"each other")
    if not prec.needs_calibration and (calibration is not None or calibration_frame_count is not None
                                       or calibration_method is not None):
        raise ExportError(f"export: --calibration / --calibration-frames / --calibration-method apply to --precision "
                          f"{' / '.join(n for n in PRECISION_METHODS if PRECISION_METHODS.get(n).needs_calibration)}, "
                          f"not {prec.name}")
    if calibration_method is not None and calibration_method not in CALIBRATION_METHODS:
        raise ExportError(f"export: unknown --calibration-method {calibration_method!r}; expected one of "
                          f"{', '.join(CALIBRATION_METHODS)}")
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 1:
        raise ExportError(f"export: --max-points {max_points!r}; expected an integer >= 1 (points a frame's graph "
                          f"input holds)")
    out = check_output(out, force, [checkpoint, calibration, cache_dir])  # before anything is read
    ckpt = load_checkpoint(checkpoint)
    if prec.needs_calibration:  # the folder it calibrates on, by default the checkpoint's training dataset
        refuse_overlap(out, [calibration_folder(ckpt, calibration)])
    if not 7 <= opset <= 25:
        raise ExportError(f"export: opset {opset} is outside what the exporters write (7-25)")
    exporters = {**PREFERRED_EXPORTER, **(exporters or {})}
    spec = ckpt["preprocess"]
    if reference_frames is None:
        reference_frames = default_reference_frames(spec["kind"])
    if isinstance(reference_frames, bool) or not isinstance(reference_frames, int) or reference_frames < 0:
        raise ExportError(f"export: --reference-frames {reference_frames!r}; expected an integer >= 0")
    model = model_from_checkpoint(ckpt, str(checkpoint))
    roi = Roi.from_dict(ckpt["model"]["roi"])
    calib, calib_record = None, None
    if prec.needs_calibration:  # before any graph is written: a missing folder fails fast
        count = DEFAULT_CALIBRATION_FRAMES if calibration_frame_count is None else calibration_frame_count
        frames, calib_record = calibration_frames(ckpt, calibration, count, cache_dir, calib_default)
        calib = Calibration(frames, calibration_method or DEFAULT_CALIBRATION_METHOD)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = make_temporary_dir(out)
    try:
        axes = checkpoint_axes(ckpt) if spec["kind"] == "tensor" else None
        frames = parity_frames(ckpt, axes, parity_seeds, max_points)
        if spec["kind"] == "tensor":
            pre = tensor_module(axes, spec["method"], method_config(spec["method"], **spec["params"]),
                                input_kind="tensor", with_density=spec["with_density"], roi=roi)
            example = (torch.as_tensor(frames[0]["tensor"]),)
            export_module(pre, example, tmp / PREPROCESS_GRAPH, input_names=[TENSOR_INPUT],
                          output_names=list(TENSOR_OUTPUTS), opset=opset, exporter=exporters["tensor"])
        else:
            cfg = point_config(spec["method"], **spec["params"])
            pre = point_module(spec["method"], cfg, roi=roi)
            feeds = frames[0]["packed"]
            export_module(pre, tuple(torch.as_tensor(feeds[k]) for k in POINT_INPUTS), tmp / PREPROCESS_GRAPH,
                          input_names=list(POINT_INPUTS), output_names=list(POINT_OUTPUTS), opset=opset,
                          exporter=exporters["points"])
        pts = torch.as_tensor(frames[0]["model_points"])
        mask = torch.ones(len(pts), dtype=torch.bool)
        export_module(model, (pts, mask), tmp / MODEL_GRAPH, input_names=list(MODEL_INPUTS),
                      output_names=list(MODEL_OUTPUTS), opset=opset, exporter=exporters["model"],
                      dynamic_axes={"points": {0: "num_points"}, "mask": {0: "num_points"}})
        if fp16:
            onnx.save(fp16_weights(onnx.load(str(tmp / MODEL_GRAPH))), str(tmp / MODEL_GRAPH))
            onnx.checker.check_model(str(tmp / MODEL_GRAPH), full_check=True)
        details = {"method": prec.description}  # in words, for whoever opens the manifest
        if prec.convert:
            details.update(prec.convert(tmp / MODEL_GRAPH, calib))
            onnx.checker.check_model(str(tmp / MODEL_GRAPH), full_check=True)
        facts = {
            "edgeradar_format": f"{FORMAT_NAME}/{FORMAT_VERSION}", "edgeradar_version": __version__,
            "model": ckpt["model"]["name"], "class": ckpt["class"], "features": ckpt["model"]["features"],
            "preprocess": {"method": spec["method"], "params": spec["params"], "kind": spec["kind"]},
            "roi": ckpt["model"]["roi"], "opset": opset,
        }
        _set_metadata(tmp / PREPROCESS_GRAPH, {**facts, "graph": "preprocess"})
        _set_metadata(tmp / MODEL_GRAPH, {**facts, "graph": "model", "anchors": ckpt["model"]["anchors"],
                                           "postprocess": ckpt["postprocess"], "fp16_weights": fp16,
                                           "precision": prec.name})
        parity = check_parity(pre, model, tmp / PREPROCESS_GRAPH, tmp / MODEL_GRAPH, ckpt, frames,
                              FP16_TOLERANCE if fp16 else None, (prec.name, prec.bounds) if prec.bounds else None)
        history_frames = point_config(spec["method"], **spec["params"]).frames if spec["kind"] == "points" else None
        manifest = {
            "format": FORMAT_NAME, "format_version": FORMAT_VERSION,
            "preprocess": {**spec, "graph": PREPROCESS_GRAPH, **_io(tmp / PREPROCESS_GRAPH),
                           **({"max_points": max_points, "frames": history_frames,
                               "input_columns": list(POINT_INPUT_COLUMNS)} if spec["kind"] == "points" else {}),
                           **({"shape": list(axes.shape)} if axes is not None else {})},
            "model": {"name": ckpt["model"]["name"], "graph": MODEL_GRAPH, **_io(tmp / MODEL_GRAPH),
                      "features": ckpt["model"]["features"], "config": ckpt["model"]["config"],
                      "grid": ckpt["model"]["grid"], "bev_shape": ckpt["model"]["bev_shape"],
                      "fp16_weights": fp16},
            "roi": ckpt["model"]["roi"], "class": ckpt["class"],
            "anchors": ckpt["model"]["anchors"],
            "box_coding": box_coding_entry(),
            "postprocess": ckpt["postprocess"],
            "training": {k: v for k, v in ckpt["training"].items() if k != "history"},
            "opset": opset, "exporters": {"preprocess": exporters[spec["kind"]], "model": exporters["model"]},
            "versions": {"edgeradar": __version__, "torch": str(torch.__version__), "onnx": onnx.__version__,
                         "onnxruntime": onnxruntime.__version__},
            "precision": precision_entry(prec.name, details, calib_record),
            "parity": parity,
            "files": {name: file_entry(tmp / name) for name in (PREPROCESS_GRAPH, MODEL_GRAPH)},
        }
        if reference_frames:
            manifest["reference"] = _write_reference(tmp, ckpt, axes, reference_frames, history_frames, max_points,
                                                     FP16_TOLERANCE["boxes_atol"] if fp16 else BOX_ATOL, prec)
        write_json(tmp / MANIFEST, manifest)
        if not parity["ok"]:
            failed = out.with_name(out.name + ".failed")
            shutil.rmtree(failed, ignore_errors=True)
            os.replace(tmp, failed)
            raise ParityError(f"export: parity failed ({_parity_summary(parity)}); files kept in {failed}")
        replace_dir(tmp, out)
        return manifest
    except BaseException:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        raise
