"""edgeradar profile: every bad --eval / --data / --dim input is one error line naming it, exit 2."""

import json

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from ..faults.cli_helpers import run_cli

GOOD_EVAL = {"bev_ap": 40.0, "ap_3d": 35.0, "nds": 0.45, "by_weather": {"normal": {"bev_ap": 42.0}},
             "adverse": {"bev_ap": 31.0}}


@pytest.fixture
def graph(tmp_path):
    node = helper.make_node("MatMul", ["x", "w"], ["y"])
    g = helper.make_graph([node], "g", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [2, 4])],
                          [helper.make_tensor_value_info("y", TensorProto.FLOAT, None)],
                          [numpy_helper.from_array(np.ones((4, 3), np.float32), "w")])
    path = tmp_path / "m.onnx"
    onnx.save(helper.make_model(g, opset_imports=[helper.make_opsetid("", 18)]), str(path))
    (tmp_path / "good.json").write_text(json.dumps(GOOD_EVAL))
    (tmp_path / "nokey.json").write_text(json.dumps({k: v for k, v in GOOD_EVAL.items() if k != "by_weather"}))
    (tmp_path / "broken.json").write_text('{"bev_ap": 40.0,')
    (tmp_path / "text.json").write_text(json.dumps({**GOOD_EVAL, "nds": "0.45"}))
    (tmp_path / "list.json").write_text(json.dumps({**GOOD_EVAL, "by_weather": []}))
    return path


@pytest.mark.parametrize("args, message", [
    (["--eval", "{d}/good.json", "--data", "{d}"], "give --data DIR or --eval FILE.json, not both"),
    (["--eval", "{d}/good.json", "--eval", "{d}/good.json"], "2 --eval file(s) for 1 candidate(s)"),
    (["--eval", "{d}/nokey.json"], "nokey.json: missing key by_weather (expected edgeradar eval --json output)"),
    (["--eval", "{d}/broken.json"], "broken.json: not valid JSON"),
    (["--eval", "{d}/absent.json"], "absent.json: eval file not found"),
    (["--eval", "{d}/text.json"], "text.json: nds must be a number or null, got '0.45'"),
    (["--eval", "{d}/list.json"], "list.json: by_weather must be an object, got []"),
    (["--dim", "num_points"], "--dim expects NAME=N (a whole number), got 'num_points'"),
])
def test_bad_profile_inputs_are_one_line_exit_2(graph, args, message):
    d = str(graph.parent)
    proc = run_cli("profile", graph, "--json", *(a.format(d=d) for a in args))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("error: ") and message in proc.stderr and proc.stderr.count("\n") == 1
    assert proc.stdout == ""


def _no_constants(name):
    raise ValueError(f"non-strict JSON constant {name}")


