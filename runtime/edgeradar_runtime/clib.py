"""The C runtime (``libedgeradar.so``, ``runtime/include/edgeradar.h``) from Python, through ctypes.

:class:`CPipeline` has the API of :class:`~edgeradar_runtime.Pipeline` (``detect_tensor``, ``push``,
``reset``, ``close``) and returns the same :class:`~edgeradar_runtime.Detections`; the work runs in
C: manifest, sha256 checks, frame history, onnxruntime's C API, decoding and NMS. It lets the
Python side replay and time the C path (``edgeradar-runtime check`` / ``bench``) and lets tests
hold the two paths together.

The library is looked up at ``$EDGERADAR_LIB`` if set, else ``runtime/build/libedgeradar.so``
beside this package in a source checkout (``make -C runtime`` builds it). ``pip install ./runtime``
installs this binding but not the library: set ``$EDGERADAR_LIB`` to a built one. :func:`available` says whether it loads;
:func:`unavailable_reason` says why not. C failures raise the runtime's own errors: bad input
:class:`RuntimeInputError`, bad bundles :class:`BundleError`, anything else :class:`CLibError`,
each with the C library's message (``er_last_error()``).
"""

from __future__ import annotations

import ctypes
import functools
import os
import threading
from pathlib import Path

import numpy as np

from .bundle_format import MANIFEST, POINT_INPUT_COLUMNS, read_anchors, read_manifest
from .errors import BundleError, EdgeRadarRuntimeError, RuntimeInputError
from .frames import as_real_array
from .pipeline import Detections

__all__ = ["CLibError", "CPipeline", "available", "library_path", "unavailable_reason", "version"]

LIBRARY_ENV = "EDGERADAR_LIB"
BOX_FIELDS = ("x", "y", "z", "l", "w", "h", "yaw", "vx", "vy", "score")

# edgeradar.h status codes (never renumbered)
ER_OK = 0
ER_CODES = {-1: "ER_EARG", -2: "ER_ESHAPE", -3: "ER_EVALUE", -4: "ER_EORDER", -5: "ER_ETOOMANY", -6: "ER_ETRUNC",
            -7: "ER_EKIND", -8: "ER_EBUNDLE", -9: "ER_EHASH", -10: "ER_EVERSION", -11: "ER_EORT", -12: "ER_ENOMEM"}
_INPUT_CODES = {"ER_EARG", "ER_ESHAPE", "ER_EVALUE", "ER_EORDER", "ER_ETOOMANY", "ER_EKIND"}
_BUNDLE_CODES = {"ER_EBUNDLE", "ER_EHASH", "ER_EVERSION"}


class CLibError(EdgeRadarRuntimeError, RuntimeError):
    """The C library failed for a reason other than its input (onnxruntime, memory); ``code`` is ER_E*.

    A runtime error like the others, so the ``edgeradar-runtime`` commands print it as one line."""

    def __init__(self, message: str, code: str = ""):
        super().__init__(message)
        self.code = code


class _Box(ctypes.Structure):
    _fields_ = [(name, ctypes.c_float) for name in BOX_FIELDS] + [("label", ctypes.c_int32)]


class _RunStats(ctypes.Structure):
    _fields_ = [("preprocess_ms", ctypes.c_double), ("detector_ms", ctypes.c_double),
                ("postprocess_ms", ctypes.c_double), ("dropped_points", ctypes.c_int64),
                ("dropped_pillars", ctypes.c_int64)]


class _OpenOptions(ctypes.Structure):
    _fields_ = [("struct_size", ctypes.c_size_t), ("intra_op_threads", ctypes.c_int32),
                ("providers", ctypes.c_char_p)]


def library_path() -> Path:
    """Where the library is looked up: ``$EDGERADAR_LIB``, else ``runtime/build/libedgeradar.so``."""
    env = os.environ.get(LIBRARY_ENV)
    return Path(env) if env else Path(__file__).resolve().parent.parent / "build" / "libedgeradar.so"


