"""edgeradar export --precision fp32|fp16|int8: option errors, calibration, manifest, quantized graphs, runtimes."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from edgeradar.export.calibration import calibration_folder, calibration_frames
from edgeradar.export.onnx_export import ExportError, ParityError
from edgeradar.export.parity import matched_boxes
from edgeradar.export.precision import PRECISION_METHODS
from edgeradar_runtime import BundleError, Pipeline, check_bundle, clib
from edgeradar_runtime.bundle_format import DEFAULT_PRECISION, PRECISIONS, bundle_precision, validate_manifest

from ..faults.cli_helpers import assert_one_error_line, run_cli

# onnxruntime's quantized op types: none may appear in a preprocessing graph
QUANTIZED_OPS = ("QuantizeLinear", "DequantizeLinear", "QLinearConv", "QLinearMatMul", "ConvInteger",
                 "MatMulInteger", "DynamicQuantizeLinear")


# ---------------------------------------------------------------------------------------- fast: option errors

def test_unknown_precision_is_one_error_line(tmp_path):
    ran = run_cli("export", tmp_path / "model.pt", "--precision", "fp8")
    assert_one_error_line(ran, "unknown precision 'fp8'", "fp32, fp16, int8")


@pytest.mark.parametrize("args, needle", [
    (("--calibration", "somewhere"),
     "--calibration / --calibration-frames / --calibration-method apply to --precision int8, not fp32"),
    (("--precision", "fp16", "--calibration-frames", "8"), "apply to --precision int8, not fp16"),
    (("--calibration-method", "percentile"), "apply to --precision int8, not fp32"),
    (("--precision", "int8", "--calibration-method", "entropy"),
     "unknown --calibration-method 'entropy'; expected one of minmax, percentile"),
    (("--precision", "int8", "--fp16-weights"), "--fp16-weights (float16 weights, float32 compute) and --precision int8"),
])
def test_options_of_another_precision_are_refused(tmp_path, args, needle):
    assert_one_error_line(run_cli("export", tmp_path / "model.pt", *args), needle)


@pytest.mark.parametrize("where, why", [("", "is the input"), ("0001", "lies inside the input"),
                                        ("..", "holds the input")])
def test_a_bundle_over_the_calibration_frames_is_refused_before_anything_is_read(tmp_path, where, why):
    frames = tmp_path / "data" / "train"
    (frames / "0001").mkdir(parents=True)
    (frames / "0001" / "keep.txt").write_text("a frame")
    out = (frames / where) if where else frames
    for force in ((), ("--force",)):   # never, whatever --force says
        ran = run_cli("export", tmp_path / "model.pt", "--precision", "int8", "--calibration", frames,
                      "--out", out, *force)
        assert_one_error_line(ran, f"the output {why}", "choose another --out")
    assert (frames / "0001" / "keep.txt").read_text() == "a frame"


def test_a_bundle_inside_the_checkpoints_training_dataset_is_refused_when_it_calibrates_there(tmp_path,
                                                                                              monkeypatch):
    import edgeradar.export.bundle as bundle_module
    from edgeradar.errors import OutputError

    data = tmp_path / "train"
    data.mkdir()
    monkeypatch.setattr(bundle_module, "load_checkpoint", lambda path: {"training": {"dataset": str(data)}})
    with pytest.raises(OutputError, match=r"the output lies inside the input .*train\); choose another --out"):
        bundle_module.export_bundle(tmp_path / "model.pt", data / "bundle", precision="int8")
    assert list(data.iterdir()) == []   # refused before anything was written


@pytest.mark.parametrize("value", ["0", "-4"])
def test_max_points_below_one_is_refused_by_name(tmp_path, value):
    assert_one_error_line(run_cli("export", tmp_path / "model.pt", "--max-points", value),
                          f"--max-points {value}; expected an integer >= 1")


def test_every_calibration_method_maps_to_onnxruntimes():
    from edgeradar.export.precision import ONNXRUNTIME_CALIBRATION
    from edgeradar_runtime.bundle_format import CALIBRATION_METHODS

    assert tuple(ONNXRUNTIME_CALIBRATION) == CALIBRATION_METHODS


def test_calibration_folder_missing_names_the_path(tmp_path):
    recorded = {"training": {"dataset": str(tmp_path / "gone")}}
    with pytest.raises(ExportError, match=r"calibration folder \(the checkpoint's training dataset\) .*gone not found"):
        calibration_folder(recorded, None)
    with pytest.raises(ExportError, match=r"--calibration folder .*elsewhere not found"):
        calibration_folder(recorded, tmp_path / "elsewhere")
    with pytest.raises(ExportError, match="records no training dataset; pass --calibration DIR"):
        calibration_folder({"training": {}}, None)
    assert calibration_folder(recorded, tmp_path) == tmp_path


@pytest.mark.parametrize("count", [0, -3, 2.5, True])
def test_calibration_frame_count_must_be_a_positive_integer(count):
    from edgeradar.errors import ConfigError

    with pytest.raises(ConfigError, match=r"--calibration-frames .*; expected an integer >= 1"):
        calibration_frames({"training": {"dataset": "/nonexistent"}}, None, count)


def test_registry_names_are_the_bundle_formats():
    assert PRECISION_METHODS.names() == PRECISIONS and DEFAULT_PRECISION in PRECISIONS  # one list of names
    assert [PRECISION_METHODS.get(n).needs_calibration for n in PRECISIONS] == [False, False, True]


def test_manifest_precision_is_checked_and_old_bundles_read_as_fp32(runtime_free_manifest):
    assert bundle_precision(runtime_free_manifest) == "fp32"
    validate_manifest({**runtime_free_manifest, "precision": {"name": "int8"}}, "m")
    with pytest.raises(BundleError, match="precision 'int4'; this runtime knows fp32, fp16, int8"):
        validate_manifest({**runtime_free_manifest, "precision": {"name": "int4"}}, "m")


def test_boxes_are_matched_one_to_one_within_the_distance():
    a = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    b = np.array([[0.1, 0.0], [0.2, 0.0], [10.4, 0.0]])
    assert matched_boxes(a, b, 0.5) == 2   # the second box near the origin has no partner left
    assert matched_boxes(a, b, 0.05) == 0
    assert matched_boxes(a, np.zeros((0, 7)), 0.5) == 0


def _one_box(x: float, score: float) -> dict:
    return {"boxes": np.array([[x, 0.0, 0.0, 4.0, 2.0, 1.5, 0.0]]), "scores": np.array([score])}


NO_BOX = {"boxes": np.zeros((0, 7)), "scores": np.zeros(0)}


def test_lower_precision_check_bounds_scores_and_confident_boxes_only():
    from edgeradar.export.parity import _LowerPrecision
    from edgeradar.export.precision import LowerPrecisionBounds

    check = _LowerPrecision("int8", LowerPrecisionBounds(score_atol=0.1, confident_recall=0.9), 0.3)
    logits = np.zeros((2, 4, 4))
    check.add(logits + 0.1, logits, _one_box(10.2, 0.5), _one_box(10.0, 0.55))  # confident (>= 0.4), found
    check.add(logits, logits, NO_BOX, _one_box(20.0, 0.35))                     # near the threshold, lost
    r = check.result()
    assert r["score_max_abs"] == pytest.approx(1 / (1 + np.exp(-0.1)) - 0.5)
    assert (r["confident_boxes"], r["confident_recall"], r["box_agreement"], r["ok"]) == (1, 1.0, 0.5, True)
    check.add(logits, logits, NO_BOX, _one_box(30.0, 0.9))                      # a confident box lost
    assert check.result()["confident_recall"] == 0.5 and not check.result()["ok"]
    check = _LowerPrecision("int8", LowerPrecisionBounds(score_atol=0.01, confident_recall=0.9), 0.3)
    check.add(logits + 0.1, logits, NO_BOX, NO_BOX)
    r = check.result()
    assert r["confident_recall"] is None and r["box_agreement"] is None and not r["ok"]  # the score bound alone fails


@pytest.fixture
def runtime_free_manifest():
    """A minimal valid manifest (no graphs needed: validate_manifest reads only the entries)."""
    from edgeradar_runtime.bundle_format import FORMAT_NAME, FORMAT_VERSION, box_coding_entry

    return {"format": FORMAT_NAME, "format_version": FORMAT_VERSION,
            "files": {"preprocess.onnx": {"sha256": "0"}, "model.onnx": {"sha256": "0"}},
            "preprocess": {"graph": "preprocess.onnx", "kind": "points", "frames": 5, "max_points": 1024},
            "model": {"graph": "model.onnx", "features": ["x", "y"]}, "anchors": {},
            "box_coding": box_coding_entry(), "class": "Sedan",
            "postprocess": {"score_threshold": 0.3, "nms_iou": 0.1, "pre_nms_max": 100, "post_nms_max": 50}}


# ---------------------------------------------------------------------------------------- slow: real exports

@pytest.fixture(scope="module")
def int8_bundle(runtime_point_bundle, tmp_path_factory):
    """The runtime tests' point checkpoint (a threshold that keeps boxes) exported at int8, calibrated on 4 frames."""
    from edgeradar.export.bundle import export_bundle

    out = tmp_path_factory.mktemp("int8") / "bundle"
    export_bundle(runtime_point_bundle.parent / "checkpoint.pt", out, precision="int8", calibration_frame_count=4,
                  cache_dir=tmp_path_factory.mktemp("calib_cache"))
    return out


