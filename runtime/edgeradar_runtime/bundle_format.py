"""The bundle format: every name and number both sides of a bundle must agree on, in one place.

``edgeradar export`` (the training side) writes bundles with these constants and the
runtime (Python here, C in ``runtime/src``) reads them; neither side defines them again.
A bundle is a folder::

    manifest.json       MANIFEST: format FORMAT_NAME, format_version FORMAT_VERSION, files + sha256, ...
    preprocess.onnx     PREPROCESS_GRAPH
                          tensor bundles: TENSOR_INPUT (D, R, A, E) float32 -> TENSOR_OUTPUTS
                          point bundles:  POINT_INPUTS -> POINT_OUTPUTS (FrameHistory's padded arrays)
    model.onnx          MODEL_GRAPH: MODEL_INPUTS (points (M, C) float32, mask (M,) bool) -> MODEL_OUTPUTS
    reference/          optional (``edgeradar export --reference-frames N``): REFERENCE_DIR
        frame_000.npy     one input frame each: a (D, R, A, E) tensor or an (N, 5) point frame
        poses.npy         point bundles: (N, 4, 4) float64 sensor-to-world pose per frame
        timestamps.npy    point bundles: (N,) float64 seconds, strictly increasing
        boxes.json        REFERENCE_BOXES: the training side's boxes on each frame

The point columns a point bundle takes are :data:`POINT_INPUT_COLUMNS`; its preprocessing
graph emits :data:`POINT_OUTPUT_COLUMNS`. The box coding is here too: the anchors
(:class:`AnchorSpec`, the manifest's ``anchors``), the residual code (:data:`BOX_CODE`,
:func:`encode`, :func:`decode`) and the two-bin heading direction (:data:`DIR_OFFSET`,
:func:`direction_bin`); :func:`box_coding_entry` is the manifest's ``box_coding``.

:func:`read_manifest` checks that a manifest *is* a manifest (an object with the required
entries of the right types) before anything reads it, so a wrong file is one
:class:`~edgeradar_runtime.errors.BundleError` naming the entry, never a KeyError.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path, PurePosixPath

import numpy as np

from .errors import BundleError

FORMAT_NAME = "edgeradar-bundle"
FORMAT_VERSION = 1                 # what `edgeradar export` writes
SUPPORTED_VERSIONS = (1,)          # what this runtime reads
MANIFEST = "manifest.json"
PREPROCESS_GRAPH = "preprocess.onnx"
MODEL_GRAPH = "model.onnx"

BUNDLE_KINDS = ("tensor", "points")
TENSOR_INPUT = "tensor"
TENSOR_AXES = ("doppler", "range", "azimuth", "elevation")
TENSOR_OUTPUTS = ("points", "invalid")
POINT_INPUTS = ("points", "counts", "poses", "timestamps")
POINT_OUTPUTS = ("features", "valid")
MODEL_INPUTS = ("points", "mask")
MODEL_OUTPUTS = ("cls_logits", "box_deltas", "dir_logits", "dropped")

POINT_INPUT_COLUMNS = ("x", "y", "z", "rcs", "v_r")
POINT_OUTPUT_COLUMNS = ("x", "y", "z", "v_r", "rcs", "rho", "dt")
DEFAULT_MAX_POINTS = 1024          # points per frame a point graph holds (an ARS548 frame: at most 800)

# The manifest's ``precision`` entry (``edgeradar export --precision``): {"name": one of
# PRECISIONS, "graphs": {PREPROCESS_GRAPH: .., MODEL_GRAPH: ..}, "details": {..},
# "calibration": {..} or null}. Only the detector graph changes precision; every graph's
# inputs and outputs stay as listed above (float32), so a runtime runs any of them unchanged.
# A bundle written before the entry existed computes in float32 (``--fp16-weights`` stored weights only).
PRECISIONS = ("fp32", "fp16", "int8")
DEFAULT_PRECISION = "fp32"
# int8's activation ranges from the calibration frames (export --calibration-method; the manifest's
# precision.details.calibration_method): each tensor's observed min-max, or a percentile range
CALIBRATION_METHODS = ("minmax", "percentile")
DEFAULT_CALIBRATION_METHOD = "minmax"

BOX_COLUMNS = ("x", "y", "z", "l", "w", "h", "yaw")
BOX_CODE = ("tx", "ty", "tz", "tl", "tw", "th", "tyaw", "vx", "vy")
DIR_OFFSET = math.pi / 4           # OpenPCDet's dir_offset for two-bin direction classification
DIR_BINS = 2

REFERENCE_DIR = "reference"
REFERENCE_BOXES = f"{REFERENCE_DIR}/boxes.json"
REFERENCE_POSES = f"{REFERENCE_DIR}/poses.npy"
REFERENCE_TIMESTAMPS = f"{REFERENCE_DIR}/timestamps.npy"


# ----------------------------------------------------------------------------- box coding
#
# Residual coding (SECOND / OpenPCDet's ResidualCoder) against anchors at the head's cell
# centres, with d = sqrt(la^2 + wa^2): x = tx d + xa, y = ty d + ya, z = tz ha + za,
# l = exp(tl) la, w = exp(tw) wa, h = exp(th) ha, yaw = tyaw + yaw_a, velocity = (vx, vy);
# a two-bin direction classifier resolves yaw +- pi (DIR_OFFSET, DIR_BINS).

@dataclasses.dataclass(frozen=True)
class AnchorSpec:
    """Anchors on the head grid: ``(H, W)`` cells over ``x_range`` x ``y_range`` (m)."""

    bev_shape: tuple[int, int]          # H (y), W (x)
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    size: tuple[float, float, float]    # l, w, h (m)
    z_center: float
    rotations: tuple[float, ...] = (0.0, np.pi / 2)

    @property
    def per_cell(self) -> int:
        return len(self.rotations)

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @staticmethod
    def from_dict(d: dict) -> "AnchorSpec":
        return AnchorSpec(tuple(d["bev_shape"]), tuple(d["x_range"]), tuple(d["y_range"]), tuple(d["size"]),
                          float(d["z_center"]), tuple(d["rotations"]))

    def anchors(self) -> np.ndarray:
        """``(H, W, A, 7)`` anchor boxes, the order of the flattened head outputs."""
        h, w = self.bev_shape
        xs = self.x_range[0] + (np.arange(w) + 0.5) * (self.x_range[1] - self.x_range[0]) / w
        ys = self.y_range[0] + (np.arange(h) + 0.5) * (self.y_range[1] - self.y_range[0]) / h
        out = np.zeros((h, w, self.per_cell, 7))
        out[..., 0] = xs[None, :, None]
        out[..., 1] = ys[:, None, None]
        out[..., 2] = self.z_center
        out[..., 3:6] = self.size
        out[..., 6] = np.asarray(self.rotations)[None, None, :]
        return out


def encode(boxes: np.ndarray, velocities: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """Residual targets ``(N, 9)`` of boxes ``(N, 7)`` against their anchors ``(N, 7)``."""
    d = np.hypot(anchors[:, 3], anchors[:, 4])
    t = np.empty((len(boxes), 9))
    t[:, 0] = (boxes[:, 0] - anchors[:, 0]) / d
    t[:, 1] = (boxes[:, 1] - anchors[:, 1]) / d
    t[:, 2] = (boxes[:, 2] - anchors[:, 2]) / anchors[:, 5]
    t[:, 3:6] = np.log(boxes[:, 3:6] / anchors[:, 3:6])
    t[:, 6] = boxes[:, 6] - anchors[:, 6]
    t[:, 7:9] = velocities
    return t


def direction_bin(yaw: np.ndarray) -> np.ndarray:
    """Two-bin heading direction: 1 when the yaw, shifted by ``DIR_OFFSET``, lies in [pi, 2 pi)."""
    return (np.mod(np.asarray(yaw) - DIR_OFFSET, 2 * np.pi) >= np.pi).astype(np.int64)


def decode(deltas: np.ndarray, anchors: np.ndarray, dir_bins: np.ndarray | None = None):
    """Boxes ``(N, 7)`` and velocities ``(N, 2)`` from residuals ``(N, 9)`` and anchors ``(N, 7)``."""
    d = np.hypot(anchors[:, 3], anchors[:, 4])
    boxes = np.empty((len(deltas), 7))
    boxes[:, 0] = deltas[:, 0] * d + anchors[:, 0]
    boxes[:, 1] = deltas[:, 1] * d + anchors[:, 1]
    boxes[:, 2] = deltas[:, 2] * anchors[:, 5] + anchors[:, 2]
    boxes[:, 3:6] = np.exp(np.clip(deltas[:, 3:6], -5, 5)) * anchors[:, 3:6]
    yaw = deltas[:, 6] + anchors[:, 6]
    if dir_bins is not None:
        yaw = np.mod(yaw - DIR_OFFSET, np.pi) + DIR_OFFSET + np.pi * np.asarray(dir_bins)
    boxes[:, 6] = (yaw + np.pi) % (2 * np.pi) - np.pi
    return boxes, deltas[:, 7:9].astype(np.float64)


def box_coding_entry() -> dict:
    """The manifest's ``box_coding`` entry: what :func:`decode` assumes, written down for other runtimes."""
    return {"code": list(BOX_CODE), "kind": "residual", "dir_offset": DIR_OFFSET, "dir_bins": DIR_BINS}


