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
MODEL_OUTPUT_DTYPES = ("float32", "float32", "float32", "int64")   # read in this order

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

# The manifest's ``postprocess`` entry (:class:`~.postprocess.PostProcess`): thresholds in [0, 1], box counts >= 1
POSTPROCESS_UNIT_KEYS = ("score_threshold", "nms_iou")
POSTPROCESS_COUNT_KEYS = ("pre_nms_max", "post_nms_max")

# The manifest's ``anchors`` entry (:class:`AnchorSpec`), read as strictly as the C reader
# (runtime/src/manifest.c, read_anchors) reads it: at most ER_MAX_ROTATIONS rotations and 1e8 cells.
MAX_ANCHOR_ROTATIONS = 8
MAX_ANCHOR_CELLS = 10 ** 8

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
    """Every decoding/NMS parameter present and in range: a missing one is refused, never read as a default.

    ``score_threshold`` is a sigmoid score and ``nms_iou`` an IoU, so both lie in [0, 1] (a
    negative IoU threshold suppresses every overlapping pair: :func:`~.postprocess.rotated_nms`
    takes one when called directly, a bundle never).
    """
    for key in POSTPROCESS_UNIT_KEYS:
        value = _need(post, key, "number", f"{where}: postprocess")
        if not math.isfinite(value):
            raise BundleError(f"{where}: postprocess {key!r} is {post[key]}; expected a finite number")
        if not 0 <= value <= 1:
            raise BundleError(f"{where}: postprocess {key!r} is {value}; expected a number from 0 to 1")
    for key in POSTPROCESS_COUNT_KEYS:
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



# ----------------------------------------------------------------------------- checks when a bundle opens
#
# validate_manifest checks each entry's type; a Pipeline opening a bundle also checks that the
# entries agree with each other and with the graphs, before anything runs: the anchors
# (read_anchors); each graph's inputs and outputs as the manifest declares them (a graph entry's
# "inputs" / "outputs": [{"name", "dtype", "shape"}], a text axis being a named dynamic one) against
# the layout the runtime feeds and reads (graph_layout; the C reader, runtime/src/manifest.c, checks
# the same lists the same way); each onnxruntime session against those lists (GraphIO.agrees), and
# the detector's outputs against the anchors (check_head).

def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def read_anchors(entry: dict, where: str) -> AnchorSpec:
    """The manifest's ``anchors`` as an :class:`AnchorSpec`; a BundleError naming the key and what it must be."""
    expected = {
        "bev_shape": f"2 whole numbers >= 1 (H cells along y, W along x; at most {MAX_ANCHOR_CELLS:,} cells)",
        "x_range": "2 finite numbers, low < high (m)",
        "y_range": "2 finite numbers, low < high (m)",
        "size": "3 finite numbers > 0 (l, w, h in m)",
        "z_center": "a finite number (m)",
        "rotations": f"1 to {MAX_ANCHOR_ROTATIONS} finite numbers (the yaw of each anchor of a cell, rad)",
    }
    lengths = {"bev_shape": (2,), "x_range": (2,), "y_range": (2,), "size": (3,),
               "rotations": range(1, MAX_ANCHOR_ROTATIONS + 1)}
    for key, what in expected.items():
        v = entry.get(key)
        if key == "z_center":
            ok = _finite(v)
        else:
            ok = isinstance(v, list) and len(v) in lengths[key] and all(map(_finite, v))
        if ok and key == "bev_shape":
            ok = all(b >= 1 and b == int(b) for b in v) and v[0] * v[1] <= MAX_ANCHOR_CELLS
        elif ok and key in ("x_range", "y_range"):
            ok = v[0] < v[1]
        elif ok and key == "size":
            ok = all(x > 0 for x in v)
        if not ok:
            shown = f"{v!r:.60}" if key in entry else "missing"
            raise BundleError(f"{where}: manifest entry 'anchors' is malformed: anchors.{key} is {shown}; "
                              f"expected {what}")
    floats = {key: tuple(map(float, entry[key])) for key in ("x_range", "y_range", "size", "rotations")}
    return AnchorSpec((int(entry["bev_shape"][0]), int(entry["bev_shape"][1])), floats["x_range"],
                      floats["y_range"], floats["size"], float(entry["z_center"]), floats["rotations"])


