"""The CLI parses and prints; errors are one line with exit status 2."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from edgeradar.cli import app

from .faults.cli_helpers import assert_one_error_line, run_cli

runner = CliRunner()


def _run(*args):
    return run_cli(*args)  # the real entry point, in this interpreter


@pytest.mark.parametrize("args", [[], ["simulate"], ["simulate", "tensor"], ["simulate", "points"], ["bench"],
                                  ["demo"], ["figures"]])
def test_every_command_has_help(args):
    result = runner.invoke(app, args + ["--help"])
    assert result.exit_code == 0
    assert "Usage" in result.output


def test_simulate_tensor_json(tmp_path):
    out = tmp_path / "ds"
    result = runner.invoke(app, ["simulate", "tensor", "--out", str(out), "--sequences", "1", "--frames", "2",
                                 "--shape", "8,32,15,7", "--weather", "rain", "--json"])
    assert result.exit_code == 0, result.output
    manifest = json.loads(result.output)
    assert manifest["shape"] == [8, 32, 15, 7]
    assert manifest["sequences"][0]["weather"] == "rain"
    assert (out / "1" / "radar_tesseract" / "tesseract_00002.mat").is_file()
    assert (out / "info_arr.mat").is_file() and (out / "manifest.json").is_file()


def test_simulate_points_table(tmp_path):
    result = runner.invoke(app, ["simulate", "points", "--out", str(tmp_path / "p"), "--frames", "3"])
    assert result.exit_code == 0, result.output
    assert "points/frame" in result.output


@pytest.mark.parametrize("args, message", [
    (["simulate", "tensor", "--shape", "1,2"], "expected 4 integers"),
    (["simulate", "tensor", "--weather", "hail", "--shape", "8,32,15,7"], "weather: expected one of"),
    (["simulate", "points", "--frames", "0"], "--frames must be >= 1"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, args, message):
    proc = _run(*args, "--out", str(tmp_path / "x"))
    assert proc.returncode == 2
    assert message in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "x").exists()  # nothing half-written


@pytest.mark.slow
def test_existing_output_is_refused_unless_force(tmp_path):
    out = tmp_path / "p"
    assert _run("simulate", "points", "--out", str(out), "--frames", "2").returncode == 0
    proc = _run("simulate", "points", "--out", str(out), "--frames", "2")
    assert proc.returncode == 2 and "exists" in proc.stderr
    assert _run("simulate", "points", "--out", str(out), "--frames", "3", "--force").returncode == 0
    assert len(list((out / "0001" / "radar").glob("*.bin"))) == 3


@pytest.mark.slow
def test_demo_json(tmp_path):
    result = runner.invoke(app, ["demo", "--out", str(tmp_path / "demo"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    steps = {s["step"]: s for s in report["steps"]}
    tensor = steps["simulate tensor dataset"]
    assert tensor["shape"] == [64, 256, 107, 37]
    shares = tensor["mean_power_share"]
    assert shares["objects"] > 0 and shares["static clutter"] > 0 and shares["noise"] > 0
    assert abs(sum(shares.values()) - 1) < 1e-3
    assert steps["simulate point-cloud dataset"]["points_per_frame"]["mean"] > 50
    json.loads(result.output, parse_constant=lambda c: pytest.fail(f"{c} in --json"))  # strict JSON
    profile = steps["profile against rtx3090 and cpu-here"]
    assert set(profile["targets"]) == {"rtx3090", "cpu-here"}
    assert profile["targets"]["rtx3090"]["latency"] == "estimate" and profile["targets"]["cpu-here"]["latency"] == "measure"
    for t in profile["targets"].values():
        assert t["fps"] > 0 and t["params"] > 0 and t["macs"] > 0 and t["ens"] is not None
        assert json.loads(Path(t["json"]).read_text())["candidates"][0]["fps"] == t["fps"]
    c_step = steps["C runtime (libedgeradar.so) on the same sequence"]
    from edgeradar_runtime import clib

    assert c_step["available"] == clib.available()
    if c_step["available"]:  # the C library gives the Python runtime's boxes
        assert c_step["frames_with_the_same_box_count"] == c_step["frames"] == 10 and c_step["detections"] > 0
        assert c_step["max_abs_box_difference"] < 1e-3
    else:
        assert "make -C runtime" in c_step["build"]
    example = steps["C example program on the same sequence"]
    from edgeradar_runtime.example_program import program_path

    assert example["available"] == program_path().is_file()
    if example["available"]:  # the example program, as a vehicle team runs it, gives the same boxes
        assert "error" not in example, example.get("error")
        assert example["frames_with_the_same_box_count"] == example["frames"] == 10 and example["detections"] > 0
        assert example["max_abs_box_difference"] < 1e-3
        assert example["command"].endswith("er_detect_frames.txt")
    assert len(report["next"]) == 4 and all(c["command"].startswith("edgeradar ") for c in report["next"])
    missing = [p for p in report["artefacts"].values() if not Path(p).exists()]
    assert not missing
    assert {"bev_ap, ap_3d", "ens", "fps"} <= set(report["numbers"])


@pytest.mark.parametrize("args, needle", [
    (["bench", "speed", "--repeat", "abc"], "edgeradar bench speed: Invalid value for '--repeat'"),
    (["simulate", "points", "--frobnicate"], "edgeradar simulate points: No such option: --frobnicate"),
    (["export"], "edgeradar export: Missing argument 'checkpoint'"),
])
def test_usage_errors_are_one_line_naming_the_command(args, needle):
    assert_one_error_line(_run(*args), needle, "(see --help)")


@pytest.mark.parametrize("args", [["simulate", "points", "--out", "x"], ["figures", "--out", "x"],
                                  ["bench", "speed", "--only", "nms"], ["train", "data", "--out", "x.pt"]])
def test_a_negative_seed_is_refused_by_name(args, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert_one_error_line(_run(*args, "--seed", "-1"), "Invalid value for '--seed'", "greater than or equal to 0")
    assert list(tmp_path.iterdir()) == []


def test_a_group_without_its_command_shows_its_help_and_help_exits_0():
    bare = _run("simulate")
    assert bare.returncode == 2 and "tensor" in bare.stdout + bare.stderr and "error:" not in bare.stderr
    helped = _run("export", "--help")
    assert helped.returncode == 0 and "Usage" in helped.stdout and helped.stderr == ""
