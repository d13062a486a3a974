"""A bundle whose manifest contradicts its graphs, and the commands' own bad input: one line naming what and where.

When a Pipeline opens a bundle it checks the anchors (as strictly as the C reader), the graphs'
declared inputs and outputs against what the runtime feeds and reads (as the C reader does), each
onnxruntime session against those declarations and the detector's outputs against the anchors;
post-processing values out of range are refused. Then the commands: ``--profile-dir`` and ``--out``
never inside an input, ``--out`` never a folder, a closed stdout ends quietly (141), an input the
pipeline refuses is named, a missing input is said to be missing.
"""

import copy
import hashlib
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from edgeradar_runtime import BundleError, EdgeRadarRuntimeError, Pipeline, RuntimeInputError, clib
from edgeradar_runtime.bundle_format import (
    GraphIO, check_declared_io, check_graph_io, check_head, check_postprocess, read_anchors,
)
from edgeradar_runtime.cli import EXIT_BROKEN_PIPE, main
from edgeradar_runtime.inputs import check_not_an_input
from .bundle_edits import edit_manifest as _edit_manifest

ANCHORS = {"bev_shape": [40, 92], "x_range": [0.0, 73.6], "y_range": [-16.0, 16.0], "size": [4.2, 2.1, 2.0],
           "z_center": -0.15, "rotations": [0.0, 1.5707963267948966]}


def _io(name, dtype, shape):
    return {"name": name, "dtype": dtype, "shape": shape}


def _point_manifest(frames=5, max_points=1024, features=7) -> dict:
    """The entries the layout checks read, as `edgeradar export` writes them for a point bundle."""
    rows = frames * max_points
    return {
        "preprocess": {"kind": "points", "frames": frames, "max_points": max_points,
                       "inputs": [_io("points", "float32", [frames, max_points, 5]), _io("counts", "int64", [frames]),
                                  _io("poses", "float64", [frames, 4, 4]), _io("timestamps", "float64", [frames])],
                       "outputs": [_io("features", "float32", [rows, features]), _io("valid", "bool", [rows])]},
        "model": {"features": ["c"] * features,
                  "inputs": [_io("points", "float32", ["num_points", features]), _io("mask", "bool", ["num_points"])],
                  "outputs": [_io("cls_logits", "float32", [2, 40, 92]), _io("box_deltas", "float32", [18, 40, 92]),
                              _io("dir_logits", "float32", [4, 40, 92]), _io("dropped", "int64", [2])]},
    }


def _tensor_manifest() -> dict:
    m = _point_manifest(features=5)
    m["preprocess"] = {"kind": "tensor", "shape": [16, 64, 32, 12],
                       "inputs": [_io("tensor", "float32", [16, 64, 32, 12])],
                       "outputs": [_io("points", "float32", [242, 5]), _io("invalid", "int64", [])]}
    return m


# ----------------------------------------------------------------------------- anchors (fast)

def test_the_exported_anchors_are_read_and_whole_float_cell_counts_pass_as_in_c():
    spec = read_anchors(ANCHORS, "m.json")
    assert spec.bev_shape == (40, 92) and spec.size == (4.2, 2.1, 2.0) and spec.per_cell == 2
    assert read_anchors({**ANCHORS, "bev_shape": [40.0, 92.0]}, "m.json").bev_shape == (40, 92)