def precision_entry(name: str, details: dict, calibration: dict | None) -> dict:
    """The manifest's ``precision`` entry."""
    return {"name": name, "graphs": {PREPROCESS_GRAPH: DEFAULT_PRECISION, MODEL_GRAPH: name},
            "details": details, "calibration": calibration}


def bundle_precision(manifest: dict) -> str:
    """The detector graph's precision (``fp32`` for bundles written before the entry existed)."""
    return manifest.get("precision", {}).get("name", DEFAULT_PRECISION)


def reference_frame_name(index: int) -> str:
    return f"{REFERENCE_DIR}/frame_{index:03d}.npy"


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file, read in 1 MiB chunks (the manifest's file hashes)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def file_entry(path: str | Path) -> dict:
    """The manifest entry of one file: ``{"sha256": ..., "bytes": ...}``."""
    return {"sha256": file_sha256(path), "bytes": Path(path).stat().st_size}


# ----------------------------------------------------------------------------- manifest checks

def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _type_name(v) -> str:
    return {str: "text", bool: "true/false", list: "a list", dict: "an object", type(None): "null"}.get(
        type(v), type(v).__name__)


def _need(obj: dict, key: str, kind, where: str):
    """``obj[key]`` checked to be of ``kind`` (a type, or "int"); a BundleError naming the entry otherwise."""
    if key not in obj:
        raise BundleError(f"{where}: no {key!r} entry (not an edgeradar bundle manifest?)")
    v = obj[key]
    ok = _is_int(v) if kind == "int" else (isinstance(v, (int, float)) and not isinstance(v, bool)
                                          if kind == "number" else isinstance(v, kind))
    if not ok:
        want = {"int": "an integer", "number": "a number", str: "text", dict: "an object", list: "a list"}[kind]
        raise BundleError(f"{where}: {key!r} is {_type_name(v)} ({v!r:.60}); expected {want}")
    return v


def _check_files(files: dict, where: str) -> None:
    for name, info in files.items():
        p = PurePosixPath(name)
        if p.is_absolute() or ".." in p.parts or not name:
            raise BundleError(f"{where}: file entry {name!r} points outside the bundle")
        if not isinstance(info, dict) or not isinstance(info.get("sha256"), str):
            raise BundleError(f"{where}: file entry {name!r} has no sha256 text")


def _check_box_coding(coding: dict, where: str) -> None:
    """The bundle's ``box_coding`` must be the one :func:`decode` assumes (the C runtime checks the same)."""
    entry = box_coding_entry()
    kind, bins, code = coding.get("kind"), coding.get("dir_bins"), coding.get("code")
    offset = coding.get("dir_offset")
    same_offset = isinstance(offset, (int, float)) and not isinstance(offset, bool) and \
        math.isclose(offset, DIR_OFFSET, rel_tol=0, abs_tol=1e-9)
    if (kind, bins, code) != (entry["kind"], entry["dir_bins"], entry["code"]) or not same_offset:
        terms = len(code) if isinstance(code, list) else 0
        raise BundleError(f"{where}: box coding {kind} with {bins} direction bins, {terms} terms and direction "
                          f"offset {offset}; this runtime decodes {entry['kind']} coding with {DIR_BINS} bins, "
                          f"{len(BOX_CODE)} terms ({' '.join(BOX_CODE)}) and offset pi/4")


def check_postprocess(post: dict, where: str) -> None:
    """Every decoding/NMS parameter present: a missing one is refused, never read as a default."""
    for key in ("score_threshold", "nms_iou"):
        if not math.isfinite(_need(post, key, "number", f"{where}: postprocess")):
            raise BundleError(f"{where}: postprocess {key!r} is {post[key]}; expected a finite number")
    for key in ("pre_nms_max", "post_nms_max"):
        if _need(post, key, "int", f"{where}: postprocess") < 1:
            raise BundleError(f"{where}: postprocess {key!r} is {post[key]}; expected at least 1")


def validate_manifest(manifest, where: str) -> dict:
    """Raise :class:`BundleError` unless ``manifest`` has the entries the runtime reads, of the right types."""
    if not isinstance(manifest, dict):
        raise BundleError(f"{where}: the manifest is {_type_name(manifest)}; expected a JSON object "
                          f"(not an edgeradar bundle manifest)")
    fmt = manifest.get("format")
    if fmt != FORMAT_NAME:
        raise BundleError(f"{where}: format {fmt!r}; expected {FORMAT_NAME!r}")
    version = manifest.get("format_version")
    if not _is_int(version):
        raise BundleError(f"{where}: format_version is {_type_name(version)} ({version!r}); expected an integer")
    if version not in SUPPORTED_VERSIONS:
        raise BundleError(f"{where}: bundle format version {version}; this runtime reads "
                          f"{', '.join(map(str, SUPPORTED_VERSIONS))}")
    files = _need(manifest, "files", dict, where)
    _check_files(files, where)
    pre = _need(manifest, "preprocess", dict, where)
    model = _need(manifest, "model", dict, where)
    for section, key in ((pre, "preprocess"), (model, "model")):
        graph = _need(section, "graph", str, f"{where}: {key}")
        if graph not in files:
            raise BundleError(f"{where}: {key} graph {graph!r} is not listed (with its sha256) under 'files'")
    kind = _need(pre, "kind", str, f"{where}: preprocess")
    if kind not in BUNDLE_KINDS:
        raise BundleError(f"{where}: preprocess kind {kind!r}; expected one of {', '.join(BUNDLE_KINDS)}")
    if kind == "tensor":
        shape = _need(pre, "shape", list, f"{where}: preprocess")
        if len(shape) != 4 or not all(_is_int(s) and s > 0 for s in shape):
            raise BundleError(f"{where}: preprocess shape {shape!r}; expected 4 positive integers "
                              f"({', '.join(TENSOR_AXES)})")
    else:
        for key in ("frames", "max_points"):
            if _need(pre, key, "int", f"{where}: preprocess") < 1:
                raise BundleError(f"{where}: preprocess {key} is {pre[key]}; expected at least 1")
    features = _need(model, "features", list, f"{where}: model")
    if not features or not all(isinstance(f, str) for f in features):
        raise BundleError(f"{where}: model features {features!r}; expected a list of column names")
    _need(manifest, "anchors", dict, where)
    _check_box_coding(_need(manifest, "box_coding", dict, where), where)
    check_postprocess(_need(manifest, "postprocess", dict, where), where)
    _need(manifest, "class", str, where)
    if "precision" in manifest:
        name = _need(_need(manifest, "precision", dict, where), "name", str, f"{where}: precision")
        if name not in PRECISIONS:
            raise BundleError(f"{where}: precision {name!r}; this runtime knows {', '.join(PRECISIONS)}")
    if "reference" in manifest:
        ref = _need(manifest, "reference", dict, where)
        _need(ref, "frames", "int", f"{where}: reference")
        _check_files(_need(ref, "files", dict, f"{where}: reference"), f"{where}: reference")
        _need(ref, "boxes_atol", "number", f"{where}: reference")
    return manifest


def read_manifest(bundle: str | Path) -> dict:
    """Read and check ``bundle/manifest.json`` (see :func:`validate_manifest`)."""
    bundle = Path(bundle)
    path = bundle / MANIFEST
    if not path.is_file():
        raise BundleError(f"{bundle}: no {MANIFEST} (not an edgeradar bundle?)")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise BundleError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BundleError(f"{path}: cannot be read ({type(exc).__name__}: {exc})") from None
    return validate_manifest(manifest, str(path))


def verify_files(bundle: str | Path, files: dict) -> None:
    """Raise :class:`BundleError` unless each listed file exists with the manifest's sha256."""
    bundle = Path(bundle)
    for name, info in files.items():
        path = bundle / name
        if not path.is_file():
            raise BundleError(f"{path}: missing from the bundle (listed in {MANIFEST})")
        if file_sha256(path) != info["sha256"]:
            raise BundleError(f"{path}: sha256 does not match the manifest (file changed or corrupt)")

