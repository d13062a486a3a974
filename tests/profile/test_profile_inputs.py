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
