"""edgeradar-runtime run / bench / check: the commands, their JSON, exit codes and the reference frames."""

import json
import shutil

import numpy as np
import pytest

from edgeradar_runtime import Pipeline, bench_bundle, check_bundle, clib, read_manifest
from edgeradar_runtime.bundle_format import REFERENCE_BOXES, file_entry, file_sha256
from edgeradar_runtime.cli import main
from edgeradar_runtime.environment import timing_environment

from edgeradar.data import point_sequences

pytestmark = pytest.mark.slow  # trains and exports bundles (once per session)

PATH_KEYS = {"stages", "fps", "peak_rss_mb", "boxes"}
STAGE_KEYS = {"preprocess", "detector", "postprocess", "total"}
TOP_KEYS = {"bundle", "kind", "model", "preprocess", "precision", "frames", "warmup", "providers", "threads", "input",
            "memory_pass_ms", "peak_rss_scope", "machine", "paths", "c_unavailable"}


def _json(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    return code, json.loads(out.out, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}")), out.err


def _check_bench_shape(r, frames):
    # "c_unavailable" only when the C path did not run (`make test` builds the C library first)
    assert set(r) == TOP_KEYS - ({"c_unavailable"} if r["paths"]["c"] is not None else set())
    assert r["frames"] == frames and r["providers"] == ["CPUExecutionProvider"]
    assert set(r["paths"]) == {"python", "c"}
    assert r["machine"] == timing_environment()   # what timed it: this runtime, on this machine
    if r["paths"]["c"] is not None:                # and the C library the C path loaded
        assert r["paths"]["c"]["library_sha256"] == file_sha256(clib.library_path())
    py = r["paths"]["python"]
    assert set(py) == PATH_KEYS and set(py["stages"]) == STAGE_KEYS
    for s in py["stages"].values():
        assert set(s) == {"median_ms", "p99_ms"} and 0 < s["median_ms"] <= s["p99_ms"]
    total = py["stages"]["total"]["median_ms"]
    assert py["stages"]["detector"]["median_ms"] < total and py["stages"]["preprocess"]["median_ms"] < total
    if frames == 1:  # fps is timed frames over their summed total time
        assert py["fps"] == pytest.approx(1e3 / total)
    assert py["peak_rss_mb"] > 10


def test_bench_tensor_json_has_the_contract_shape_and_a_memory_pass(runtime_tensor_bundle, capsys):
    code, r, _ = _json(capsys, ["bench", str(runtime_tensor_bundle), "--frames", "3", "--warmup", "1", "--json"])
    assert code == 0
    _check_bench_shape(r, 3)
    assert r["kind"] == "tensor"
    assert r["input"]["shape"] == read_manifest(runtime_tensor_bundle)["preprocess"]["shape"]
    assert r["input"]["source"] == "reference frames"
    assert r["memory_pass_ms"] > 0
    assert r["paths"]["python"]["boxes"] > 0


def test_bench_points_without_reference_uses_synthetic_frames(runtime_point_bundle, tmp_path):
    copy = tmp_path / "noref"
    shutil.copytree(runtime_point_bundle, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    del manifest["reference"]
    (copy / "manifest.json").write_text(json.dumps(manifest))
    r = bench_bundle(copy, frames=1, warmup=1, use_c=False)
    _check_bench_shape(r, 1)
    assert r["memory_pass_ms"] is None and r["paths"]["c"] is None and "not requested" in r["c_unavailable"]
    assert r["input"] == {"points_per_frame": manifest["preprocess"]["max_points"],
                          "history_frames": manifest["preprocess"]["frames"], "source": "synthetic"}


class _FakeC:
    """A stand-in for clib.CPipeline (the Python pipeline behind the C interface) to test the side-by-side plumbing."""

    def __init__(self, bundle):
        self.pipe, self.stage_ms = Pipeline(bundle), None

    def __getattr__(self, name):
        fn = getattr(self.pipe, name)

        def call(*args):
            det = fn(*args)
            if det is not None:
                self.stage_ms = dict(det.milliseconds)
            return det
        return call


def test_bench_and_check_run_the_c_path_side_by_side_when_it_is_available(runtime_point_bundle, monkeypatch):
    import edgeradar_runtime.bench as bench_mod
    import edgeradar_runtime.check as check_mod

    monkeypatch.setattr(bench_mod, "c_pipeline_class", lambda: (_FakeC, None))
    monkeypatch.setattr(check_mod, "c_pipeline_class", lambda: (_FakeC, None))
    monkeypatch.setattr(bench_mod, "c_library_sha256", lambda: "f" * 64)   # the fake has no library file
    r = bench_bundle(runtime_point_bundle, frames=6, warmup=2)   # timed: the reference sequence from its start
    assert "c_unavailable" not in r and set(r["paths"]["c"]) == PATH_KEYS | {"library_sha256"}
    assert r["paths"]["c"]["library_sha256"] == "f" * 64
    c = check_bundle(runtime_point_bundle)
    assert c["ok"] and c["paths"]["c"]["ok"] and c["paths"]["c"]["boxes"] > 0
    # the warmup frames do not shift the timed sequence: its boxes are the reference's, on both paths
    assert r["paths"]["c"]["boxes"] == r["paths"]["python"]["boxes"] == c["paths"]["python"]["expected_boxes"] > 0


def test_check_passes_on_both_kinds_and_reports_the_largest_difference(runtime_point_bundle, runtime_tensor_bundle,
                                                                        capsys):
    for bundle in (runtime_point_bundle, runtime_tensor_bundle):
        code, r, _ = _json(capsys, ["check", str(bundle), "--json"])
        assert code == 0 and r["ok"] and r["paths"]["python"]["ok"]
        py = r["paths"]["python"]
        assert py["boxes"] == py["expected_boxes"] > 0
        assert 0 <= py["max_box_diff"] <= r["boxes_atol"]
        if clib.available():  # `make test` builds the C library first: then check replays in C too
            assert r["paths"]["c"]["ok"] and r["paths"]["c"]["boxes"] == py["boxes"]
        else:
            assert r["paths"]["c"] is None and r["c_unavailable"]
    assert read_manifest(runtime_point_bundle)["reference"]["frames"] == 6   # point bundles: on by default


def test_check_fails_with_exit_1_when_the_boxes_differ(runtime_point_bundle, tmp_path, capsys):
    copy = tmp_path / "moved"
    shutil.copytree(runtime_point_bundle, copy)
    boxes = json.loads((copy / REFERENCE_BOXES).read_text())
    frame = next(f for f in boxes["frames"] if f["boxes"])
    frame["boxes"][0][0] += 0.5
    (copy / REFERENCE_BOXES).write_text(json.dumps(boxes))
    manifest = json.loads((copy / "manifest.json").read_text())
    manifest["reference"]["files"][REFERENCE_BOXES] = file_entry(copy / REFERENCE_BOXES)
    (copy / "manifest.json").write_text(json.dumps(manifest))
    assert main(["check", str(copy)]) == 1
    out = capsys.readouterr().out
    assert "python: FAIL" in out and "largest box difference 5.0" in out


def test_check_refuses_a_bundle_without_reference_frames_and_a_tampered_one(runtime_tensor_bundle, tmp_path,
                                                                             capsys):
    copy = tmp_path / "t"
    shutil.copytree(runtime_tensor_bundle, copy)
    with open(copy / "reference" / "frame_001.npy", "ab") as fh:
        fh.write(b"x")
    assert main(["check", str(copy)]) == 2
    assert "frame_001.npy: sha256 does not match" in capsys.readouterr().err
    manifest = json.loads((copy / "manifest.json").read_text())
    del manifest["reference"]
    (copy / "manifest.json").write_text(json.dumps(manifest))
    assert main(["check", str(copy)]) == 2
    assert "holds no reference frames (export it with edgeradar export --reference-frames N)" in capsys.readouterr().err


def test_run_prints_and_writes_the_boxes_of_a_sequence_and_of_tensor_files(runtime_point_bundle, runtime_tensor_bundle,
                                                                             export_data, tmp_path, capsys):
    seq = point_sequences(export_data / "points")[0]
    code, r, _ = _json(capsys, ["run", str(runtime_point_bundle), str(seq.path), "--json"])
    assert code == 0 and len(r["frames"]) == len(seq.frames)
    pipe = Pipeline(runtime_point_bundle)
    want = [pipe.push(f.points(), f.pose, f.timestamp) for f in seq.frames]
    assert sum(len(w) for w in want) > 0
    for got, w in zip(r["frames"], want):
        np.testing.assert_allclose(np.asarray(got["boxes"]).reshape(-1, 7), w.boxes, atol=1e-6)
    tfile = tmp_path / "frame.npy"
    np.save(tfile, np.load(runtime_tensor_bundle / "reference" / "frame_000.npy"))
    out = tmp_path / "boxes.json"
    assert main(["run", str(runtime_tensor_bundle), str(tfile), "--out", str(out)]) == 0
    written = json.loads(out.read_text())
    assert written["kind"] == "tensor" and len(written["frames"][0]["scores"]) > 0
    assert main(["run", str(runtime_tensor_bundle), str(tfile), "--out", str(out)]) == 2
    assert "exists; choose another file or pass --force" in capsys.readouterr().err
    assert main(["run", str(runtime_tensor_bundle), str(tfile), "--out", str(tfile), "--force"]) == 2
    assert "is an input" in capsys.readouterr().err
    assert main(["run", str(runtime_tensor_bundle), str(seq.path)]) == 2
    assert "a tensor bundle reads tensor files" in capsys.readouterr().err
    assert main(["run", str(runtime_tensor_bundle), str(tfile)]) == 0
    assert "boxes" in capsys.readouterr().out


def test_export_reference_frames_option(checkpoint_for, tmp_path):
    from edgeradar.cli import app
    from typer.testing import CliRunner

    ckpt = checkpoint_for("pointpillars", "align")
    res = CliRunner().invoke(app, ["export", str(ckpt), "--out", str(tmp_path / "b"), "--reference-frames", "2",
                                   "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["reference_frames"] == 2 and any(f.endswith("reference/boxes.json") for f in out["files"])
    assert read_manifest(tmp_path / "b")["reference"]["frames"] == 2
    res = CliRunner().invoke(app, ["export", str(ckpt), "--out", str(tmp_path / "c"), "--reference-frames", "0"])
    assert res.exit_code == 0 and "reference" not in read_manifest(tmp_path / "c")
    assert not (tmp_path / "c" / "reference").exists()


def test_run_output_gets_the_umask_permissions_and_ctrl_c_exits_130(runtime_tensor_bundle, tmp_path, monkeypatch,
                                                                    capsys):
    import os

    import edgeradar_runtime.cli as cli

    tfile = tmp_path / "frame.npy"
    np.save(tfile, np.load(runtime_tensor_bundle / "reference" / "frame_000.npy"))
    old = os.umask(0o022)
    try:
        assert main(["run", str(runtime_tensor_bundle), str(tfile), "--out", str(tmp_path / "b.json")]) == 0
    finally:
        os.umask(old)
    assert (tmp_path / "b.json").stat().st_mode & 0o777 == 0o644
    before = (tmp_path / "b.json").read_text()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "run_inputs", interrupted)
    assert main(["run", str(runtime_tensor_bundle), str(tfile), "--out", str(tmp_path / "b.json"), "--force"]) == 130
    assert "error: interrupted" in capsys.readouterr().err
    assert (tmp_path / "b.json").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.json", "frame.npy"]
