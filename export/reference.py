"""Reference frames for a bundle: simulated inputs and the training side's boxes on them.

``edgeradar export --reference-frames N`` stores them in the bundle (layout and reading in
``edgeradar_runtime.reference``) so that ``edgeradar-runtime check`` can tell on the vehicle
that a port (the Python runtime, the C library) gives the boxes the training side gave.

The frames come from the simulator, as the parity frames do (the export has no dataset):
point bundles get one simulated sequence of N frames (first ``max_points`` points of each,
poses and times of the simulated drive), replayed in order so the history is checked;
tensor bundles get N simulated tensors of the checkpoint's axes (normal, rain, heavy snow in
turn). The expected boxes are the torch :class:`~edgeradar.predict.Predictor`'s: the
checkpoint's preprocessing and detector in torch, then the shared decoding and NMS; for a
lower-precision bundle (``--precision fp16|int8``) the detector is the bundle's own graph in
onnxruntime (:func:`onnx_detector`), since its boxes are not the float32 model's.
"""

from __future__ import annotations

import numpy as np

from edgeradar.predict import Predictor
from edgeradar.sim import SceneModel, SequenceScene, TensorRenderer, render_points, weather_model
from edgeradar.sim.config import PointSensorModel
from edgeradar.sim.dataset import frame_rng, scene_rng
from edgeradar_runtime import AnchorSpec, Frame, PostProcess, ReferenceFrame, postprocess
from edgeradar_runtime.bundle_format import MODEL_INPUTS

from .onnx_export import onnx_session

DEFAULT_POINT_REFERENCE_FRAMES = 6   # more than any point method's history: the history wraps once
DEFAULT_TENSOR_REFERENCE_FRAMES = 0  # a full-size frame is 260 MB
REFERENCE_SEED = 3000
WEATHERS = ("normal", "rain", "heavysnow")


def default_reference_frames(kind: str) -> int:
    return DEFAULT_TENSOR_REFERENCE_FRAMES if kind == "tensor" else DEFAULT_POINT_REFERENCE_FRAMES


def _boxes(pred) -> dict:
    return {"boxes": pred.boxes, "velocities": pred.velocities, "scores": pred.scores}


def onnx_detector(model_path, ckpt: dict):
    """``detect(points) -> {"boxes", "velocities", "scores"}`` through a detector graph in onnxruntime."""
    sess = onnx_session(model_path)
    spec, post = AnchorSpec.from_dict(ckpt["model"]["anchors"]), PostProcess.from_dict(ckpt["postprocess"])

    def detect(points):
        pts = np.ascontiguousarray(points, dtype=np.float32)
        out = sess.run(None, {MODEL_INPUTS[0]: pts, MODEL_INPUTS[1]: np.ones(len(pts), dtype=bool)})
        return postprocess(out[0], out[1], out[2], spec, post)

    return detect


def _torch_detector(predictor):
    return lambda points: _boxes(predictor.detect(points))


def tensor_reference(ckpt: dict, axes, n: int, detect=None) -> tuple[list[ReferenceFrame], list[dict]]:
    """``detect``: points -> boxes dict (default: the torch Predictor's)."""
    renderer, predictor = TensorRenderer(axes), Predictor(ckpt)
    detect = detect or _torch_detector(predictor)
    frames, expected = [], []
    for i in range(n):
        scene = SequenceScene(SceneModel(), 1, scene_rng(REFERENCE_SEED + i, 0)).frame(0)
        weather = weather_model(WEATHERS[i % len(WEATHERS)])
        drae = renderer.render(scene, weather, frame_rng(REFERENCE_SEED + i, 0, 0))[0]
        frames.append(ReferenceFrame(tensor=drae))
        expected.append(detect(predictor.preprocess_tensor(drae, axes)))
    return frames, expected


def point_reference(ckpt: dict, n: int, history_frames: int, max_points: int,
                    detect=None) -> tuple[list[ReferenceFrame], list[dict]]:
    predictor = Predictor(ckpt)
    detect = detect or _torch_detector(predictor)
    scene = SequenceScene(SceneModel(), n, scene_rng(REFERENCE_SEED, 0))
    frames, expected, history = [], [], []
    for i in range(n):
        fr = scene.frame(i)
        rng = frame_rng(REFERENCE_SEED, 0, i)
        pts = render_points(fr, PointSensorModel(), weather_model("normal"), rng)[:max_points]
        frames.append(ReferenceFrame(points=pts, pose=fr.ego_pose, timestamp=fr.time_s))
        history = [Frame(pts, fr.ego_pose, fr.time_s)] + history[:history_frames - 1]
        expected.append(detect(predictor.preprocess_frames(history)))
    return frames, expected