def _shape_text(shape) -> str:
    axes = ["any" if d is None else str(d) for d in shape]
    return f"({axes[0]},)" if len(axes) == 1 else f"({', '.join(axes)})"


@dataclasses.dataclass(frozen=True)
class GraphIO:
    """One graph input or output: ``name`` (None: any, outputs being read in order), numpy ``dtype``
    (None: any) and ``shape`` (None: any rank; per axis a size, an axis name (dynamic), or None: any size)."""

    name: str | None
    dtype: str | None
    shape: tuple | None

    def describe(self) -> str:
        shape = "of any shape" if self.shape is None else _shape_text(self.shape)
        return " ".join(x for x in (self.name, self.dtype or "any type", shape) if x)

    def accepts(self, declared: "GraphIO") -> bool:
        """``declared`` has this layout's type and shape (a named axis only where any size goes, as in C)."""
        if self.dtype is not None and declared.dtype != self.dtype:
            return False
        return self.shape is None or (len(declared.shape) == len(self.shape) and
                                      all(w is None or d == w for d, w in zip(declared.shape, self.shape)))

    def agrees(self, declared: "GraphIO") -> bool:
        """A graph's own input or output has the declared name, type and rank, and its sizes where both are fixed."""
        return (self.name, self.dtype, len(self.shape)) == (declared.name, declared.dtype, len(declared.shape)) and \
            all(not (_is_int(g) and _is_int(d)) or g == d for g, d in zip(self.shape, declared.shape))


def graph_layout(manifest: dict) -> dict[str, tuple[tuple[GraphIO, ...], tuple[GraphIO, ...], str]]:
    """Per graph entry (``preprocess``, ``model``): the inputs the runtime feeds, the outputs it reads, and
    the manifest keys they follow from."""
    pre = manifest["preprocess"]
    c = len(manifest["model"]["features"])
    if pre["kind"] == "tensor":
        pre_io = ((GraphIO(TENSOR_INPUT, "float32", tuple(pre["shape"])),),
                  (GraphIO(None, "float32", (None, c)), GraphIO(None, None, ())),
                  "preprocess.shape and model.features")
    else:
        f, p = pre["frames"], pre["max_points"]
        points, counts, poses, timestamps = POINT_INPUTS
        pre_io = ((GraphIO(points, "float32", (f, p, len(POINT_INPUT_COLUMNS))), GraphIO(counts, "int64", (f,)),
                   GraphIO(poses, "float64", (f, 4, 4)), GraphIO(timestamps, "float64", (f,))),
                  (GraphIO(None, "float32", (f * p, c)), GraphIO(None, "bool", (f * p,))),
                  "preprocess.frames, preprocess.max_points and model.features")
    points, mask = MODEL_INPUTS
    model_io = ((GraphIO(points, "float32", (None, c)), GraphIO(mask, "bool", (None,))),
                tuple(GraphIO(None, dtype, None) for dtype in MODEL_OUTPUT_DTYPES), "model.features")
    return {"preprocess": pre_io, "model": model_io}


def _declared(section: dict, key: str, side: str, where: str) -> tuple[GraphIO, ...]:
    out = []
    for e in _need(section, side, list, f"{where}: {key}"):
        shape = e.get("shape") if isinstance(e, dict) else None
        if not (isinstance(e, dict) and isinstance(e.get("name"), str) and isinstance(e.get("dtype"), str) and
                isinstance(shape, list) and all(isinstance(d, str) or (_finite(d) and d >= 0 and d == int(d))
                                                for d in shape)):
            raise BundleError(f"{where}: {key}.{side} entry {e!r:.80}; expected {{name, dtype, shape}} with a shape "
                              f"of sizes and axis names")
        out.append(GraphIO(e["name"], e["dtype"], tuple(d if isinstance(d, str) else int(d) for d in shape)))
    return tuple(out)


