"""Torch-vs-onnxruntime parity of a bundle, on frames from the simulator.

For each frame: the preprocessing graph against its torch module, and the detector
graph against the torch detector on the same points; then both raw head outputs go
through the same decoding and NMS and the final boxes are compared. Tolerances: every
raw output must satisfy ``numpy.allclose(onnx, torch, atol=1e-4, rtol=1e-3)``; boxes are
equal when both sides keep the same number of boxes and every value agrees within 1e-3
(integer outputs: exactly). Reported: the largest absolute and relative difference per
output, with ``max_rel = max |onnx - torch| / (|torch| + 1e-6)``.

Frames: simulated frames of the checkpoint's kind for each seed, plus edge cases: for
point graphs a frame with 2 points and a frame with the maximum number of points; for
tensor graphs a frame with no road users (noise and clutter only).
"""

from __future__ import annotations

import numpy as np
import torch

from edgeradar.preprocess.point_methods import point_config
from edgeradar.sim import SceneModel, SequenceScene, TensorRenderer, render_points, weather_model
from edgeradar.sim.config import PointSensorModel
from edgeradar.sim.dataset import frame_rng, scene_rng
from edgeradar_runtime import AnchorSpec, Frame, PostProcess, pack_frames, postprocess, sigmoid
from edgeradar_runtime.bundle_format import MODEL_OUTPUTS, POINT_INPUTS, POINT_OUTPUTS, TENSOR_INPUT, TENSOR_OUTPUTS

from .onnx_export import onnx_session

ATOL, RTOL, BOX_ATOL = 1e-4, 1e-3, 1e-3


def simulated_tensor_frames(axes, seeds) -> list[np.ndarray]:
    """4D tensors of simulated scenes, one per seed (weather cycling normal, rain, heavy snow), then an empty scene.

    Public for other tools that need the parity frames (the profiler counts on the first one):
    the same seed gives the same tensor.
    """
    renderer = TensorRenderer(axes)
    out = []
    for s in seeds:
        frame = SequenceScene(SceneModel(), 1, scene_rng(1000 + s, 0)).frame(0)
        out.append(renderer.render(frame, weather_model(("normal", "rain", "heavysnow")[s % 3]), frame_rng(1000 + s, 0, 0))[0])
    empty = SequenceScene(SceneModel(cars_min=0, cars_max=0, trucks_max=0, pedestrians_max=0, cyclists_max=0,
                                     crossing_car_probability=0.0), 1, scene_rng(999, 0)).frame(0)
    out.append(renderer.render(empty, weather_model("normal"), frame_rng(999, 0, 0))[0])
    return out


def simulated_point_histories(n_frames: int, seeds, max_points: int) -> list[list[Frame]]:
    """Histories of ``n_frames`` simulated point frames (newest first), one per seed, then a 2-point and a full frame.

    Public for other tools that need the parity frames (the profiler counts on the first one);
    each frame keeps at most ``max_points`` points.
    """
    out = []
    for s in seeds:
        scene = SequenceScene(SceneModel(), n_frames, scene_rng(2000 + s, 0))
        frames = []
        for i in range(n_frames):
            fr = scene.frame(i)
            pts = render_points(fr, PointSensorModel(), weather_model("normal"), frame_rng(2000 + s, 0, i))
            frames.append(Frame(pts[:max_points], fr.ego_pose, fr.time_s))
        out.append(frames[::-1])
    base = out[0]
    few = [Frame(base[0].points[:2], base[0].pose, base[0].timestamp)] + base[1:]
    rng = np.random.default_rng(0)
    full_pts = np.resize(base[0].points, (max_points, 5)).copy()
    full_pts[:, :3] += rng.normal(0, 0.05, (max_points, 3)).astype(np.float32)
    full = [Frame(full_pts, base[0].pose, base[0].timestamp)] + base[1:]
    return out + [few, full]


def parity_frames(ckpt: dict, axes, seeds=(0, 1, 2), max_points: int = 1024) -> list[dict]:
    """Frames for the parity check, each with its model input (the torch preprocessing output)."""
    from edgeradar.predict import Predictor

    pred = Predictor(ckpt)
    spec = ckpt["preprocess"]
    frames = []
    if spec["kind"] == "tensor":
        for drae in simulated_tensor_frames(axes, seeds):
            frames.append({"tensor": drae, "model_points": pred.preprocess_tensor(drae, axes)})
        return frames
    n = point_config(spec["method"], **spec["params"]).frames
    for history in simulated_point_histories(n, seeds, max_points):
        packed = pack_frames(history, n, max_points)
        frames.append({"packed": packed, "model_points": pred.preprocess_frames(history)})
    return frames