@pytest.mark.parametrize("key, value, expected", [
    ("size", [4.2], "anchors.size is [4.2]; expected 3 finite numbers > 0 (l, w, h in m)"),   # silently wrong boxes
    ("size", [4.2, 2.1, 2.0, 1.0], "anchors.size is [4.2, 2.1, 2.0, 1.0]; expected 3 finite numbers > 0"),
    ("size", [-4.2, 2.1, 2.0], "anchors.size is [-4.2, 2.1, 2.0]; expected 3 finite numbers > 0"),
    ("size", [4.2, "2.1", 2.0], "anchors.size is [4.2, '2.1', 2.0]; expected 3 finite numbers"),
    ("rotations", "abc", "anchors.rotations is 'abc'; expected 1 to 8 finite numbers"),
    ("rotations", [], "anchors.rotations is []; expected 1 to 8 finite numbers"),
    ("rotations", [0.0] * 9, "anchors.rotations is [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]; expected 1 to 8"),
    ("rotations", [0.0, float("nan")], "anchors.rotations is [0.0, nan]; expected 1 to 8 finite numbers"),
    ("bev_shape", [40.5, 92], "anchors.bev_shape is [40.5, 92]; expected 2 whole numbers >= 1"),
    ("bev_shape", [0, 92], "anchors.bev_shape is [0, 92]; expected 2 whole numbers >= 1"),
    ("bev_shape", [True, 92], "anchors.bev_shape is [True, 92]; expected 2 whole numbers"),
    ("bev_shape", [20000, 20000], "at most 100,000,000 cells"),
    ("bev_shape", [40, 92, 1], "anchors.bev_shape is [40, 92, 1]; expected 2 whole numbers"),
    ("x_range", [73.6, 0.0], "anchors.x_range is [73.6, 0.0]; expected 2 finite numbers, low < high (m)"),
    ("y_range", [16.0], "anchors.y_range is [16.0]; expected 2 finite numbers, low < high"),
    ("z_center", "a", "anchors.z_center is 'a'; expected a finite number (m)"),
    ("z_center", [1.0], "anchors.z_center is [1.0]; expected a finite number"),
])
def test_malformed_anchors_name_the_key_and_what_it_must_be(key, value, expected):
    with pytest.raises(BundleError) as err:
        read_anchors({**ANCHORS, key: value}, "B/manifest.json")
    assert str(err.value).startswith("B/manifest.json: manifest entry 'anchors' is malformed: ")
    assert expected in str(err.value)


def test_a_missing_anchor_key_is_named():
    entry = dict(ANCHORS)
    del entry["z_center"]
    with pytest.raises(BundleError, match=r"m.json: manifest entry 'anchors' is malformed: anchors.z_center is "
                                          r"missing; expected a finite number"):
        read_anchors(entry, "m.json")


# ----------------------------------------------------------------------------- post-processing (fast)

POST = {"score_threshold": 0.1, "nms_iou": 0.1, "pre_nms_max": 256, "post_nms_max": 64}


@pytest.mark.parametrize("key, value", [("score_threshold", 2.0), ("score_threshold", -1.0), ("nms_iou", 7.0),
                                        ("nms_iou", -5), ("nms_iou", -0.1)])
def test_thresholds_outside_0_to_1_are_refused(key, value):
    with pytest.raises(BundleError, match=rf"m.json: postprocess '{key}' is {value}; expected a number from 0 to 1"):
        check_postprocess({**POST, key: value}, "m.json")


@pytest.mark.parametrize("key, value", [("score_threshold", 0.0), ("score_threshold", 1.0), ("nms_iou", 0),
                                        ("nms_iou", 1.0)])
def test_the_ends_of_0_to_1_are_thresholds_too(key, value):
    check_postprocess({**POST, key: value}, "m.json")   # test_eval_scale exports at score_threshold 0.0


@pytest.mark.parametrize("key", ["pre_nms_max", "post_nms_max"])
def test_box_counts_below_one_stay_refused(key):
    with pytest.raises(BundleError, match=rf"postprocess '{key}' is 0; expected at least 1"):
        check_postprocess({**POST, key: 0}, "m.json")


# ----------------------------------------------------------------------------- declared inputs / outputs (fast)

def test_the_exported_layouts_pass():
    for manifest in (_point_manifest(), _tensor_manifest()):
        declared = check_declared_io(manifest, "m.json")
        assert set(declared) == {"preprocess", "model"}
        assert [io.name for io in declared["model"][1]] == ["cls_logits", "box_deltas", "dir_logits", "dropped"]


def _edited(manifest, edit):
    manifest = copy.deepcopy(manifest)
    edit(manifest)
    return manifest