def _match(got: tuple[GraphIO, ...], want: tuple[GraphIO, ...], what: str, expected: str) -> None:
    """Declared ``got`` against the layout ``want``: inputs by name (all named), outputs in order."""
    names = [w.name for w in want]
    by_name = all(names)
    if len(got) != len(want) or (by_name and sorted(g.name for g in got) != sorted(names)):
        raise BundleError(f"{what} declares {', '.join(g.describe() for g in got) or 'none'}; {expected} "
                          f"{', '.join(w.describe() for w in want)}")
    for g in sorted(got, key=lambda g: names.index(g.name)) if by_name else got:
        w = want[names.index(g.name)] if by_name else want[got.index(g)]
        if not w.accepts(g):
            raise BundleError(f"{what} declares {g.describe()}; {expected} {w.describe()}")


def check_declared_io(manifest: dict, where: str) -> dict[str, tuple[tuple[GraphIO, ...], tuple[GraphIO, ...]]]:
    """Each graph entry's declared ``(inputs, outputs)``; a BundleError unless they are what the runtime feeds and reads."""
    declared = {}
    for key, (want_in, want_out, keys) in graph_layout(manifest).items():
        ins, outs = (_declared(manifest[key], key, side, where) for side in ("inputs", "outputs"))
        expected = f"this runtime (from {keys}) expects"
        _match(ins, want_in, f"{where}: {key}.inputs", expected)
        _match(outs, want_out, f"{where}: {key}.outputs", expected)
        declared[key] = (ins, outs)
    return declared


def check_graph_io(graph: str, key: str, own: tuple[tuple[GraphIO, ...], tuple[GraphIO, ...]], declared) -> None:
    """A graph's own ``(inputs, outputs)`` (its onnxruntime session's) against those the manifest declares."""
    for side, got, want in zip(("inputs", "outputs"), own, declared):
        order = (lambda ios: sorted(ios, key=lambda io: io.name)) if side == "inputs" else list   # outputs: in order
        got, want = order(got), order(want)
        if [g.name for g in got] != [w.name for w in want]:
            raise BundleError(f"{graph}: the graph's {side} are {', '.join(g.name for g in got)}; the manifest's "
                              f"{key}.{side} declares {', '.join(w.name for w in want)} (not the {key} graph?)")
        for g, w in zip(got, want):
            if not g.agrees(w):
                raise BundleError(f"{graph}: the graph's {side[:-1]} is {g.describe()}; the manifest's {key}.{side} "
                                  f"declares {w.describe()}")


def head_shapes(anchors: AnchorSpec) -> tuple[tuple[int, ...], ...]:
    """The shapes of the detector's outputs (MODEL_OUTPUTS, in order) that ``anchors`` decode."""
    a, (h, w) = anchors.per_cell, anchors.bev_shape
    return (a, h, w), (a * len(BOX_CODE), h, w), (a * DIR_BINS, h, w), (2,)


def check_head(anchors: AnchorSpec, outputs: tuple[GraphIO, ...], graph: str, where: str) -> None:
    """The detector graph's head outputs against the anchors: the sizes fixed in the graph must be theirs."""
    for out, shape in zip(outputs[:3], head_shapes(anchors)):
        if len(out.shape) != len(shape) or any(_is_int(d) and d != s for d, s in zip(out.shape, shape)):
            raise BundleError(f"{where}: anchors.bev_shape {list(anchors.bev_shape)} and anchors.rotations "
                              f"({anchors.per_cell} per cell) decode {out.name} {_shape_text(shape)}; {graph} "
                              f"outputs {_shape_text(out.shape)}")
