"""Run a bundle on the vehicle: preprocessing graph, detector graph, decoding and NMS.

numpy + onnxruntime only. A :class:`Pipeline` opens a bundle folder written by
``edgeradar export`` (checking its format version and the sha256 of every graph), then:

- tensor bundles (P3DP / percentile / CFAR): ``detect_tensor(drae)`` on one 4D radar tensor;
- point bundles (none / align / DoppDrive / MF-KDE): ``push(points, pose, timestamp)`` per
  frame; the pipeline keeps the last frames and poses itself (``FrameHistory``) and
  ``reset()`` starts a new sequence.

Both return :class:`Detections` (boxes x, y, z, l, w, h, yaw; velocities vx, vy; scores)
in the sensor frame, plus how many points and pillars the detector's fixed capacities
dropped (0 in normal operation).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path

import numpy as np

from .errors import BundleError, RuntimeInputError
from .frames import FrameHistory
from .postprocess import AnchorSpec, PostProcess, postprocess

BUNDLE_FORMAT = "edgeradar-bundle"
SUPPORTED_VERSIONS = (1,)
POINT_INPUTS = ("points", "counts", "poses", "timestamps")


@dataclasses.dataclass
class Detections:
    boxes: np.ndarray        # (N, 7)
    velocities: np.ndarray   # (N, 2)
    scores: np.ndarray       # (N,)
    class_name: str
    dropped_points: int = 0
    dropped_pillars: int = 0
    milliseconds: dict = dataclasses.field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.scores)


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file, read in 1 MiB chunks (the manifest's file hashes)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_manifest(bundle: str | Path) -> dict:
    bundle = Path(bundle)
    path = bundle / "manifest.json"
    if not path.is_file():
        raise BundleError(f"{bundle}: no manifest.json (not an edgeradar bundle?)")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise BundleError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if manifest.get("format") != BUNDLE_FORMAT:
        raise BundleError(f"{path}: format {manifest.get('format')!r}; expected {BUNDLE_FORMAT!r}")
    if manifest.get("format_version") not in SUPPORTED_VERSIONS:
        raise BundleError(f"{path}: bundle format version {manifest.get('format_version')}; this runtime reads "
                          f"{', '.join(map(str, SUPPORTED_VERSIONS))}")
    return manifest


class Pipeline:
    """A bundle opened for inference (``threads``: onnxruntime intra-op threads, default all cores)."""

    def __init__(self, bundle: str | Path, verify: bool = True, threads: int | None = None):
        import onnxruntime as ort

        self.bundle = Path(bundle)
        self.manifest = read_manifest(self.bundle)
        for name, info in self.manifest["files"].items():
            path = self.bundle / name
            if not path.is_file():
                raise BundleError(f"{path}: missing from the bundle")
            if verify and file_sha256(path) != info["sha256"]:
                raise BundleError(f"{path}: sha256 does not match the manifest (file changed or corrupt)")
        opts = ort.SessionOptions()
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        if threads:
            opts.intra_op_num_threads = threads
        try:
            self.pre = ort.InferenceSession(str(self.bundle / self.manifest["preprocess"]["graph"]), opts,
                                            providers=["CPUExecutionProvider"])
            self.model = ort.InferenceSession(str(self.bundle / self.manifest["model"]["graph"]), opts,
                                              providers=["CPUExecutionProvider"])
        except Exception as exc:
            raise BundleError(f"{self.bundle}: onnxruntime cannot load the graphs: {str(exc).splitlines()[0][:200]}") from None
        self.kind = self.manifest["preprocess"]["kind"]
        self.anchors = AnchorSpec.from_dict(self.manifest["anchors"])
        self.post = PostProcess.from_dict(self.manifest["postprocess"])
        self.class_name = self.manifest["class"]
        if self.kind == "points":
            p = self.manifest["preprocess"]
            self.history = FrameHistory(p["frames"], p["max_points"])

    # ----------------------------------------------------------------- stages

    def detect_points(self, points: np.ndarray, mask: np.ndarray | None = None) -> Detections:
        """Run the detector graph and post-processing on preprocessed points (N, C)."""
        points = np.ascontiguousarray(points, dtype=np.float32)
        c = len(self.manifest["model"]["features"])
        if points.ndim != 2 or points.shape[1] != c:
            raise RuntimeInputError(f"detect_points: points have shape {points.shape}; the model reads (N, {c}) "
                                    f"{', '.join(self.manifest['model']['features'])}")
        mask = np.ones(len(points), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        t0 = time.perf_counter()
        cls, box, direction, dropped = self.model.run(None, {"points": points, "mask": mask})
        t1 = time.perf_counter()
        d = postprocess(cls, box, direction, self.anchors, self.post)
        t2 = time.perf_counter()
        return Detections(d["boxes"], d["velocities"], d["scores"], self.class_name, int(dropped[0]), int(dropped[1]),
                          {"model": 1e3 * (t1 - t0), "postprocess": 1e3 * (t2 - t1)})

    def preprocess_tensor(self, tensor: np.ndarray) -> np.ndarray:
        if self.kind != "tensor":
            raise RuntimeInputError(f"{self.bundle}: a point bundle; use push(points, pose, timestamp)")
        tensor = np.asarray(tensor)
        shape = tuple(self.manifest["preprocess"]["shape"])
        if tensor.shape != shape:
            raise RuntimeInputError(f"tensor has shape {tensor.shape}; this bundle reads {shape} "
                                    f"(doppler, range, azimuth, elevation)")
        points, invalid = self.pre.run(None, {"tensor": np.ascontiguousarray(tensor, dtype=np.float32)})
        if int(invalid):
            raise RuntimeInputError("tensor holds NaN/Inf or negative power (checked on its Doppler-mean cube)")
        return points

    # ----------------------------------------------------------------- whole pipeline

    def detect_tensor(self, tensor: np.ndarray) -> Detections:
        t0 = time.perf_counter()
        points = self.preprocess_tensor(tensor)
        t1 = time.perf_counter()
        det = self.detect_points(points)
        det.milliseconds["preprocess"] = 1e3 * (t1 - t0)
        return det

    def push(self, points: np.ndarray, pose: np.ndarray, timestamp: float) -> Detections:
        """Add the newest frame (N, 5: x, y, z, rcs, v_r) with its sensor-to-world pose; detect."""
        if self.kind != "points":
            raise RuntimeInputError(f"{self.bundle}: a tensor bundle; use detect_tensor(tensor)")
        self.history.push(points, pose, timestamp)
        t0 = time.perf_counter()
        feeds = self.history.inputs()
        features, valid = self.pre.run(None, {k: feeds[k] for k in POINT_INPUTS})
        t1 = time.perf_counter()
        det = self.detect_points(features, valid)
        det.milliseconds["preprocess"] = 1e3 * (t1 - t0)
        return det

    def reset(self) -> None:
        """Forget the frame history (a new sequence starts)."""
        if self.kind == "points":
            self.history.reset()