DECLARED_FAULTS = [
    ("max_points 2048", _point_manifest(), lambda m: m["preprocess"].update(max_points=2048),
     "m.json: preprocess.inputs declares points float32 (5, 1024, 5); this runtime (from preprocess.frames, "
     "preprocess.max_points and model.features) expects points float32 (5, 2048, 5)"),
    ("frames 3", _point_manifest(), lambda m: m["preprocess"].update(frames=3),
     "preprocess.inputs declares points float32 (5, 1024, 5); this runtime (from preprocess.frames, "
     "preprocess.max_points and model.features) expects points float32 (3, 1024, 5)"),
    ("4 point columns", _point_manifest(), lambda m: m["preprocess"]["inputs"][0].update(shape=[5, 1024, 4]),
     "expects points float32 (5, 1024, 5)"),
    ("a dynamic history", _point_manifest(), lambda m: m["preprocess"]["inputs"][1].update(shape=["f"]),
     "preprocess.inputs declares counts int64 (f,); this runtime"),
    ("poses in float32", _point_manifest(), lambda m: m["preprocess"]["inputs"][2].update(dtype="float32"),
     "declares poses float32 (5, 4, 4); this runtime (from preprocess.frames, preprocess.max_points and "
     "model.features) expects poses float64 (5, 4, 4)"),
    ("an input renamed", _point_manifest(), lambda m: m["preprocess"]["inputs"][3].update(name="times"),
     "preprocess.inputs declares points float32 (5, 1024, 5), counts int64 (5,), poses float64 (5, 4, 4), times "
     "float64 (5,); this runtime"),
    ("features shorter", _point_manifest(), lambda m: m["model"].update(features=["x", "y"]),
     "preprocess.outputs declares features float32 (5120, 7); this runtime (from preprocess.frames, "
     "preprocess.max_points and model.features) expects float32 (5120, 2)"),
    ("no mask", _point_manifest(), lambda m: m["model"]["inputs"].pop(),
     "m.json: model.inputs declares points float32 (num_points, 7); this runtime (from model.features) expects "
     "points float32 (any, 7), mask bool (any,)"),
    ("three outputs", _point_manifest(), lambda m: m["model"]["outputs"].pop(), "m.json: model.outputs declares "),
    ("dropped as float", _point_manifest(), lambda m: m["model"]["outputs"][3].update(dtype="float32"),
     "model.outputs declares dropped float32 (2,); this runtime (from model.features) expects int64 of any shape"),
    ("no inputs", _point_manifest(), lambda m: m["model"].pop("inputs"), "m.json: model: no 'inputs' entry"),
    ("an entry without dtype", _point_manifest(), lambda m: m["model"]["inputs"][0].pop("dtype"),
     "m.json: model.inputs entry {'name': 'points', 'shape': ['num_points', 7]}; expected {name, dtype, shape}"),
    ("a negative size", _point_manifest(), lambda m: m["model"]["outputs"][0].update(shape=[-2, 40, 92]),
     "model.outputs entry"),
    ("another tensor shape", _tensor_manifest(), lambda m: m["preprocess"].update(shape=[16, 64, 32, 13]),
     "preprocess.inputs declares tensor float32 (16, 64, 32, 12); this runtime (from preprocess.shape and "
     "model.features) expects tensor float32 (16, 64, 32, 13)"),
    ("a tensor input renamed", _tensor_manifest(), lambda m: m["preprocess"]["inputs"][0].update(name="drae"),
     "preprocess.inputs declares drae float32 (16, 64, 32, 12); this runtime"),
    ("a flag of one value", _tensor_manifest(), lambda m: m["preprocess"]["outputs"][1].update(shape=[1]),
     "preprocess.outputs declares invalid int64 (1,); this runtime (from preprocess.shape and model.features) "
     "expects any type ()"),
]


@pytest.mark.parametrize("name, manifest, edit, message", DECLARED_FAULTS, ids=[f[0] for f in DECLARED_FAULTS])
def test_declared_inputs_and_outputs_other_than_the_runtime_feeds_and_reads(name, manifest, edit, message):
    with pytest.raises(BundleError) as err:
        check_declared_io(_edited(manifest, edit), "m.json")
    assert message in str(err.value)