def _diff(onnx_out, torch_out, atol: float = ATOL, rtol: float = RTOL) -> dict:
    a, b = np.asarray(onnx_out), np.asarray(torch_out)
    if a.shape != b.shape:
        return {"max_abs": float("inf"), "max_rel": float("inf"), "allclose": False, "shape": [list(a.shape), list(b.shape)]}
    if a.dtype.kind in "biu" or b.dtype.kind in "biu":
        same = bool(np.array_equal(a, b))
        d = float(np.abs(a.astype(np.float64) - b.astype(np.float64)).max()) if a.size else 0.0
        return {"max_abs": d, "max_rel": d, "allclose": same}
    if a.size == 0:
        return {"max_abs": 0.0, "max_rel": 0.0, "allclose": True}
    a64, b64 = a.astype(np.float64), b.astype(np.float64)
    err = np.abs(a64 - b64)
    return {"max_abs": float(err.max()), "max_rel": float((err / (np.abs(b64) + 1e-6)).max()),
            "allclose": bool(np.allclose(a64, b64, atol=atol, rtol=rtol))}


def _merge(acc: dict, name: str, d: dict) -> None:
    cur = acc.setdefault(name, {"max_abs": 0.0, "max_rel": 0.0, "allclose": True})
    cur["max_abs"] = max(cur["max_abs"], d["max_abs"])
    cur["max_rel"] = max(cur["max_rel"], d["max_rel"])
    cur["allclose"] = cur["allclose"] and d["allclose"]


def _boxes_equal(a: dict, b: dict, atol: float = BOX_ATOL) -> bool:
    if len(a["scores"]) != len(b["scores"]):
        return False
    return all(np.allclose(a[k], b[k], atol=atol, rtol=0) for k in ("boxes", "velocities", "scores"))


def matched_boxes(a: np.ndarray, b: np.ndarray, match_m: float) -> int:
    """Boxes of ``a`` paired with boxes of ``b`` (greedy, nearest BEV centres first) within ``match_m``."""
    if not len(a) or not len(b):
        return 0
    d = np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1])
    used_a, used_b, n = set(), set(), 0
    for i, j in zip(*np.unravel_index(np.argsort(d, axis=None), d.shape)):
        if d[i, j] > match_m:
            break
        if i not in used_a and j not in used_b:
            used_a.add(i), used_b.add(j)
            n += 1
    return n


class _LowerPrecision:
    """What a lower-precision detector graph is held to (:class:`.precision.LowerPrecisionBounds`)."""

    def __init__(self, name: str, bounds, score_threshold: float):
        self.name, self.bounds, self.confident_score = name, bounds, score_threshold + bounds.score_atol
        self.score_max, self.score_sum, self.anchors = 0.0, 0.0, 0
        self.matched, self.boxes_torch, self.boxes_onnx, self.larger = 0, 0, 0, 0
        self.confident, self.confident_found = 0, 0

    def add(self, o_logits, t_logits, o_boxes: dict, t_boxes: dict) -> None:
        err = np.abs(sigmoid(np.asarray(o_logits, np.float64)) - sigmoid(np.asarray(t_logits, np.float64)))
        self.score_max = max(self.score_max, float(err.max()) if err.size else 0.0)
        self.score_sum, self.anchors = self.score_sum + float(err.sum()), self.anchors + err.size
        m = self.bounds.match_m
        self.matched += matched_boxes(o_boxes["boxes"], t_boxes["boxes"], m)
        self.boxes_onnx += len(o_boxes["scores"])
        self.boxes_torch += len(t_boxes["scores"])
        self.larger += max(len(o_boxes["scores"]), len(t_boxes["scores"]))
        confident = np.asarray(t_boxes["boxes"])[np.asarray(t_boxes["scores"]) >= self.confident_score]
        self.confident += len(confident)
        self.confident_found += matched_boxes(confident, o_boxes["boxes"], m)

    def result(self) -> dict:
        agreement = self.matched / self.larger if self.larger else None   # null: neither side kept a box
        recall = self.confident_found / self.confident if self.confident else None  # null: no confident box
        ok = self.score_max <= self.bounds.score_atol and (recall is None or recall >= self.bounds.confident_recall)
        return {"precision": self.name, "score_max_abs": self.score_max,
                "score_mean_abs": self.score_sum / max(self.anchors, 1),
                "confident_recall": recall, "confident_boxes": self.confident, "confident_score": self.confident_score,
                "box_agreement": agreement, "boxes_matched": self.matched, "boxes_torch": self.boxes_torch,
                "boxes_onnx": self.boxes_onnx, "bounds": self.bounds.to_dict(), "ok": bool(ok)}