def _declare(lib: ctypes.CDLL) -> ctypes.CDLL:
    p, size, i64p = ctypes.c_void_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_int64)
    box_p, size_p = ctypes.POINTER(_Box), ctypes.POINTER(ctypes.c_size_t)
    f32p, f64p = ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_double)
    signatures = {
        "er_pipeline_open_with": (ctypes.c_int, [ctypes.c_char_p, ctypes.POINTER(_OpenOptions), ctypes.POINTER(p)]),
        "er_open_options_init": (None, [ctypes.POINTER(_OpenOptions)]),
        "er_pipeline_run_tensor": (ctypes.c_int, [p, f32p, i64p, size, box_p, size, size_p]),
        "er_pipeline_run_points": (ctypes.c_int, [p, f32p, size, size, ctypes.c_double, f64p, box_p, size, size_p]),
        "er_pipeline_reset": (None, [p]),
        "er_pipeline_close": (None, [p]),
        "er_pipeline_last_run": (ctypes.c_int, [p, ctypes.POINTER(_RunStats)]),
        "er_pipeline_max_boxes": (size, [p]),
        "er_last_error": (ctypes.c_char_p, []),
        "er_version": (ctypes.c_char_p, []),
    }
    for name, (restype, argtypes) in signatures.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, argtypes
    return lib


@functools.lru_cache(maxsize=None)
def _in_checkout() -> bool:
    """Whether this package sits in a source checkout (``runtime/`` with its Makefile), not in site-packages."""
    return (Path(__file__).resolve().parent.parent / "Makefile").is_file()


def _not_built_reason(path: str) -> str:
    if os.environ.get(LIBRARY_ENV):
        return f"{path} (${LIBRARY_ENV}) is not a file"
    if not _in_checkout():   # `pip install ./runtime` ships this binding, never the .so
        return (f"libedgeradar.so is not part of the installed package (pip install ships the Python runtime and "
                f"this ctypes binding only): build it in a checkout with `make -C runtime` and set "
                f"{LIBRARY_ENV}=/path/to/runtime/build/libedgeradar.so")
    return f"{path} is not built (run `make -C runtime`, or set {LIBRARY_ENV})"


def _load(path: str) -> tuple[ctypes.CDLL | None, str]:
    if not Path(path).is_file():
        return None, _not_built_reason(path)
    try:
        return _declare(ctypes.CDLL(path)), ""
    except (OSError, AttributeError) as exc:
        return None, f"{path} does not load: {str(exc).splitlines()[0][:200]}"


def _lib() -> ctypes.CDLL:
    lib, reason = _load(str(library_path()))
    if lib is None:
        raise CLibError(f"C runtime unavailable: {reason}")
    return lib


def available() -> bool:
    """Whether ``libedgeradar.so`` is built and loads."""
    return _load(str(library_path()))[0] is not None


def unavailable_reason() -> str:
    """Why :func:`available` is False ("" when it is True)."""
    return _load(str(library_path()))[1]


def version() -> str:
    """``er_version()`` of the library."""
    return _lib().er_version().decode()


def _check(lib: ctypes.CDLL, rc: int, opening: bool = False) -> None:
    """Raise what the Python runtime raises for the same failure (an onnxruntime failure while
    opening is a graph that does not load: BundleError, as Pipeline raises)."""
    if rc == ER_OK:
        return
    code = ER_CODES.get(rc, f"code {rc}")
    message = lib.er_last_error().decode(errors="replace") or code
    if code in _INPUT_CODES:
        raise RuntimeInputError(message)
    if code in _BUNDLE_CODES or (opening and code == "ER_EORT"):
        raise BundleError(message)
    raise CLibError(message, code)


