"""edgeradar profile on a tiny bundle, its checkpoint and its bare model.onnx: JSON, report, latency sources."""

import json
import math
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from edgeradar.cli import app
from edgeradar.eval.bundle_eval import evaluate_bundle
from edgeradar.eval.model_eval import evaluate_checkpoint
from edgeradar.export.bundle import export_bundle
from edgeradar.profile import ens

runner = CliRunner()


@pytest.fixture(scope="module")
def tiny(checkpoint_for, tmp_path_factory):
    ckpt = checkpoint_for("pointpillars", "mfkde")
    bundle = tmp_path_factory.mktemp("profile") / "pp_bundle"
    export_bundle(ckpt, bundle)
    return ckpt, bundle


def _profile(*args):
    res = runner.invoke(app, ["profile", *map(str, args), "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.output)


def _bench_json(bundle, fps=42.0):
    stage = {"median_ms": 5.0, "p99_ms": 6.0}
    run = {"stages": {"preprocess": stage, "detector": stage, "postprocess": stage,
                      "total": {"median_ms": 1e3 / fps, "p99_ms": 30.0}}, "fps": fps, "peak_rss_mb": 150.0, "boxes": 3}
    return {"bundle": str(bundle), "kind": "points", "model": "pointpillars", "preprocess": "mfkde", "frames": 10,
            "warmup": 2, "providers": ["CPUExecutionProvider"], "threads": None,
            "input": {"points_per_frame": 1000, "history_frames": 5}, "memory_pass_ms": None,
            "paths": {"python": run, "c": None}, "c_unavailable": "libedgeradar.so not built"}


@pytest.mark.slow
def test_bundle_profile_without_accuracy_says_why_ens_is_null(tiny):
    _, bundle = tiny
    out = _profile(bundle, "--target", "rtx3090")
    assert out["target"]["name"] == "rtx3090" and out["units"]["ens"]["params"] == "millions"
    assert out["units"]["params"].startswith("count") and out["units"]["nds"] == "fraction (0-1)"
    (c,) = out["candidates"]
    manifest = json.loads((bundle / "manifest.json").read_text())
    assert c["params"] == manifest["training"]["parameters"]  # trainable weights of model.onnx = torch's count
    for which in ("frame", "capacity"):
        assert set(c["counts"][which]) == {"preprocess", "detector"}
        assert c["counts"][which]["detector"]["uncounted_ops"] == {}
    assert "pillars occupied" in c["counts"]["frame"]["detector"]["frame"]
    assert c["counts"]["capacity"]["detector"]["frame"].startswith("capacity: 1500 pillars")
    assert c["macs"] == c["counts"]["frame"]["detector"]["macs"] > 0
    assert c["counts"]["capacity"]["detector"]["macs"] > c["macs"]  # the pillar table follows the frame
    assert c["latency"]["basis"].startswith("estimate (roofline)") and c["fps"] > 0
    assert c["ens"] is None and "no accuracy terms" in c["ens_reason"]
    assert c["passed"] is None and any("not checked" in r for r in c["reasons"])
    assert out["recommended"] is None and "ENS is unknown" in out["recommendation_reason"]


@pytest.mark.slow
def test_eval_of_a_bundle_scores_as_its_checkpoint(tiny, export_data):
    ckpt, bundle = tiny
    a = evaluate_bundle(bundle, export_data / "points")
    b = evaluate_checkpoint(ckpt, export_data / "points")
    assert a["model"] == b["model"] == "pointpillars" and set(a) == set(b)
    for key in ("bev_ap", "ap_3d", "nds"):
        assert a[key] == pytest.approx(b[key], abs=1e-6, nan_ok=True)


@pytest.mark.slow
def test_eval_file_gives_ens_and_the_report_is_self_contained(tiny, tmp_path):
    _, bundle = tiny
    ev = {"bev_ap": 40.0, "ap_3d": 35.0, "nds": 0.45, "by_weather": {"normal": {"bev_ap": 42.0}},
          "adverse": {"bev_ap": 31.0}}
    (tmp_path / "ev.json").write_text(json.dumps(ev))
    out = _profile(bundle, "--target", "rtx3090", "--eval", tmp_path / "ev.json", "--report", tmp_path / "r.html")
    (c,) = out["candidates"]
    assert c["ens"] == pytest.approx(ens(42.0, 31.0, 45.0, c["params"], c["macs"]))
    assert c["ens_terms"] == {"ap": 42.0, "ap_adverse": 31.0, "nds": 45.0}
    assert c["passed"] is True and c["rank"] == 1 and out["recommended"] == c["name"]
    page = (tmp_path / "r.html").read_text()
    assert "data:image/png;base64," in page and "http://" not in page and "https://" not in page
    res = runner.invoke(app, ["profile", str(bundle), "--report", str(tmp_path / "r.html")])
    assert res.exit_code != 0 and "exists" in str(res.exception)


@pytest.mark.slow
def test_measured_device_json_replaces_the_estimate(tiny, tmp_path):
    _, bundle = tiny
    (tmp_path / "bench.json").write_text(json.dumps(_bench_json(bundle)))
    out = _profile(bundle, "--target", "jetson-orin-nx", "--measured", tmp_path / "bench.json")
    (c,) = out["candidates"]
    assert c["fps"] == 42.0 and c["latency"]["basis"].startswith("measured on the device")
    assert c["latency"]["basis"].endswith("detector precision not recorded)")  # an older bench JSON says none
    assert c["memory_mb"] == 150.0 and c["memory_basis"] == "measured peak RSS"
    (tmp_path / "bad.json").write_text(json.dumps({"bundle": str(bundle), "paths": {"python": {"fps": 1}}}))
    proc = subprocess.run([sys.executable, "-m", "edgeradar.cli", "profile", str(bundle), "--measured",
                           str(tmp_path / "bad.json")], capture_output=True, text=True)
    assert proc.returncode == 2 and "missing key paths.python.stages" in proc.stderr


@pytest.mark.slow
def test_cpu_here_is_measured_through_onnxruntime(tiny):
    _, bundle = tiny
    (c,) = _profile(bundle, "--target", "cpu-here", "--repeat", "3")["candidates"]
    lat = c["latency"]
    assert lat["basis"].startswith("measured here: onnxruntime")
    assert set(lat["stages"]) == {"preprocess", "detector", "postprocess"}
    assert lat["total"]["p99_ms"] >= lat["total"]["median_ms"] > 0
    assert math.isclose(c["fps"], 1e3 / lat["total"]["median_ms"])


@pytest.mark.slow
def test_checkpoint_and_bare_onnx_count_as_the_bundle(tiny):
    ckpt, bundle = tiny
    b = _profile(bundle)["candidates"][0]
    k = _profile(ckpt)["candidates"][0]
    assert k["kind"] == "checkpoint" and k["counts"]["frame"]["detector"]["counter"] == "fvcore"
    capacity = lambda c: c["counts"]["capacity"]["detector"]["macs"]  # noqa: E731  the same input for both
    assert k["params"] == b["params"] and capacity(k) == capacity(b) > 0
    o = _profile(bundle / "model.onnx", "--dim", "num_points=800")["candidates"][0]
    assert o["kind"] == "onnx" and o["params"] == b["params"] and o["macs"] > 0
    assert "num_points=800" in o["counts"]["frame"]["detector"]["frame"]
    proc = subprocess.run([sys.executable, "-m", "edgeradar.cli", "profile", str(bundle / "model.onnx")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--dim num_points=N" in proc.stderr and proc.stderr.count("\n") == 1


@pytest.mark.slow
def test_a_long_profile_reports_each_frame_evaluated_and_each_timed_run(tiny, export_data):
    from edgeradar.profile import profile_candidates

    _, bundle = tiny
    calls = []
    profile_candidates([bundle], "cpu-here", data=export_data / "points", repeat=2, warmup=1,
                       progress=lambda n=1, **f: calls.append((n, f.get("now", ""))))
    assert sum(n for n, _ in calls) == 3  # the bar: counting, evaluating, timing
    frames = [now for n, now in calls if n == 0 and "evaluating, frame" in now]
    assert frames and frames[-1].endswith(f"frame {len(frames)}")
    assert [now for n, now in calls if "timing, run" in now][-1].endswith("run 2")
