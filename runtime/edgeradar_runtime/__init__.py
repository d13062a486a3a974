"""edgeradar runtime: run exported edgeradar bundles with numpy + onnxruntime.

This package never imports torch or the training-side ``edgeradar`` package;
``tests/runtime/test_isolation.py`` checks that in a fresh interpreter and
``tests/runtime/test_install.py`` installs it alone into a fresh virtual environment.

The public API is what ``__all__`` lists, plus :mod:`edgeradar_runtime.bundle_format`,
the one module that defines the bundle format (format name and version, file and graph
input/output names, point columns, box coding). The training side (``edgeradar``,
``export/``) imports from these two places only:

- :class:`Pipeline`: open a bundle, ``detect_tensor`` / ``push`` / ``reset``, returning :class:`Detections`
- :func:`bench_bundle`, :func:`check_bundle`: the ``edgeradar-runtime bench`` / ``check`` commands as functions
- :func:`profile_bundle`: ``bench --profile-dir``, onnxruntime's per-operator profile of a bundle's graphs
- :func:`session_options`: the onnxruntime session options every edgeradar session uses
- :func:`timing_environment`: the runtime (version, source hash), libraries and machine a benchmark ran on;
  :func:`same_environment`: whether a recorded one is this process's
- rotated IoU (:func:`iou_bev`, :func:`iou_3d`), decoding and NMS (:func:`postprocess`)
- the multi-frame history and padded graph inputs (:class:`FrameHistory`, :func:`pack_frames`)
- errors: :class:`BundleError`, :class:`RuntimeInputError` (both :class:`EdgeRadarRuntimeError`)
"""

__version__ = "0.1.0"

from . import bundle_format
from .bench import bench_bundle
from .boxes import bev_corners, convex_intersection_area, iou_3d, iou_bev
from .bundle_format import AnchorSpec, decode, direction_bin, encode, file_sha256, read_manifest
from .check import check_bundle
from .op_profile import profile_bundle
from .environment import same_environment, timing_environment
from .errors import BundleError, EdgeRadarRuntimeError, RuntimeInputError
from .frames import Frame, FrameHistory, as_real_array, check_frame, pack_frames, unpack_points
from .pipeline import STAGES, Detections, Pipeline
from .postprocess import NMS_WAYS, PostProcess, postprocess, rotated_nms, sigmoid
from .providers import PROVIDERS_ENV, THREADS_ENV, resolve_providers, session_options
from .reference import ReferenceFrame, read_reference, write_reference
from .strict_json import finite_or_null

__all__ = [
    "AnchorSpec", "BundleError", "Detections", "EdgeRadarRuntimeError", "Frame", "FrameHistory", "NMS_WAYS",
    "PROVIDERS_ENV",
    "Pipeline", "PostProcess", "ReferenceFrame", "RuntimeInputError", "STAGES", "THREADS_ENV", "as_real_array",
    "bench_bundle",
    "bev_corners", "bundle_format", "check_bundle", "check_frame", "convex_intersection_area", "decode",
    "direction_bin", "encode", "file_sha256", "finite_or_null", "iou_3d", "iou_bev", "pack_frames", "postprocess", "read_manifest",
    "profile_bundle", "read_reference", "resolve_providers", "rotated_nms", "same_environment", "session_options", "sigmoid", "timing_environment", "unpack_points", "write_reference", "__version__",
]