@pytest.mark.slow
def test_int8_manifest_records_precision_and_calibration(int8_bundle, runtime_point_bundle):
    from edgeradar.train.checkpoint import load_checkpoint

    m = json.loads((int8_bundle / "manifest.json").read_text())
    p = m["precision"]
    assert p["name"] == "int8" and p["graphs"] == {"preprocess.onnx": "fp32", "model.onnx": "int8"}
    assert p["details"]["format"] == "QDQ" and p["details"]["calibration_method"] == "minmax"
    assert p["details"]["onnxruntime_calibration"] == {"method": "MinMax"}
    trained_on = load_checkpoint(runtime_point_bundle.parent / "checkpoint.pt")["training"]["dataset"]
    assert p["calibration"]["dataset"] == trained_on
    assert p["calibration"]["frames"] == p["calibration"]["frames_requested"] == 4
    lower = m["parity"]["lower_precision"]
    assert m["parity"]["ok"] and lower["ok"] and lower["precision"] == "int8"
    assert lower["boxes_torch"] > 0 and lower["score_max_abs"] <= lower["bounds"]["score_atol"]
    assert lower["confident_recall"] is None or lower["confident_recall"] >= lower["bounds"]["confident_recall"]
    assert all(d["allclose"] for d in m["parity"]["preprocess"].values())  # preprocessing stays exact
    meta = {e.key: e.value for e in onnx.load(str(int8_bundle / "model.onnx")).metadata_props}
    assert meta["precision"] == "int8"  # a bare model.onnx says what it is


