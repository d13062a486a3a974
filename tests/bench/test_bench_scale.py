import json

import pytest

from edgeradar.bench.scale import SPLIT_KEYS, bench_scale


@pytest.mark.slow
def test_bench_scale_measures_each_engine_on_the_same_frames():
    result = bench_scale(sequences=1, frames=2, shape=(16, 64, 27, 9), ray=False)
    json.loads(json.dumps(result), parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    assert set(result["runs"]) == {"local_1", "local_2", "one_process"} and result["frames"] == 2
    for run in result["runs"].values():
        assert run["frames"] == 2 and run["frames_per_s"] > 0 and set(run["split_median_s"]) == set(SPLIT_KEYS)
        assert len(run["peak_rss_mb_per_worker"]) == run["processes"] and run["frame_cpu_median_s"] > 0
        assert set(run["split_cpu_median_s"]) == {"read_cpu_s", "graph_cpu_s", "write_cpu_s"}
    assert result["runs"]["local_2"]["processes"] == 2 and result["runs"]["local_2"]["workers"] == 2
    assert result["scaling_efficiency_cpu"]["local_2"] > 0 and result["scaling_efficiency"]["local_2"] > 0 and result["ray_start_s"] is None
    assert result["cold_read"]["bytes"] == result["memory_pass"]["bytes"] > 0
    assert result["read_tesseract_split_s"]["transpose_copy_s"] > 0


@pytest.mark.slow
def test_bench_scale_prints_a_table_and_json(monkeypatch):
    from typer.testing import CliRunner

    import edgeradar.bench.scale as bench

    from edgeradar.cli import app

    result = bench_scale(sequences=1, frames=2, shape=(16, 64, 27, 9), ray=False)
    monkeypatch.setattr(bench, "bench_scale", lambda **kwargs: result)
    table = CliRunner().invoke(app, ["bench", "scale", "--no-ray"])
    assert table.exit_code == 0 and "local_2" in table.output and "one_process" in table.output
    as_json = CliRunner().invoke(app, ["bench", "scale", "--json"])
    assert json.loads(as_json.output)["runs"]["local_2"]["workers"] == 2
