"""The benchmarks' own arithmetic and shapes (their timings are measured, never asserted)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from edgeradar.bench.bandwidth import bench_bandwidth, roc_auc
from edgeradar.bench.common import machine_info, time_ms
from edgeradar.bench.eval import bench_eval
from edgeradar.bench.speed import _ratio
from edgeradar.cli import app

runner = CliRunner()


def test_roc_auc_is_the_mann_whitney_statistic():
    positive = np.array([True, True, False, False])
    assert roc_auc(np.array([4.0, 3.0, 2.0, 1.0]), positive) == 1.0
    assert roc_auc(np.array([1.0, 2.0, 3.0, 4.0]), positive) == 0.0
    assert roc_auc(np.ones(4), positive) == 0.5  # ties count half
    assert roc_auc(np.array([3.0, 1.0, 2.0, 0.0]), positive) == 0.75
    assert math.isnan(roc_auc(np.ones(3), np.zeros(3, bool)))  # undefined without positives


def test_time_ms_runs_warmup_then_the_timed_repeats():
    calls = []
    t = time_ms(lambda: calls.append(1), repeat=3, warmup=2)
    assert len(calls) == 5 and t["runs"] == 3
    assert 0 <= t["min_ms"] <= t["median_ms"] <= t["max_ms"]


def test_machine_info_is_the_runtimes_timing_environment_and_torchs_threads():
    import torch
    from edgeradar_runtime import timing_environment

    info = machine_info()
    assert {k: v for k, v in info.items() if k not in ("torch", "torch_threads")} == timing_environment()
    assert (info["torch"], info["torch_threads"]) == (torch.__version__, torch.get_num_threads())


def test_bench_eval_scores_the_workload_it_reports():
    r = bench_eval(frames=4, boxes=3)
    assert (r["frames"], r["boxes_per_frame"]) == (4, 3)
    assert all(isinstance(r[k], float) and r[k] >= 0 for k in ("bev_ap_s", "ap_3d_s", "nds_s"))


def test_bench_bandwidth_picks_the_best_auc():
    r = bench_bandwidth(sequences=1, frames=6, candidates=(0.5, 2.0))
    assert set(r["results"]) == {"0.5", "2.0"}
    aucs = {float(h): v["auc"] for h, v in r["results"].items()}
    assert all(0.0 <= a <= 1.0 for a in aucs.values())
    assert r["best_bandwidth_m"] == max(aucs, key=aucs.get)
    assert 0 < r["object_points"] < r["points"]


def test_bench_cli_prints_a_table_by_default_and_strict_json_on_request():
    res = runner.invoke(app, ["bench", "eval", "--box-frames", "3", "--boxes", "2"])
    assert res.exit_code == 0, res.output
    assert "bev_ap" in res.output and "{" not in res.output
    res = runner.invoke(app, ["bench", "eval", "--box-frames", "3", "--boxes", "2", "--json"])
    out = json.loads(res.output, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    assert out["benchmark"] == "eval" and out["frames"] == 3


@pytest.mark.slow
def test_bench_ablation_shares_are_fractions_of_the_points():
    from edgeradar.bench.ablation import bench_ablation

    r = bench_ablation(frames=1, variants={"percentile 5": ("percentile", {"percent": 5.0})})
    v = r["results"]["percentile 5"]
    assert v["points"] > 0
    assert 0 <= v["on_object"] <= 1 and 0 <= v["on_clutter"] <= 1 and v["on_object"] + v["on_clutter"] <= 1
    assert (v["sedans_hit"] is None) == (v["sedans"] == 0)


def test_bench_speed_model_is_checked_before_anything_is_exported():
    from tests.faults.cli_helpers import assert_one_error_line, run_cli

    assert_one_error_line(run_cli("bench", "speed", "--only", "detectors", "--model", "yolo"),
                          "unknown model 'yolo'; expected one of pointpillars")
    assert_one_error_line(run_cli("bench", "speed", "--only", "tensor", "--model", "rtnh"),
                          "--model applies to --only detectors, not --only tensor")


@pytest.mark.slow
def test_bench_detectors_times_each_occupancy_of_the_models_asked_for():
    from edgeradar.bench.speed import POINTS_PER_PILLAR, bench_detectors, occupied_frame
    from edgeradar.geometry import PAPER_ROI
    from edgeradar.models import GridConfig
    from edgeradar.models.features import POINT_FEATURES

    grid = GridConfig()
    frame = occupied_frame(grid, PAPER_ROI, 600, POINT_FEATURES)
    (x0, _), (y0, _) = grid.ranges(PAPER_ROI)
    cells = np.floor((frame[:, :2] - [x0, y0]) / grid.pillar_size_m).astype(int)
    assert len(frame) == 600 * POINTS_PER_PILLAR and len(np.unique(cells, axis=0)) == 600
    res = runner.invoke(app, ["bench", "speed", "--only", "detectors", "--model", "rtnh", "--repeat", "1", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    assert list(out["methods"]) == ["rtnh"] and out["pillars"] == [600, 1500, 3000, 6000]
    row = out["methods"]["rtnh"]
    assert out["memory_pass_ms"] > 0 and row["torch_ms"] > 0
    assert all(row[f"onnx_ms_at_{n}_pillars"] > 0 for n in out["pillars"])
    assert row["onnx_ms"] == row["onnx_ms_at_6000_pillars"]  # the full-capacity figure is the one reported
    # the floor: a frame with one occupied pillar, and the time above it at 600 against 6,000 pillars
    assert out["floor_pillars"] == 1
    assert set(out["timings"]) == {"memory_pass", "rtnh/torch", "rtnh/onnx/1",
                                   *(f"rtnh/onnx/{n}" for n in out["pillars"])}
    floor = out["timings"]["rtnh/onnx/1"]["median_ms"]
    assert row["floor_ms"] == floor > 0
    assert row["floor_share_at_600_pillars"] == pytest.approx(floor / row["onnx_ms_at_600_pillars"])
    want = _ratio(row["onnx_ms_at_600_pillars"] - floor, row["onnx_ms"] - floor)
    assert row["above_floor_at_600_vs_6000_pillars"] == (pytest.approx(want) if want is not None else None)


def test_ratio_is_null_where_the_denominator_is_not_positive():
    assert _ratio(1.0, 4.0) == 0.25 and _ratio(-1.0, 4.0) == -0.25
    assert _ratio(1.0, 0.0) is None and _ratio(1.0, -2.0) is None


def test_detector_table_prints_a_dash_for_a_null_ratio(monkeypatch):
    import edgeradar.bench.speed as speed

    row = {"onnx_ms": 10.0, "floor_ms": 10.5, "above_floor_at_600_vs_6000_pillars": None}
    monkeypatch.setattr(speed, "bench_detectors", lambda **_: {"methods": {"rtnh": row}})
    res = runner.invoke(app, ["bench", "speed", "--only", "detectors"], terminal_width=250)
    assert res.exit_code == 0, res.output
    line = next(ln for ln in res.output.splitlines() if "rtnh" in ln)
    # columns in the result's own key order: onnx_ms, floor_ms, above_floor...
    assert [cell.strip() for cell in line.split("│")[1:-1]] == ["rtnh", "10.00", "10.50", "-"]


def test_bench_nms_times_both_ways_on_every_layout_and_they_keep_the_same_boxes():
    from edgeradar.bench.nms import LAYOUTS, bench_nms

    res = runner.invoke(app, ["bench", "speed", "--only", "nms", "--repeat", "1", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    assert out["benchmark"] == "speed" and out["only"] == "nms"
    assert {k.split(" x ")[0] for k in out["methods"]} == set(LAYOUTS)
    for case in out["methods"].values():
        assert case["kept"] > 0 and case["rounds_ms"] > 0 and case["box_by_box_ms"] > 0
        assert case["rounds_vs_box_by_box"] == pytest.approx(case["rounds_ms"] / case["box_by_box_ms"])
    assert out["methods"]["spread x 256"]["kept"] == out["max_out"]  # spread boxes barely overlap: the cap
    assert out["methods"]["one crowd x 256"]["kept"] < 5
    small = bench_nms(repeat=1, cases=(("crowds", 40),))
    assert list(small["methods"]) == ["crowds x 40"] and small["methods"]["crowds x 40"]["candidates"] == 40
    assert 0 < small["methods"]["crowds x 40"]["kept"] < 40


def test_bench_nms_fails_when_the_two_ways_disagree(monkeypatch):
    import edgeradar.bench.nms as bench_nms_module
    from edgeradar_runtime import rotated_nms

    def broken(boxes, scores, threshold, max_out, way):
        kept = rotated_nms(boxes, scores, threshold, max_out, way=way)
        return kept[:-1] if way == "box_by_box" else kept

    monkeypatch.setattr(bench_nms_module, "rotated_nms", broken)
    with pytest.raises(bench_nms_module.NMSWaysDisagree, match="the two ways kept different boxes on crowds x 40"):
        bench_nms_module.bench_nms(repeat=1, cases=(("crowds", 40),))


def test_bench_nms_refuses_an_exporter_and_a_repeat_below_one():
    from tests.faults.cli_helpers import assert_one_error_line, run_cli

    for exporter in ("dynamo", "auto"):
        assert_one_error_line(run_cli("bench", "speed", "--only", "nms", "--exporter", exporter),
                              "--exporter applies to --only tensor, points or detectors, not --only nms")
    assert_one_error_line(run_cli("bench", "speed", "--only", "nms", "--repeat", "0"),
                          "edgeradar bench speed: Invalid value for '--repeat'", "greater than or equal to 1")
