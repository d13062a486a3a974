"""edgeradar-runtime bench --profile-dir: onnxruntime's per-operator profile of a bundle's graphs."""

import json
import tempfile
from pathlib import Path

import pytest

from edgeradar_runtime import RuntimeInputError, profile_bundle
from edgeradar_runtime.cli import main
from edgeradar_runtime.op_profile import profile_files, summarise_profile


def _run(ts, dur):
    return {"cat": "Session", "name": "model_run", "ts": ts, "dur": dur}


def _node(name, op, ts, dur):
    return {"cat": "Node", "name": f"{name}_kernel_time", "ts": ts, "dur": dur, "args": {"op_name": op}}


def test_summary_skips_the_warmup_runs_and_sums_by_operator(tmp_path):
    events = [_run(0, 100), _node("a", "MatMul", 10, 90_000),                       # warm-up run: skipped
              _run(1000, 100), _node("a", "MatMul", 1010, 3000), _node("b", "Log", 1050, 1000),
              {"cat": "Node", "name": "a_fence_before", "ts": 1005, "dur": 7, "args": {"op_name": "MatMul"}},
              _run(2000, 100), _node("a", "MatMul", 2010, 5000), _node("b", "Log", 2050, 1000),
              _node("c", "MatMul", 2060, 2000)]
    path = tmp_path / "p.json"
    path.write_text(json.dumps(events))
    s = summarise_profile(path, skip_runs=1)
    assert s["runs"] == 2
    assert s["node_ms_per_run"] == pytest.approx(6.0)          # (3 + 1 + 5 + 1 + 2) ms / 2 runs
    assert [o["op"] for o in s["ops"]] == ["MatMul", "Log"]
    assert s["ops"][0]["ms_per_run"] == pytest.approx(5.0) and s["ops"][0]["share"] == pytest.approx(5 / 6)
    assert [(n["node"], n["op"]) for n in s["nodes"]] == [("a", "MatMul"), ("b", "Log"), ("c", "MatMul")]
    assert s["nodes"][0]["ms_per_run"] == pytest.approx(4.0)


def test_summary_of_a_file_that_is_not_a_profile_is_one_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(RuntimeInputError, match="not an onnxruntime profile"):
        summarise_profile(bad)


@pytest.mark.slow
def test_profile_writes_both_graphs_profiles_and_their_shares(runtime_tensor_bundle, tmp_path):
    out = tmp_path / "prof"
    r = profile_bundle(runtime_tensor_bundle, out, frames=3, warmup=1)
    assert r["dir"] == str(out) and r["memory_pass_ms"] > 0
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in profile_files(out).values())
    for graph, g in r["graphs"].items():
        assert Path(g["file"]) == profile_files(out)[graph]
        assert any(e.get("cat") == "Node" for e in json.loads(Path(g["file"]).read_text()))
        assert g["runs"] == 3 and g["node_ms_per_run"] > 0
        shares = [o["share"] for o in g["ops"]]
        assert shares == sorted(shares, reverse=True) and sum(shares) == pytest.approx(1.0)
        assert 0 < len(g["nodes"]) <= 10
    # existing profiles are refused, then replaced with --force; a file is not a folder
    with pytest.raises(RuntimeInputError, match="exists; choose another folder or pass --force"):
        profile_bundle(runtime_tensor_bundle, out, frames=1, warmup=0)
    assert profile_bundle(runtime_tensor_bundle, out, frames=1, warmup=0, force=True)["graphs"]["model"]["runs"] == 1
    (tmp_path / "file").write_text("x")
    with pytest.raises(RuntimeInputError, match="is not a folder"):
        profile_bundle(runtime_tensor_bundle, tmp_path / "file", frames=1, warmup=0)


@pytest.mark.slow
def test_bench_profile_dir_without_a_folder_uses_a_temporary_one(runtime_point_bundle, capsys, monkeypatch,
                                                                 tmp_path):
    monkeypatch.chdir(tmp_path)
    system_temp = tmp_path / "system-temp"   # the test's own, so no run leaves a folder in the real one
    system_temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(system_temp))
    code = main(["bench", str(runtime_point_bundle), "--frames", "2", "--warmup", "1", "--no-c", "--profile-dir",
                 "--json"])
    assert code == 0
    r = json.loads(capsys.readouterr().out)
    assert r["paths"]["python"]["boxes"] >= 0 and r["profile"]["memory_pass_ms"] is None   # the bench as before
    folder = Path(r["profile"]["dir"])
    assert folder.parent == system_temp and list(tmp_path.iterdir()) == [system_temp]
    assert all(Path(g["file"]).is_file() for g in r["profile"]["graphs"].values())
    code = main(["bench", str(runtime_point_bundle), "--frames", "1", "--warmup", "0", "--no-c", "--profile-dir",
                 str(folder)])
    assert code == 2 and "exists; choose another folder" in capsys.readouterr().err


def test_bench_refuses_a_used_profile_dir_before_the_timed_run(runtime_point_bundle, capsys, monkeypatch, tmp_path):
    from edgeradar_runtime import bench
    from edgeradar_runtime.op_profile import profile_files

    used = tmp_path / "prof"
    used.mkdir()
    next(iter(profile_files(used).values())).write_text("{}")

    def must_not_run(*_, **__):
        raise AssertionError("the benchmark ran before --profile-dir was checked")

    monkeypatch.setattr(bench, "bench_bundle", must_not_run)
    code = main(["bench", str(runtime_point_bundle), "--no-c", "--profile-dir", str(used)])
    err = capsys.readouterr().err
    assert code == 2 and "exists; choose another folder or pass --force" in err
