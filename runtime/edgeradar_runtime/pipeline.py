"""Run a bundle on the vehicle: preprocessing graph, detector graph, decoding and NMS.

numpy + onnxruntime only. A :class:`Pipeline` opens a bundle folder written by
``edgeradar export`` (checking its manifest, format version, anchors and the sha256 of every
graph, and that each graph's inputs and outputs are those the manifest declares and the
runtime feeds and reads: :func:`~.bundle_format.check_declared_io`), then:

- tensor bundles (P3DP / percentile / CFAR): ``detect_tensor(drae)`` on one 4D radar tensor;
- point bundles (none / align / DoppDrive / MF-KDE): ``push(points, pose, timestamp)`` per
  frame; the pipeline keeps the last frames and poses itself (``FrameHistory``) and
  ``reset()`` starts a new sequence.

Both return :class:`Detections` (boxes x, y, z, l, w, h, yaw; velocities vx, vy; scores)
in the sensor frame, plus how many points and pillars the detector's fixed capacities
dropped (0 in normal operation).

Threads: one ``Pipeline`` may be shared by several threads. Every public call holds the
pipeline's lock for its whole duration, so calls run one after another (a point bundle's
history sees whole frames in the order the calls took the lock) and each returns the boxes
it would return alone. For parallel throughput open one ``Pipeline`` per thread.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
import time
from pathlib import Path

import numpy as np

from .bundle_format import (
    MANIFEST, POINT_INPUTS, TENSOR_AXES, TENSOR_INPUT, GraphIO, check_declared_io, check_graph_io, check_head,
    file_sha256, head_shapes, read_anchors, read_manifest, verify_files,
)
from .errors import BundleError, RuntimeInputError
from .frames import FrameHistory, as_real_array
from .postprocess import PostProcess, postprocess
from .providers import resolve_providers, resolve_threads, session_options

__all__ = ["Detections", "Pipeline", "file_sha256", "read_manifest"]

STAGES = ("preprocess", "detector", "postprocess")
GRAPHS = ("preprocess", "model")  # the manifest's graph entries, in the order a frame runs them


@dataclasses.dataclass
class Detections:
    boxes: np.ndarray        # (N, 7)
    velocities: np.ndarray   # (N, 2)
    scores: np.ndarray       # (N,)
    class_name: str
    dropped_points: int = 0
    dropped_pillars: int = 0
    milliseconds: dict = dataclasses.field(default_factory=dict)   # per stage of STAGES

    def __len__(self) -> int:
        return len(self.scores)


def _locked(method):
    """Run ``method`` holding the pipeline's lock (see the module docstring on threads)."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self._lock:
            if self._closed:
                raise RuntimeInputError(f"{self.bundle}: {method.__name__} on a closed Pipeline")
            return method(self, *args, **kwargs)
    return wrapper


# onnxruntime's element type names -> numpy's (the manifest's dtypes); another stays as onnxruntime names it
_ORT_DTYPES = {"tensor(float)": "float32", "tensor(double)": "float64", "tensor(float16)": "float16",
              "tensor(int64)": "int64", "tensor(int32)": "int32", "tensor(int8)": "int8", "tensor(uint8)": "uint8",
              "tensor(bool)": "bool"}


def _session_io(session) -> tuple[tuple[GraphIO, ...], tuple[GraphIO, ...]]:
    """An onnxruntime session's own ``(inputs, outputs)`` (a dynamic axis: its name, or None)."""
    def io(args):
        return tuple(GraphIO(a.name, _ORT_DTYPES.get(a.type, a.type), tuple(a.shape)) for a in args)
    return io(session.get_inputs()), io(session.get_outputs())


def _from_dict(cls, entry: dict, key: str, where: Path):
    try:
        return cls.from_dict(entry)
    except (KeyError, TypeError, ValueError) as exc:
        raise BundleError(f"{where}: manifest entry {key!r} is malformed ({type(exc).__name__}: {exc})") from None


