"""Hardware targets: the shipped ones load, a path works, every malformed file is one line naming file and key."""

import pytest

from edgeradar.errors import ConfigError
from edgeradar.profile.targets import load_target, shipped_targets

from ..faults.cli_helpers import run_cli

GOOD = (
    'name = "mine"\ndescription = "a test board"\nlatency = "estimate"\n'
    '[compute]\nfp32_tflops = 2.0\n[memory]\nbandwidth_gb_s = 100.0\ncapacity_gb = 8.0\n'
    '[roofline]\nprecision = "fp32"\nop_overhead_us = 10.0\n'
    '[budget]\nmin_fps = 10.0\nmin_bev_ap = 30.0\nmax_params = 5e6\nmax_memory_mb = 1024.0\n'
    '[sources]\ncompute = "datasheet"\nmemory = "datasheet"\n'
)


def test_shipped_targets_load_and_name_sources():
    names = shipped_targets()
    assert {"rtx3090", "jetson-orin-nx", "jetson-agx-orin", "drive-orin", "cpu-here"} <= set(names)
    for name in names:
        t = load_target(name)
        assert t.name == name and t.sources and t.budget.min_fps > 0
    assert load_target("rtx3090").peak_macs_per_s == pytest.approx(35.6e12 / 2)
    assert load_target("cpu-here").latency == "measure"


def test_a_path_to_a_toml_file_is_a_target(tmp_path):
    (tmp_path / "mine.toml").write_text(GOOD)
    t = load_target(tmp_path / "mine.toml")
    assert t.name == "mine" and t.bandwidth_gb_s == 100.0 and t.budget.max_params == 5e6


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace("fp32_tflops = 2.0", 'fp32_tflops = "2.0"'), "compute.fp32_tflops must be a number, got '2.0'"),
    (lambda s: s.replace("min_fps = 10.0\n", ""), "missing key budget.min_fps"),
    (lambda s: s.replace("bandwidth_gb_s = 100.0", "bandwidth_gb_s = "),
     r"TOML syntax error: .*at line 7.* \(key bandwidth_gb_s\)"),
    (lambda s: s.replace('latency = "estimate"', 'latency = "guess"'), "latency must be one of estimate, measure"),
    (lambda s: s.replace("[sources]\ncompute = \"datasheet\"\nmemory = \"datasheet\"\n", "[sources]\n"),
     "names no source"),
    (lambda s: s.replace("compute = \"datasheet\"\n", ""), r"missing key sources.compute \(name the source"),
    (lambda s: s.replace("capacity_gb = 8.0", "capacity_gib = 8.0"),
     r"unknown key memory.capacity_gib \(known here: bandwidth_gb_s, capacity_gb\)"),
    (lambda s: s.replace('name = "mine"', 'name = "mine"\nlatencey = "estimate"'), "unknown key latencey"),
    (lambda s: s.replace("fp32_tflops = 2.0", "fp32_tflops = 0.0"), r"compute.fp32_tflops must be > 0, got 0.0"),
    (lambda s: s.replace("bandwidth_gb_s = 100.0", "bandwidth_gb_s = 0"), r"memory.bandwidth_gb_s must be > 0, got 0"),
    (lambda s: s.replace("fp32_tflops = 2.0", "fp32_tflops = nan"), "compute.fp32_tflops must be a finite number"),
    (lambda s: s.replace("min_fps = 10.0", "min_fps = inf"), r"budget.min_fps must be a finite number, got inf"),
    (lambda s: s.replace("max_params = 5e6", "max_params = -1"), r"budget.max_params must be >= 0, got -1"),
])
def test_malformed_files_name_the_file_and_the_key(tmp_path, edit, message):
    path = tmp_path / "bad.toml"
    path.write_text(edit(GOOD))
    with pytest.raises(ConfigError, match=message) as info:
        load_target(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_unknown_target_lists_the_shipped_ones():
    with pytest.raises(ConfigError, match="unknown target 'tpu9'; shipped targets: cpu-here, drive-orin"):
        load_target("tpu9")


def test_cli_prints_one_line_and_exits_2(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace("max_params = 5e6", 'max_params = "5e6"'))
    proc = run_cli("profile", tmp_path / "x.onnx", "--target", path)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: ") and "budget.max_params must be a number" in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