def _activation_scales(model_path) -> dict:
    """QuantizeLinear scale of each quantized activation (by the tensor it quantizes)."""
    g = onnx.load(str(model_path)).graph
    inits = {i.name: onnx.numpy_helper.to_array(i) for i in g.initializer}
    return {n.input[0]: float(inits[n.input[1]]) for n in g.node
            if n.op_type == "QuantizeLinear" and n.input[0] not in inits and inits[n.input[1]].size == 1}


@pytest.mark.slow
def test_percentile_calibration_is_recorded_and_passes_the_int8_check(int8_bundle, runtime_point_bundle, tmp_path,
                                                                     capsys):
    from edgeradar.export.bundle import export_bundle

    out = tmp_path / "bundle"
    capsys.readouterr()
    m = export_bundle(runtime_point_bundle.parent / "checkpoint.pt", out, precision="int8", calibration_frame_count=4,
                      calibration_method="percentile", cache_dir=tmp_path / "cache")
    # onnxruntime's histogram calibrator prints its progress: to stderr, never to stdout, which --json owns
    printed = capsys.readouterr()
    assert printed.out == "" and "histogram" in printed.err
    details = m["precision"]["details"]
    assert details["calibration_method"] == "percentile"
    assert details["onnxruntime_calibration"] == {"method": "Percentile", "CalibPercentile": 99.999,
                                                  "CalibTensorRangeSymmetric": True}
    lower = m["parity"]["lower_precision"]
    assert m["parity"]["ok"] and lower["ok"] and lower["boxes_torch"] > 0
    # the same frames, the same tensors quantized, other ranges: percentile clips what min-max keeps
    pct, minmax = _activation_scales(out / "model.onnx"), _activation_scales(int8_bundle / "model.onnx")
    assert pct and pct.keys() == minmax.keys()
    assert all(pct[k] <= minmax[k] * (1 + 1e-6) for k in pct) and any(pct[k] < 0.99 * minmax[k] for k in pct)