def test_a_graph_is_held_to_the_manifests_declarations():
    declared = check_declared_io(_point_manifest(), "m.json")
    model = declared["model"]
    check_graph_io("B/model.onnx", "model", model, model)                          # itself
    dynamic = (model[0], (GraphIO("cls_logits", "float32", ("a", 40, None)),) + model[1][1:])
    check_graph_io("B/model.onnx", "model", dynamic, model)                         # a dynamic axis matches a size
    with pytest.raises(BundleError, match=r"B/model.onnx: the graph's inputs are counts, points, poses, timestamps; "
                                          r"the manifest's model.inputs declares mask, points \(not the model graph\?\)"):
        check_graph_io("B/model.onnx", "model", declared["preprocess"], model)      # preprocess.onnx copied over it
    pre = declared["preprocess"]
    graph = ((GraphIO("points", "float32", (5, 2048, 5)),) + pre[0][1:], pre[1])
    with pytest.raises(BundleError, match=r"B/preprocess.onnx: the graph's input is points float32 \(5, 2048, 5\); "
                                          r"the manifest's preprocess.inputs declares points float32 \(5, 1024, 5\)"):
        check_graph_io("B/preprocess.onnx", "preprocess", graph, pre)
    flat = (model[0], (GraphIO("cls_logits", "float32", (7360,)),) + model[1][1:])
    with pytest.raises(BundleError, match=r"the graph's output is cls_logits float32 \(7360,\); the manifest's "
                                          r"model.outputs declares cls_logits float32 \(2, 40, 92\)"):
        check_graph_io("B/model.onnx", "model", flat, model)


@pytest.mark.parametrize("key, value, decoded", [("bev_shape", [20, 46], "(2, 20, 46)"),
                                                 ("rotations", [0.0], "(1, 40, 92)")])
def test_the_detector_outputs_must_be_the_anchors(key, value, decoded):
    outputs = check_declared_io(_point_manifest(), "m.json")["model"][1]
    check_head(read_anchors(ANCHORS, "m.json"), outputs, "B/model.onnx", "m.json")
    anchors = read_anchors({**ANCHORS, key: value}, "m.json")
    with pytest.raises(BundleError) as err:
        check_head(anchors, outputs, "B/model.onnx", "m.json")
    per_cell = len(anchors.rotations)
    assert str(err.value) == (f"m.json: anchors.bev_shape {list(anchors.bev_shape)} and anchors.rotations "
                              f"({per_cell} per cell) decode cls_logits {decoded}; B/model.onnx outputs (2, 40, 92)")


# ----------------------------------------------------------------------------- the commands (fast: no bundle runs)

def test_an_output_is_never_an_input_or_inside_one(tmp_path):
    bundle = tmp_path / "B"
    (bundle / "reference").mkdir(parents=True)
    for out in (bundle, bundle / "reference", bundle / "new" / "sub", tmp_path / "x" / ".." / "B"):
        with pytest.raises(RuntimeInputError, match=rf"--profile-dir .*: is an input \({bundle}\) or inside one; "
                                                    rf"choose another folder"):
            check_not_an_input("--profile-dir", out, [bundle], "folder")
    check_not_an_input("--profile-dir", tmp_path / "profiles", [bundle], "folder")
    check_not_an_input("--profile-dir", tmp_path, [bundle], "folder")   # holding the bundle writes nothing into it