class Pipeline:
    """A bundle opened for inference.

    Parameters
    ----------
    bundle : path of a bundle folder written by ``edgeradar export``
    providers : onnxruntime execution providers, default ``None`` (``EDGERADAR_PROVIDERS``, else CPU);
        see :mod:`edgeradar_runtime.providers`
    threads : onnxruntime intra-op threads, default ``None`` (``EDGERADAR_THREADS``, else all cores)
    verify : check the sha256 of every file the manifest lists (default True)
    profile_dir : a folder for onnxruntime's per-operator profiler, default ``None`` (off): each
        graph's session profiles every run; :meth:`end_profiling` writes the JSON files there
        (:func:`edgeradar_runtime.profile_bundle` does this for a whole benchmark run)
    """

    def __init__(self, bundle: str | Path, providers=None, threads: int | None = None, verify: bool = True,
                 profile_dir: str | Path | None = None):
        import onnxruntime as ort

        self.bundle = Path(bundle)
        self.manifest = read_manifest(self.bundle)
        manifest_path = self.bundle / MANIFEST
        self.anchors = read_anchors(self.manifest["anchors"], str(manifest_path))
        declared = check_declared_io(self.manifest, str(manifest_path))
        files = self.manifest["files"]
        if verify:
            verify_files(self.bundle, files)
        self.providers = resolve_providers(providers)
        self.threads = resolve_threads(threads)
        sessions, graph_io = [], {}
        for key in GRAPHS:
            path = self.bundle / self.manifest[key]["graph"]
            if not path.is_file():
                raise BundleError(f"{path}: missing from the bundle (the {key} graph)")
            opts = session_options(self.threads)
            if profile_dir is not None:
                opts.enable_profiling = True
                opts.profile_file_prefix = str(Path(profile_dir) / key)
            try:
                sessions.append(ort.InferenceSession(str(path), opts, providers=self.providers))
            except Exception as exc:
                raise BundleError(f"{path}: onnxruntime cannot load the graph: "
                                  f"{str(exc).splitlines()[0][:200]}") from None
            graph_io[key] = (path, _session_io(sessions[-1]))
            check_graph_io(str(path), key, graph_io[key][1], declared[key])
        self.pre, self.model = sessions
        self._model_path, (_, model_outputs) = graph_io["model"]
        check_head(self.anchors, model_outputs, str(self._model_path), str(manifest_path))
        # (output, values, shape) the anchors decode: checked per run where the graph's axes are dynamic
        self._head_sizes = [(o.name, math.prod(shape), shape) for o, shape in zip(model_outputs,
                                                                                  head_shapes(self.anchors))]
        self.kind = self.manifest["preprocess"]["kind"]
        self.post = _from_dict(PostProcess, self.manifest["postprocess"], "postprocess", manifest_path)
        self.class_name = self.manifest["class"]
        self.features = tuple(self.manifest["model"]["features"])
        if self.kind == "points":
            p = self.manifest["preprocess"]
            self.history = FrameHistory(p["frames"], p["max_points"])
        self._lock = threading.RLock()
        self._closed = False

    # ----------------------------------------------------------------- stages

    @_locked
    def detect_points(self, points: np.ndarray, mask: np.ndarray | None = None) -> Detections:
        """Run the detector graph and post-processing on preprocessed points (N, C)."""
        points = np.ascontiguousarray(as_real_array(points, "detect_points: points"))
        c = len(self.features)
        if points.ndim != 2 or points.shape[1] != c:
            raise RuntimeInputError(f"detect_points: points have shape {points.shape}; the model reads (N, {c}) "
                                    f"{', '.join(self.features)}")
        mask = np.ones(len(points), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if mask.shape != (len(points),):
            raise RuntimeInputError(f"detect_points: mask has shape {mask.shape}; expected ({len(points)},)")
        if not np.all(np.isfinite(points[mask])):   # padding rows (mask False) are never read
            raise RuntimeInputError("detect_points: points hold NaN/Inf")
        t0 = time.perf_counter()
        outputs = self.model.run(None, {"points": points, "mask": mask})
        for (name, size, shape), value in zip(self._head_sizes, outputs):  # a graph of dynamic axes
            if value.size != size:
                raise BundleError(f"{self._model_path}: output {name} has {value.size} values; the manifest's "
                                  f"anchors decode {size} {shape}")
        cls, box, direction, dropped = outputs
        t1 = time.perf_counter()
        d = postprocess(cls, box, direction, self.anchors, self.post)
        t2 = time.perf_counter()
        return Detections(d["boxes"], d["velocities"], d["scores"], self.class_name, int(dropped[0]), int(dropped[1]),
                          {"detector": 1e3 * (t1 - t0), "postprocess": 1e3 * (t2 - t1)})

    @_locked
    def preprocess_tensor(self, tensor: np.ndarray) -> np.ndarray:
        if self.kind != "tensor":
            raise RuntimeInputError(f"{self.bundle}: a point bundle; use push(points, pose, timestamp)")
        tensor = as_real_array(tensor, "detect_tensor: tensor")
        shape = tuple(self.manifest["preprocess"]["shape"])
        if tensor.shape != shape:
            raise RuntimeInputError(f"detect_tensor: tensor has shape {tensor.shape}; this bundle reads {shape} "
                                    f"({', '.join(TENSOR_AXES)})")
        points, invalid = self.pre.run(None, {TENSOR_INPUT: np.ascontiguousarray(tensor)})
        if int(invalid):
            raise RuntimeInputError("detect_tensor: tensor holds NaN/Inf or negative power "
                                    "(checked on its Doppler-mean cube)")
        return points

    # ----------------------------------------------------------------- whole pipeline

    @_locked
    def detect_tensor(self, tensor: np.ndarray) -> Detections:
        """Detect in one 4D radar tensor of the manifest's shape (doppler, range, azimuth, elevation)."""
        t0 = time.perf_counter()
        points = self.preprocess_tensor(tensor)
        t1 = time.perf_counter()
        det = self.detect_points(points)
        det.milliseconds = {"preprocess": 1e3 * (t1 - t0), **det.milliseconds}
        return det

    @_locked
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
        det.milliseconds = {"preprocess": 1e3 * (t1 - t0), **det.milliseconds}
        return det

    @_locked
    def reset(self) -> None:
        """Forget the frame history (a new sequence starts)."""
        if self.kind == "points":
            self.history.reset()

    @_locked
    def end_profiling(self) -> dict[str, Path]:
        """Stop the profiler of a pipeline opened with ``profile_dir``; the JSON file of each graph."""
        return {key: Path(sess.end_profiling()) for key, sess in zip(GRAPHS, (self.pre, self.model))}

    def close(self) -> None:
        """Release the onnxruntime sessions (the C pipeline's ``close``; the object is unusable after)."""
        with self._lock:
            self.pre = self.model = None
            self._closed = True