def _locked(method):
    """Hold the pipeline's lock for the call: a CPipeline may be shared by threads, as a Pipeline."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self._lock:
            if not self._handle:
                raise RuntimeInputError(f"{self.bundle}: {method.__name__} on a closed CPipeline")
            return method(self, *args, **kwargs)
    return wrapper


class CPipeline:
    """A bundle opened in the C runtime.

    ``providers``: onnxruntime execution provider names (or short names: cpu, cuda, tensorrt) in
    priority order, default ``None``: ``$EDGERADAR_PROVIDERS``, else the CPU; ``threads``: intra-op
    threads, default ``None``: ``$EDGERADAR_THREADS``, else onnxruntime's. The C library resolves
    both as :class:`~edgeradar_runtime.Pipeline` does. ``stage_ms`` holds the latest call's
    ``{"preprocess", "detector", "postprocess"}`` milliseconds.
    """

    def __init__(self, bundle: str | Path, providers: list[str] | tuple[str, ...] | None = None,
                 threads: int | None = None):
        self._lib = _lib()
        self._handle = ctypes.c_void_p()
        self._lock = threading.Lock()
        self.bundle = Path(bundle)
        opts = _OpenOptions()
        self._lib.er_open_options_init(ctypes.byref(opts))
        opts.intra_op_threads = int(threads or 0)
        opts.providers = ",".join(providers).encode() if providers else None
        _check(self._lib, self._lib.er_pipeline_open_with(str(self.bundle).encode(), ctypes.byref(opts),
                                                          ctypes.byref(self._handle)), opening=True)
        try:  # then Python's reader: it refuses what the C reader alone accepts (reversed anchor ranges,
            # thresholds outside [0, 1]); the C errors above are the C library's own
            self.manifest = read_manifest(self.bundle)
            read_anchors(self.manifest["anchors"], str(self.bundle / MANIFEST))
        except BaseException:
            self.close()   # nothing half-open is left behind
            raise
        self.kind = self.manifest["preprocess"]["kind"]
        self.class_name = self.manifest["class"]
        self.max_boxes = int(self._lib.er_pipeline_max_boxes(self._handle))
        self._boxes = (_Box * max(self.max_boxes, 1))()
        self.stage_ms: dict[str, float] = {}

    def _detections(self, rc: int, count: ctypes.c_size_t) -> Detections:
        _check(self._lib, rc)
        stats = _RunStats()
        _check(self._lib, self._lib.er_pipeline_last_run(self._handle, ctypes.byref(stats)))
        raw = np.ctypeslib.as_array(self._boxes)[: count.value]
        values = np.stack([raw[name].astype(np.float64) for name in BOX_FIELDS], axis=1).reshape(-1, len(BOX_FIELDS))
        self.stage_ms = {"preprocess": stats.preprocess_ms, "detector": stats.detector_ms,
                         "postprocess": stats.postprocess_ms}
        return Detections(values[:, :7], values[:, 7:9], values[:, 9], self.class_name, int(stats.dropped_points),
                          int(stats.dropped_pillars), dict(self.stage_ms))

    @_locked
    def detect_tensor(self, tensor: np.ndarray) -> Detections:
        """One radar tensor in the bundle's shape (as :meth:`Pipeline.detect_tensor`)."""
        data = np.ascontiguousarray(as_real_array(tensor, "detect_tensor: tensor"))
        shape = np.asarray(data.shape, dtype=np.int64)
        count = ctypes.c_size_t()
        rc = self._lib.er_pipeline_run_tensor(self._handle, data.ctypes.data_as(ctypes.POINTER(ctypes.c_float)),
                                              shape.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), data.ndim,
                                              self._boxes, self.max_boxes, ctypes.byref(count))
        return self._detections(rc, count)

    @_locked
    def push(self, points: np.ndarray, pose: np.ndarray, timestamp: float) -> Detections:
        """Add the newest frame (N, 5: x, y, z, rcs, v_r) with its pose; detect (as :meth:`Pipeline.push`)."""
        pts = np.ascontiguousarray(as_real_array(points, "push: points"))
        # the C call takes rows, columns, 16 pose values and one time: other shapes cannot reach it
        if pts.ndim != 2:
            raise RuntimeInputError(f"push: points have shape {pts.shape}; expected (N, {len(POINT_INPUT_COLUMNS)}) "
                                    f"{', '.join(POINT_INPUT_COLUMNS)}")
        pose = np.ascontiguousarray(as_real_array(pose, "push: pose", np.float64))
        if pose.shape != (4, 4):
            raise RuntimeInputError(f"push: pose has shape {pose.shape}; expected a 4x4 sensor-to-world matrix")
        stamp = as_real_array(timestamp, "push: timestamp", np.float64)
        if stamp.shape != ():
            raise RuntimeInputError(f"push: timestamp has shape {stamp.shape}; expected one number (seconds)")
        count = ctypes.c_size_t()
        rc = self._lib.er_pipeline_run_points(self._handle, pts.ctypes.data_as(ctypes.POINTER(ctypes.c_float)),
                                              pts.shape[0], pts.shape[1], float(stamp),
                                              pose.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                                              self._boxes, self.max_boxes, ctypes.byref(count))
        return self._detections(rc, count)

    @_locked
    def reset(self) -> None:
        """Forget the frame history (a new sequence starts)."""
        self._lib.er_pipeline_reset(self._handle)

    def close(self) -> None:
        """Release the C pipeline (idempotent)."""
        lock = getattr(self, "_lock", None)
        if lock is None:  # __init__ failed before the handle existed
            return
        with lock:
            if self._handle:
                self._lib.er_pipeline_close(self._handle)
                self._handle = ctypes.c_void_p()

    def __enter__(self) -> "CPipeline":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()