@pytest.mark.slow
def test_int8_detector_holds_quantized_ops_and_onnxruntime_fuses_them(int8_bundle, tmp_path):
    graph = onnx.load(str(int8_bundle / "model.onnx")).graph
    ops = Counter(n.op_type for n in graph.node)
    assert ops["QuantizeLinear"] > 0 and ops["DequantizeLinear"] > 0
    keep_float = set(json.loads((int8_bundle / "manifest.json").read_text())["precision"]["details"]["float32_nodes"])
    producer = {o: n for n in graph.node for o in n.output}
    int8_weights = {i.name for i in graph.initializer if i.data_type == onnx.TensorProto.INT8}
    convs = [n for n in graph.node if n.op_type in ("Conv", "ConvTranspose")]
    assert keep_float and keep_float < {n.name for n in convs}  # the head's output convolutions
    for conv in convs:
        weight = producer.get(conv.input[1])
        quantized = weight is not None and weight.op_type == "DequantizeLinear" and weight.input[0] in int8_weights
        assert quantized == (conv.name not in keep_float), conv.name  # int8 weights, except the output layers
    opts = ort.SessionOptions()
    opts.optimized_model_filepath = str(tmp_path / "optimized.onnx")
    ort.InferenceSession(str(int8_bundle / "model.onnx"), opts, providers=["CPUExecutionProvider"])
    fused = Counter(n.op_type for n in onnx.load(str(tmp_path / "optimized.onnx")).graph.node)
    assert fused["QLinearConv"] > 0, fused  # onnxruntime runs integer convolutions, not float ones
    assert not set(QUANTIZED_OPS) & set(Counter(n.op_type for n in onnx.load(
        str(int8_bundle / "preprocess.onnx")).graph.node))  # the preprocessing graph is not quantized


@pytest.mark.slow
def test_int8_bundle_runs_in_python_and_c_runtimes_with_boxes(int8_bundle):
    from edgeradar_runtime import read_manifest, read_reference
    from edgeradar_runtime.reference import run_frame

    manifest = read_manifest(int8_bundle)
    frames, expected = read_reference(int8_bundle, manifest)
    pipe = Pipeline(int8_bundle)
    dets = [run_frame(pipe, "points", f) for f in frames]
    assert sum(len(d.scores) for d in dets) > 0
    assert all(np.isfinite(d.boxes).all() for d in dets)
    assert "int8" in manifest["reference"]["source"]
    result = check_bundle(int8_bundle)
    assert result["paths"]["python"]["ok"] and result["paths"]["python"]["boxes"] > 0
    if clib.available():
        assert result["paths"]["c"]["ok"] and result["paths"]["c"]["boxes"] > 0
    else:
        pytest.skip(f"C path not checked: {clib.unavailable_reason()}")


@pytest.mark.slow
def test_bench_says_which_precision_it_timed(int8_bundle, runtime_point_bundle):
    from edgeradar_runtime import bench_bundle

    timed = {b: bench_bundle(b, frames=1, warmup=0, use_c=False)["precision"] for b in (int8_bundle, runtime_point_bundle)}
    assert timed == {int8_bundle: "int8", runtime_point_bundle: "fp32"}


@pytest.mark.slow
def test_fp16_bundle_computes_in_float16_after_the_pillarization(runtime_point_bundle, tmp_path):
    from edgeradar.export.bundle import export_bundle

    m = export_bundle(runtime_point_bundle.parent / "checkpoint.pt", tmp_path / "b", precision="fp16")
    assert m["precision"]["name"] == "fp16" and m["precision"]["calibration"] is None
    assert m["parity"]["ok"] and m["parity"]["lower_precision"]["boxes_torch"] > 0
    graph = onnx.load(str(tmp_path / "b" / "model.onnx")).graph
    halves = [i for i in graph.initializer if i.data_type == onnx.TensorProto.FLOAT16]
    assert halves and all(i.type.tensor_type.elem_type != onnx.TensorProto.FLOAT16
                          for i in list(graph.input) + list(graph.output))  # inputs and outputs stay float32
    pipe = Pipeline(tmp_path / "b")
    from edgeradar_runtime import read_manifest, read_reference
    from edgeradar_runtime.reference import run_frame

    frames, _ = read_reference(tmp_path / "b", read_manifest(tmp_path / "b"))
    assert sum(len(run_frame(pipe, "points", f).scores) for f in frames) > 0