@pytest.mark.parametrize("where", ["", "reference", "reference/deeper"])
def test_bench_never_profiles_into_its_bundle_even_with_force(tmp_path, capsys, monkeypatch, where):
    import edgeradar_runtime.cli as cli

    bundle = tmp_path / "B"
    (bundle / "reference").mkdir(parents=True)
    (bundle / "manifest.json").write_text("{}")
    monkeypatch.setattr(cli, "bench_bundle", lambda *a, **k: pytest.fail("refused before the timed run"))
    before = sorted(p.relative_to(bundle) for p in bundle.rglob("*"))
    target = bundle / where if where else bundle
    assert main(["bench", str(bundle), "--profile-dir", str(target), "--force"]) == 2
    err = capsys.readouterr().err
    assert err == f"error: --profile-dir {target}: is an input ({bundle}) or inside one; choose another folder\n"
    assert sorted(p.relative_to(bundle) for p in bundle.rglob("*")) == before


def test_run_refuses_a_folder_as_out_even_with_force_before_it_runs(tmp_path, capsys, monkeypatch):
    import edgeradar_runtime.cli as cli

    folder = tmp_path / "adir"
    folder.mkdir()
    (folder / "keep.json").write_text("{}")
    monkeypatch.setattr(cli, "run_inputs", lambda *a, **k: pytest.fail("refused before the run"))
    for force in ([], ["--force"]):
        assert main(["run", str(tmp_path / "B"), str(tmp_path / "in.npy"), "--out", str(folder), *force]) == 2
        err = capsys.readouterr().err
        assert err == f"error: --out {folder}: is a folder; name a file (the JSON object is one file)\n"
    assert [p.name for p in folder.iterdir()] == ["keep.json"]


class _ClosedPipe:
    """A stdout whose reader has gone (``| head -1``): every write fails as a closed pipe does."""

    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self):
        pass


def _result(frames=3):
    return {"bundle": "B", "kind": "points", "class": "Car", "providers": ["CPUExecutionProvider"],
            "frames": [{"input": f"f{i}", "boxes": [[1.0] * 7], "velocities": [[0.0, 0.0]], "scores": [0.5],
                        "dropped_points": 0, "dropped_pillars": 0} for i in range(frames)]}


@pytest.mark.parametrize("as_json", [[], ["--json"]])
def test_a_closed_stdout_ends_the_command_quietly_with_141(monkeypatch, capsys, as_json):
    import edgeradar_runtime.cli as cli

    monkeypatch.setattr(cli, "run_inputs", lambda *a, **k: _result())
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(["run", "B", "in", *as_json]) == EXIT_BROKEN_PIPE == 141
    assert capsys.readouterr().err == ""


class _FakePipeline:
    """A tensor pipeline that refuses the second input, as Pipeline refuses a tensor of another shape."""

    kind, class_name, providers = "tensor", "Car", ["CPUExecutionProvider"]
    calls = 0

    def __init__(self, *args, **kwargs):
        pass

    def detect_tensor(self, tensor):
        type(self).calls += 1
        if tensor.shape != (2, 2):
            raise RuntimeInputError(f"detect_tensor: tensor has shape {tensor.shape}; this bundle reads (2, 2)")
        from edgeradar_runtime import Detections

        return Detections(np.zeros((0, 7)), np.zeros((0, 2)), np.zeros(0), "Car")


def test_run_names_the_input_the_pipeline_refused_and_a_missing_one_first(tmp_path, monkeypatch, capsys):
    import edgeradar_runtime.pipeline as pipeline

    monkeypatch.setattr(pipeline, "Pipeline", _FakePipeline)
    good, bad = tmp_path / "good.npy", tmp_path / "bad.npy"
    np.save(good, np.zeros((2, 2), np.float32))
    np.save(bad, np.zeros((3, 2), np.float32))
    assert main(["run", "B", str(good), str(bad)]) == 2
    assert capsys.readouterr().err == (f"error: {bad}: detect_tensor: tensor has shape (3, 2); this bundle reads "
                                       f"(2, 2)\n")
    _FakePipeline.calls = 0
    assert main(["run", "B", str(good), str(tmp_path / "nosuch.npy")]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path / 'nosuch.npy'}: does not exist\n"
    assert _FakePipeline.calls == 0   # every input is checked before the first runs


# ----------------------------------------------------------------------------- real bundles (slow)

def _copy(bundle, tmp_path, name="bundle"):
    out = tmp_path / name
    shutil.copytree(bundle, out)
    return out