def check_parity(pre_module, model, pre_path, model_path, ckpt: dict, frames: list[dict],
                 tolerance: dict | None = None, lower_precision: tuple | None = None) -> dict:
    """Compare graphs and torch modules on ``frames``; ``tolerance`` overrides the model graph's.

    ``lower_precision`` = ``(name, LowerPrecisionBounds)`` for an fp16 / int8 detector graph:
    its raw outputs are reported but not held to ``allclose``; it must keep the scores within
    the bounds' ``score_atol`` and find the torch model's confident boxes
    (``confident_recall``), reported under ``lower_precision``. The preprocessing graph keeps
    the float32 tolerances.
    """
    lower = _LowerPrecision(*lower_precision, float(ckpt["postprocess"]["score_threshold"])) if lower_precision \
        else None
    tol = {"atol": ATOL, "rtol": RTOL, "boxes_atol": BOX_ATOL, **(tolerance or {})}
    pre_sess, model_sess = onnx_session(pre_path), onnx_session(model_path)
    spec = AnchorSpec.from_dict(ckpt["model"]["anchors"])
    post = PostProcess.from_dict(ckpt["postprocess"])
    pre_acc, model_acc = {}, {}
    boxes_equal, n_boxes = True, 0
    for fr in frames:
        with torch.inference_mode():
            if "tensor" in fr:
                t_out = [o.numpy() for o in pre_module(torch.as_tensor(fr["tensor"]))]
                o_out = pre_sess.run(None, {TENSOR_INPUT: fr["tensor"]})
                names = TENSOR_OUTPUTS
            else:
                feeds = fr["packed"]
                t_out = [o.numpy() for o in pre_module(*(torch.as_tensor(feeds[k]) for k in POINT_INPUTS))]
                o_out = pre_sess.run(None, {k: feeds[k] for k in POINT_INPUTS})
                names = POINT_OUTPUTS
            for name, o, t in zip(names, o_out, t_out):
                _merge(pre_acc, name, _diff(o, t))
            pts = np.ascontiguousarray(fr["model_points"], dtype=np.float32)
            mask = np.ones(len(pts), dtype=bool)
            t_model = [o.numpy() for o in model(torch.as_tensor(pts), torch.as_tensor(mask))]
        o_model = model_sess.run(None, {"points": pts, "mask": mask})
        for name, o, t in zip(MODEL_OUTPUTS, o_model, t_model):
            _merge(model_acc, name, _diff(o, t, tol["atol"], tol["rtol"]))
        a = postprocess(o_model[0], o_model[1], o_model[2], spec, post)
        b = postprocess(t_model[0], t_model[1], t_model[2], spec, post)
        boxes_equal &= _boxes_equal(a, b, tol["boxes_atol"])
        n_boxes += len(b["scores"])
        if lower:
            lower.add(o_model[0], t_model[0], a, b)
    every = list(pre_acc.values()) + list(model_acc.values())
    allclose = all(d["allclose"] for d in every)
    out = {"frames": len(frames), "preprocess": pre_acc, "model": model_acc,
           "max_abs": max(d["max_abs"] for d in every), "max_rel": max(d["max_rel"] for d in every),
           "allclose": allclose, "boxes_equal": bool(boxes_equal), "boxes": n_boxes,
           "tolerance": {"preprocess": {"atol": ATOL, "rtol": RTOL}, "model": tol},
           "ok": bool(allclose and boxes_equal)}
    if lower:
        out["lower_precision"] = lower.result()
        out["tolerance"]["model"] = {"lower_precision": lower.bounds.to_dict()}
        out["ok"] = bool(all(d["allclose"] for d in pre_acc.values()) and out["lower_precision"]["ok"])
    return out