@pytest.mark.slow
def test_lower_precision_beyond_its_bounds_fails_the_export(runtime_point_bundle, tmp_path, monkeypatch):
    import dataclasses

    from edgeradar.export import precision
    from edgeradar.export.bundle import export_bundle

    strict = dataclasses.replace(precision.PRECISION_METHODS.get("fp16"),
                                 bounds=precision.LowerPrecisionBounds(score_atol=0.0, confident_recall=1.0))
    monkeypatch.setitem(precision.PRECISION_METHODS._items, "fp16", strict)
    with pytest.raises(ParityError, match=r"fp16 detector: score error .* \(bound 0.0\)"):
        export_bundle(runtime_point_bundle.parent / "checkpoint.pt", tmp_path / "b", precision="fp16")
    assert (tmp_path / "b.failed" / "model.onnx").is_file() and not (tmp_path / "b").exists()


@pytest.mark.slow
def test_calibration_frames_are_the_training_frames_preprocessed(runtime_point_bundle, tmp_path):
    from edgeradar.train.checkpoint import load_checkpoint
    from edgeradar.train.data import load_samples

    ckpt = load_checkpoint(runtime_point_bundle.parent / "checkpoint.pt")
    frames, record = calibration_frames(ckpt, None, 3, tmp_path)
    samples = load_samples(ckpt["training"]["dataset"], ckpt["preprocess"], tmp_path)
    assert record["frames"] == len(frames) == 3 and record["dataset_frames"] == len(samples)
    np.testing.assert_array_equal(frames[0], samples[0].points)
    np.testing.assert_array_equal(frames[-1], samples[-1].points)
    many, record = calibration_frames(ckpt, None, 10_000, tmp_path)
    assert len(many) == len(samples) and record["frames_requested"] == 10_000  # all there are, and said so


@pytest.mark.slow
def test_cli_missing_calibration_folder_is_one_error_line(runtime_point_bundle, tmp_path):
    ran = run_cli("export", runtime_point_bundle.parent / "checkpoint.pt", "--out", tmp_path / "b",
                  "--precision", "int8", "--calibration", tmp_path / "no_such_dataset")
    assert_one_error_line(ran, "--calibration folder", "no_such_dataset not found")
    assert not (tmp_path / "b").exists()
    ran = run_cli("export", runtime_point_bundle.parent / "checkpoint.pt", "--out", tmp_path / "b",
                  "--precision", "int8", "--calibration-frames", "0")
    assert_one_error_line(ran, "--calibration-frames 0; expected an integer >= 1")


def test_float16_round_trips_between_float32_nodes_are_removed():
    from onnx import TensorProto, helper

    from edgeradar.export.precision import _drop_float16_round_trips

    nodes = [helper.make_node("Cast", ["x"], ["x16"], to=TensorProto.FLOAT16, name="down"),
             helper.make_node("Cast", ["x16"], ["x32"], to=TensorProto.FLOAT, name="up"),
             helper.make_node("Floor", ["x32"], ["y"], name="cell_index")]
    graph = helper.make_graph(nodes, "g", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [3])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [3])])
    assert _drop_float16_round_trips(graph) == 1
    assert [n.name for n in graph.node] == ["up", "cell_index"] and graph.node[0].input[0] == "x"
    onnx.checker.check_model(helper.make_model(graph), full_check=True)


@pytest.mark.slow
def test_cli_json_reports_precision_and_lower_precision_parity(runtime_point_bundle, tmp_path):
    ran = run_cli("export", runtime_point_bundle.parent / "checkpoint.pt", "--out", tmp_path / "b",
                  "--precision", "fp16", "--reference-frames", "0", "--json")
    assert ran.returncode == 0, ran.stderr
    out = json.loads(ran.stdout)
    assert out["precision"]["name"] == "fp16" and out["precision"]["graphs"]["model.onnx"] == "fp16"
    lower = out["parity"]["lower_precision"]
    assert lower["ok"] and lower["precision"] == "fp16" and lower["boxes_torch"] > 0
    assert lower["score_max_abs"] <= lower["bounds"]["score_atol"]