def _rehash(bundle, name):
    digest = hashlib.sha256((bundle / name).read_bytes()).hexdigest()
    return _edit_manifest(bundle, lambda m: m["files"][name].update(sha256=digest,
                                                                     bytes=(bundle / name).stat().st_size))


def _anchors(key, value):
    return lambda m: m["anchors"].__setitem__(key, value)


def _pre(key, value):
    return lambda m: m["preprocess"].__setitem__(key, value)


def _consistent_max_points(m):   # the manifest's own lists follow: the graph tells it apart
    m["preprocess"]["max_points"] = 2048
    m["preprocess"]["inputs"][0]["shape"][1] = 2048
    for out in m["preprocess"]["outputs"]:
        out["shape"][0] = 5 * 2048


# (name, manifest edit, files edit, message fragment, what C does: "open" / "run" (refuses there), None (accepts))
BUNDLE_FAULTS = [
    ("rotations as text", _anchors("rotations", "abc"), None, "anchors.rotations is 'abc'; expected 1 to 8", "open"),
    ("one rotation", _anchors("rotations", [0.0]), None,
     "anchors.rotations (1 per cell) decode cls_logits (1, 40, 92);", "run"),
    ("four sizes", _anchors("size", [4.2, 2.1, 2.0, 1.0]), None, "anchors.size is [4.2, 2.1, 2.0, 1.0]", "open"),
    ("one size", _anchors("size", [4.2]), None, "anchors.size is [4.2]; expected 3 finite numbers > 0", "open"),
    ("a negative size", _anchors("size", [-4.2, 2.1, 2.0]), None, "anchors.size is [-4.2, 2.1, 2.0]", "open"),
    ("another grid", _anchors("bev_shape", [20, 46]), None,
     "anchors.bev_shape [20, 46] and anchors.rotations (2 per cell) decode cls_logits (2, 20, 46);", "run"),
    ("x range reversed", _anchors("x_range", [73.6, 0.0]), None, "anchors.x_range is [73.6, 0.0]", None),
    ("max_points 2048", _pre("max_points", 2048), None,
     "preprocess.inputs declares points float32 (5, 1024, 5); this runtime", "open"),
    ("frames 3", _pre("frames", 3), None, "expects points float32 (3, 1024, 5)", "open"),
    ("threshold 2", lambda m: m["postprocess"].update(score_threshold=2.0), None,
     "postprocess 'score_threshold' is 2.0; expected a number from 0 to 1", None),
    ("iou 7", lambda m: m["postprocess"].update(nms_iou=7.0), None, "postprocess 'nms_iou' is 7.0", None),
]