def test_json_of_a_bare_onnx_with_an_eval_file_is_strict_with_units(graph):
    proc = run_cli("profile", graph, "--json", "--eval", graph.parent / "good.json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout, parse_constant=_no_constants)
    (c,) = out["candidates"]
    assert c["kind"] == "onnx" and c["params"] == 12 and c["macs"] == 2 * 3 * 4 and c["ens"] is not None
    assert c["counts"]["frame"]["detector"]["uncounted_ops"] == {}
    assert out["units"]["macs"].startswith("count of multiply-accumulates") and out["units"]["ens"]["macs"]


@pytest.mark.parametrize("paths, message", [
    ({"python": {"stages": [], "fps": 10.0}}, "paths.python.stages must be an object of stages"),
    ({"python": {"stages": {}, "fps": None}}, "paths.python.fps must be a number > 0, got None"),
    ({"python": {"stages": {"preprocess": {"median_ms": "5"}}, "fps": 10.0}},
     "paths.python.stages.preprocess.median_ms must be a number"),
])
def test_bad_measured_json_is_one_line_naming_the_key(tmp_path, paths, message):
    from edgeradar.errors import FormatError
    from edgeradar.profile.latency import read_measured

    (tmp_path / "bench.json").write_text(json.dumps({"bundle": "b", "paths": paths}))
    with pytest.raises(FormatError, match=message) as info:
        read_measured(tmp_path / "bench.json")
    assert "bench.json" in str(info.value) and "\n" not in str(info.value)


def test_the_measured_basis_names_the_machine_that_ran_the_bench(tmp_path):
    from edgeradar.profile.latency import read_measured

    stage = {"median_ms": 5.0}
    run = {"stages": {s: stage for s in ("preprocess", "detector", "postprocess", "total")}, "fps": 50.0}
    doc = {"bundle": "b", "frames": 10, "paths": {"python": run, "c": None}, "precision": "fp32",
           "machine": {"cpu_model": "Cortex-A78AE", "cpus": 8, "edgeradar_runtime": "0.1.0"}}
    (tmp_path / "bench.json").write_text(json.dumps(doc))
    basis = read_measured(tmp_path / "bench.json")["basis"]
    assert "on Cortex-A78AE (8 cores), edgeradar-runtime 0.1.0, detector precision fp32)" in basis
    del doc["machine"]
    (tmp_path / "bench.json").write_text(json.dumps(doc))
    assert "machine not recorded, detector precision fp32)" in read_measured(tmp_path / "bench.json")["basis"]


def _bench_doc(bundle, fps=50.0, model=None):
    stage = {"median_ms": 5.0}
    run = {"stages": {s: stage for s in ("preprocess", "detector", "postprocess", "total")}, "fps": fps}
    return {"bundle": str(bundle), "frames": 10, "paths": {"python": run, "c": None}, "model": model}


@pytest.mark.parametrize("flag", ["--measured", "--eval", "--target", "--data"])
def test_the_report_is_never_written_over_an_input(tmp_path, flag):
    from ..faults.cli_helpers import assert_one_error_line, run_cli

    given = {"--measured": tmp_path / "bench.json", "--eval": tmp_path / "ev.json",
             "--target": tmp_path / "board.toml", "--data": tmp_path / "data"}[flag]
    if flag == "--data":
        given.mkdir()
        report = given / "report.html"              # inside the dataset
    else:
        given.write_text("{}")
        report = given
    ran = run_cli("profile", tmp_path / "x.onnx", flag, given, "--report", report, "--force")
    assert_one_error_line(ran, "choose another --report", "the output is the input" if report == given else
                          "the output lies inside the input")
    assert (given.read_text() == "{}") if given.is_file() else list(given.iterdir()) == []


def test_a_report_path_that_is_a_folder_is_refused(tmp_path):
    from ..faults.cli_helpers import assert_one_error_line, run_cli

    (tmp_path / "adir").mkdir()
    assert_one_error_line(run_cli("profile", tmp_path / "x.onnx", "--report", tmp_path / "adir", "--force"),
                          "adir is a folder; --report takes a file's path")


@pytest.mark.parametrize("repeat", [0, -1])
def test_repeat_below_one_is_refused(tmp_path, repeat):
    from edgeradar.errors import ConfigError
    from edgeradar.profile import profile_candidates

    with pytest.raises(ConfigError, match=rf"profile: --repeat must be at least 1, got {repeat}"):
        profile_candidates([tmp_path / "x.onnx"], "cpu-here", repeat=repeat)


@pytest.mark.parametrize("fps", [float("nan"), float("inf")])
def test_a_measured_fps_that_is_not_finite_is_refused(tmp_path, fps):
    from edgeradar.errors import FormatError
    from edgeradar.profile.latency import read_measured

    (tmp_path / "bench.json").write_text(json.dumps(_bench_doc("b", fps=fps)))
    with pytest.raises(FormatError, match=r"paths.python.fps must be a number > 0"):
        read_measured(tmp_path / "bench.json")


def test_two_measured_files_for_one_candidate_are_refused(tmp_path):
    from edgeradar.errors import FormatError
    from edgeradar.profile import profile_candidates

    (tmp_path / "bundle").mkdir()
    (tmp_path / "bundle" / "manifest.json").write_text("{}")   # refused before the manifest is read
    for name in ("a.json", "b.json"):
        (tmp_path / name).write_text(json.dumps(_bench_doc(tmp_path / "bundle")))
    with pytest.raises(FormatError, match=r"b.json: a second --measured file for candidate .*bundle \(the first: "
                                          r".*a.json\); give one per candidate"):
        profile_candidates([tmp_path / "bundle"], "rtx3090", measured=[tmp_path / "a.json", tmp_path / "b.json"])


def test_a_measured_bench_of_another_model_is_refused():
    from edgeradar.errors import FormatError
    from edgeradar.profile.run import _check_measured_is_of

    claims = {"model": "pointpillars", "preprocess": "mfkde", "precision": "int8"}
    _check_measured_is_of({"file": "b.json", "model": "pointpillars", "preprocess": None}, "pp_bundle", claims)
    with pytest.raises(FormatError, match=r"b.json: measured model 'rtnh', but candidate pp_bundle has 'pointpillars'"):
        _check_measured_is_of({"file": "b.json", "model": "rtnh", "preprocess": "mfkde"}, "pp_bundle", claims)
    with pytest.raises(FormatError, match=r"measured precision 'fp32', but candidate pp_bundle has 'int8'"):
        _check_measured_is_of({"file": "b.json", "model": "pointpillars", "precision": "fp32"}, "pp_bundle", claims)


def test_a_json_file_given_as_a_candidate_says_what_it_is_not(tmp_path):
    from edgeradar.errors import FormatError
    from edgeradar.profile.candidates import kind_of

    (tmp_path / "bench.json").write_text("{}")
    with pytest.raises(FormatError, match=r"bench.json: a .json file is not a candidate .*--measured and --eval take "
                                          r"one file each"):
        kind_of(tmp_path / "bench.json")


def test_a_stray_json_among_the_candidates_is_refused_before_any_candidate_is_counted(tmp_path, monkeypatch):
    import edgeradar.profile.run as run_module
    from edgeradar.errors import FormatError

    def must_not_count(*_, **__):
        raise AssertionError("a candidate was counted before the stray file was refused")

    monkeypatch.setattr(run_module, "count_candidate", must_not_count)
    (tmp_path / "model.onnx").write_bytes(b"")
    (tmp_path / "b.json").write_text("{}")
    with pytest.raises(FormatError, match=r"b.json: a .json file is not a candidate"):
        run_module.profile_candidates([tmp_path / "model.onnx", tmp_path / "b.json"], "rtx3090")


def test_a_report_over_a_target_file_without_the_toml_suffix_is_refused(tmp_path):
    from ..faults.cli_helpers import assert_one_error_line, run_cli
    from .test_targets import GOOD

    (tmp_path / "t").mkdir()
    (tmp_path / "t" / "board").write_text(GOOD)
    ran = run_cli("profile", tmp_path / "x.onnx", "--target", tmp_path / "t" / "board", "--report",
                  tmp_path / "t" / "board", "--force")
    assert_one_error_line(ran, "the output is the input", "choose another --report")
    assert (tmp_path / "t" / "board").read_text() == GOOD