@pytest.mark.slow
@pytest.mark.parametrize("name, edit, files, message, c", BUNDLE_FAULTS, ids=[f[0] for f in BUNDLE_FAULTS])
def test_a_manifest_that_contradicts_its_graphs_is_refused_when_the_pipeline_opens(runtime_point_bundle, tmp_path,
                                                                                   capsys, name, edit, files, message,
                                                                                   c):
    bundle = _edit_manifest(_copy(runtime_point_bundle, tmp_path), edit)
    with pytest.raises(BundleError) as err:
        Pipeline(bundle)
    assert message in str(err.value) and str(bundle) in str(err.value)
    for argv in (["run", str(bundle), str(tmp_path / "in")], ["check", str(bundle), "--no-c"],
                 ["bench", str(bundle), "--frames", "1", "--warmup", "0", "--no-c"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {bundle}") and err.count("\n") == 1 and message in err
    if c is not None and clib.available():   # C refuses it too (its reader at open, or its first frame)
        frame = np.load(bundle / "reference" / "frame_000.npy")
        with pytest.raises(EdgeRadarRuntimeError) as c_err:
            with clib.CPipeline(bundle) as c_pipe:
                c_pipe.push(frame, np.eye(4), 0.0)
        assert isinstance(c_err.value, BundleError if c == "open" else clib.CLibError), c_err.value


@pytest.mark.slow
def test_the_preprocess_graph_copied_over_the_model_is_refused_by_name(runtime_point_bundle, tmp_path, capsys):
    bundle = _copy(runtime_point_bundle, tmp_path)
    shutil.copy(bundle / "preprocess.onnx", bundle / "model.onnx")
    _rehash(bundle, "model.onnx")
    with pytest.raises(BundleError, match=rf"{bundle}/model.onnx: the graph's inputs are counts, points, poses, "
                                          rf"timestamps; the manifest's model.inputs declares mask, points "
                                          rf"\(not the model graph\?\)"):
        Pipeline(bundle)
    assert main(["run", str(bundle), str(tmp_path)]) == 2
    assert "Required inputs" not in capsys.readouterr().err


@pytest.mark.slow
def test_a_manifest_consistent_with_itself_but_not_with_its_graph(runtime_point_bundle, tmp_path):
    bundle = _edit_manifest(_copy(runtime_point_bundle, tmp_path), _consistent_max_points)
    with pytest.raises(BundleError, match=rf"{bundle}/preprocess.onnx: the graph's input is points float32 "
                                          rf"\(5, 1024, 5\); the manifest's preprocess.inputs declares points "
                                          rf"float32 \(5, 2048, 5\)"):
        Pipeline(bundle)


@pytest.mark.slow
def test_the_tensor_bundles_shape_must_be_its_graphs(runtime_tensor_bundle, tmp_path):
    shape = json.loads((runtime_tensor_bundle / "manifest.json").read_text())["preprocess"]["shape"]
    wider = [*shape[:-1], shape[-1] + 1]

    def edit(m):
        m["preprocess"]["shape"] = wider
        m["preprocess"]["inputs"][0]["shape"] = wider

    bundle = _edit_manifest(_copy(runtime_tensor_bundle, tmp_path), edit)
    with pytest.raises(BundleError, match=rf"{bundle}/preprocess.onnx: the graph's input is tensor float32 "
                                          rf"\({', '.join(map(str, shape))}\); the manifest's preprocess.inputs "
                                          rf"declares tensor float32"):
        Pipeline(bundle)


@pytest.mark.slow
def test_bench_profile_dir_inside_a_real_bundle_writes_nothing(runtime_point_bundle, tmp_path, capsys):
    bundle = _copy(runtime_point_bundle, tmp_path)
    before = sorted(p.relative_to(bundle) for p in bundle.rglob("*"))
    for target in (bundle, bundle / "reference"):
        assert main(["bench", str(bundle), "--frames", "1", "--warmup", "0", "--no-c", "--profile-dir", str(target),
                     "--force"]) == 2
        assert "is an input" in capsys.readouterr().err
    assert sorted(p.relative_to(bundle) for p in bundle.rglob("*")) == before


def _sequence(export_data, tmp_path, name):
    from edgeradar.data import point_sequences

    return shutil.copytree(point_sequences(export_data / "points")[0].path, tmp_path / name)


@pytest.mark.slow
def test_run_piped_into_head_exits_141_without_a_traceback(runtime_point_bundle, export_data, tmp_path):
    seq = _sequence(export_data, tmp_path, "seq")
    proc = subprocess.Popen([sys.executable, "-m", "edgeradar_runtime.cli", "run", str(runtime_point_bundle),
                             str(seq)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()   # the reader is gone before the first line is written
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 141, err
    assert err == ""


def _write_bin(path, points):
    np.asarray(points, dtype="<f4").tofile(path)


@pytest.mark.slow
def test_run_names_the_sequence_frame_the_pipeline_refused(runtime_point_bundle, export_data, tmp_path, capsys):
    good = _sequence(export_data, tmp_path, "good")
    frames = sorted((good / "radar").glob("*.bin"))
    assert len(frames) >= 3
    cases = {}
    nan = _sequence(export_data, tmp_path, "nan")
    points = np.fromfile(nan / "radar" / frames[2].name, "<f4").reshape(-1, 5).copy()
    points[0, 0] = np.nan
    _write_bin(nan / "radar" / frames[2].name, points)
    cases[nan / "radar" / frames[2].name] = "push: 1 point(s) with NaN/Inf (first at point 0)"
    many = _sequence(export_data, tmp_path, "many")
    _write_bin(many / "radar" / frames[1].name, np.ones((2000, 5)))
    cases[many / "radar" / frames[1].name] = "push: 2000 points; the graph holds at most 1024 per frame"
    order = _sequence(export_data, tmp_path, "order")
    stamps = (order / "timestamps.txt").read_text().splitlines()
    stamps[1], stamps[2] = stamps[2], stamps[1]
    (order / "timestamps.txt").write_text("\n".join(stamps) + "\n")
    cases[order / "radar" / frames[2].name] = "(timestamps out of order)"
    for frame, message in cases.items():
        seq = frame.parent.parent
        assert main(["run", str(runtime_point_bundle), str(good), str(seq)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {frame}: ") and message in err and err.count("\n") == 1


@pytest.mark.slow
def test_run_names_the_tensor_file_the_pipeline_refused(runtime_tensor_bundle, tmp_path, capsys):
    frame = np.load(runtime_tensor_bundle / "reference" / "frame_000.npy")
    good, wide, nan = tmp_path / "good.npy", tmp_path / "wide.npy", tmp_path / "nan.npy"
    np.save(good, frame)
    np.save(wide, np.ones((*frame.shape[:-1], frame.shape[-1] + 1), np.float32))
    bad = frame.copy()
    bad[0, 1, 1, 1] = np.nan
    np.save(nan, bad)
    assert main(["run", str(runtime_tensor_bundle), str(good), str(wide)]) == 2
    assert capsys.readouterr().err.startswith(f"error: {wide}: detect_tensor: tensor has shape ")
    assert main(["run", str(runtime_tensor_bundle), str(good), str(nan)]) == 2
    assert capsys.readouterr().err.startswith(f"error: {nan}: detect_tensor: tensor holds NaN/Inf")


@pytest.mark.slow
def test_run_says_a_missing_input_does_not_exist(runtime_point_bundle, runtime_tensor_bundle, tmp_path, capsys):
    for bundle, missing in ((runtime_tensor_bundle, tmp_path / "nosuch.npy"), (runtime_point_bundle,
                                                                               tmp_path / "nosuchdir")):
        assert main(["run", str(bundle), str(missing)]) == 2
        assert capsys.readouterr().err == f"error: {missing}: does not exist\n"
    assert main(["run", str(runtime_tensor_bundle), str(tmp_path)]) == 2   # there, but not a tensor file
    assert "a tensor bundle reads tensor files (.npy, .mat)" in capsys.readouterr().err


@pytest.mark.parametrize("argv, needle", [
    (["run", "b", "x", "--threads", "abc"], "edgeradar-runtime run: argument --threads: invalid int value: 'abc'"),
    (["frob"], "edgeradar-runtime: argument command: invalid choice: 'frob'"),
    ([], "the following arguments are required: command"),
])
def test_usage_errors_are_one_line_naming_the_command(argv, needle, capsys):
    from edgeradar_runtime.cli import main

    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.startswith("error: ") and needle in err and "(see --help)" in err
    assert err.strip().count("\n") == 0


@pytest.mark.slow
@pytest.mark.parametrize("edit, needle", [
    (lambda m: m["anchors"].update(x_range=m["anchors"]["x_range"][::-1]), "anchors.x_range"),
    (lambda m: m["postprocess"].update(score_threshold=7.0), "score_threshold"),
])
def test_the_c_binding_refuses_what_the_c_reader_alone_accepts(runtime_point_bundle, tmp_path,
                                                              edit, needle):
    from edgeradar_runtime import clib

    if not clib.available():
        pytest.skip(f"the C library is not built: {clib.unavailable_reason()}")
    bundle = _edit_manifest(_copy(runtime_point_bundle, tmp_path), edit)
    with pytest.raises(BundleError, match=needle):
        clib.CPipeline(bundle)
