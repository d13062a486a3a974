"""The C runtime (runtime/include/edgeradar.h): the Python runtime's boxes to 1e-4, the example
program, threads, every bad-input class, sha256 and manifest reading, and valgrind."""

from __future__ import annotations

import concurrent.futures
import hashlib
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import edgeradar_runtime
from edgeradar_runtime import BundleError, Pipeline, RuntimeInputError, clib
from edgeradar_runtime.clib import CPipeline
from edgeradar_runtime.example_program import run_program, write_tensor_frames

from .helpers import HERE, RUNTIME, compile_c, write_point_frames
from ..runtime.bundle_edits import edit_manifest as _edit_manifest

TOLERANCE = 1e-4
CODES = {name: code for code, name in clib.ER_CODES.items()}


def assert_same_detections(c, py):
    """C and Python detections of one frame agree to 1e-4, box for box (there are boxes)."""
    assert len(py) > 0, "the test bundle must produce boxes"
    assert len(c) == len(py)
    np.testing.assert_allclose(c.boxes, py.boxes, atol=TOLERANCE, rtol=0)
    np.testing.assert_allclose(c.velocities, py.velocities, atol=TOLERANCE, rtol=0)
    np.testing.assert_allclose(c.scores, py.scores, atol=TOLERANCE, rtol=0)
    assert (c.dropped_points, c.dropped_pillars) == (py.dropped_points, py.dropped_pillars)


def test_version_is_the_runtime_package_version(c_build):
    assert clib.version() == edgeradar_runtime.__version__


def test_tensor_boxes_match_python(c_build, tensor_bundle, tensor_frames):
    py = Pipeline(tensor_bundle)
    with CPipeline(tensor_bundle) as c:
        for frame in tensor_frames:
            assert_same_detections(c.detect_tensor(frame), py.detect_tensor(frame))
            assert set(c.stage_ms) == {"preprocess", "detector", "postprocess"}
            assert all(v >= 0 for v in c.stage_ms.values())


def test_point_boxes_match_python_over_a_sequence_with_the_history_in_c(c_build, point_bundle, point_frames):
    py = Pipeline(point_bundle)
    with CPipeline(point_bundle) as c:
        assert len(point_frames) > py.manifest["preprocess"]["frames"]  # the history fills and rolls over
        for frame in point_frames:
            assert_same_detections(c.push(*frame), py.push(*frame))
        c.reset()
        py.reset()
        for frame in point_frames[:2]:
            assert_same_detections(c.push(*frame), py.push(*frame))


def test_history_changes_the_boxes(c_build, point_bundle, point_frames):
    """The C history is used: the last frame alone gives other boxes than after its predecessors."""
    with CPipeline(point_bundle) as c:
        for frame in point_frames:
            with_history = c.push(*frame)
        c.reset()
        alone = c.push(*point_frames[-1])
    assert len(with_history) and len(alone)
    assert len(alone) != len(with_history) or not np.allclose(alone.boxes, with_history.boxes)


def _run_example(c_build, tmp_path, bundle, frames_file):
    exe = compile_c(RUNTIME / "examples" / "er_detect.c", tmp_path / "er_detect", c_build)
    return run_program(bundle, frames_file, program=exe)


def _assert_rows_match(rows, det):
    assert len(det) > 0 and rows.shape == (len(det), 11)
    np.testing.assert_allclose(rows[:, :7], det.boxes, atol=TOLERANCE, rtol=0)
    np.testing.assert_allclose(rows[:, 7:9], det.velocities, atol=TOLERANCE, rtol=0)
    np.testing.assert_allclose(rows[:, 9], det.scores, atol=TOLERANCE, rtol=0)
    assert np.all(rows[:, 10] == 0)


def test_example_program_gives_pythons_boxes_on_tensor_frames(c_build, tmp_path, tensor_bundle, tensor_frames):
    frames_file = write_tensor_frames(tmp_path / "frames.npy", tensor_frames)
    got = _run_example(c_build, tmp_path, tensor_bundle, frames_file)
    py = Pipeline(tensor_bundle)
    assert len(got) == len(tensor_frames)
    for rows, frame in zip(got, tensor_frames):
        _assert_rows_match(rows, py.detect_tensor(frame))


def test_example_program_gives_pythons_boxes_on_a_point_sequence(c_build, tmp_path, point_bundle, point_frames):
    # the whole sequence, a reset, then its first two frames again
    path = write_point_frames(tmp_path / "frames.txt", point_frames + point_frames[:2], len(point_frames) - 1)
    got = _run_example(c_build, tmp_path, point_bundle, path)
    py = Pipeline(point_bundle)
    want = [py.push(*f) for f in point_frames]
    py.reset()
    want += [py.push(*f) for f in point_frames[:2]]
    assert len(got) == len(want)
    for rows, det in zip(got, want):
        _assert_rows_match(rows, det)


def _release_layout(c_build: Path, root: Path) -> Path:
    """An onnxruntime release as vehicle toolchains hold one (include/, lib/ with the SONAME link),
    made of the headers and library the default build found."""
    (root / "include").mkdir(parents=True)
    for header in (c_build / "ort" / "include").glob("*.h"):
        shutil.copy(header, root / "include")
    (root / "lib").mkdir()
    (root / "lib" / "libonnxruntime.so.1").symlink_to((c_build / "libonnxruntime.so.1").resolve())
    (root / "lib" / "libonnxruntime.so").symlink_to("libonnxruntime.so.1")
    return root


def test_onnxruntime_root_build_links_the_release_and_gives_pythons_boxes(c_build, tmp_path, point_bundle,
                                                                          point_frames):
    release, build = _release_layout(c_build, tmp_path / "onnxruntime-release"), tmp_path / "build"
    proc = subprocess.run(["make", "-C", str(RUNTIME), "CC=gcc", f"BUILD={build}", f"ONNXRUNTIME_ROOT={release}"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert not (build / "ort").exists()   # no header fetch on this route
    ldd = subprocess.run(["ldd", str(build / "libedgeradar.so")], capture_output=True, text=True).stdout
    assert f"libonnxruntime.so.1 => {release / 'lib' / 'libonnxruntime.so.1'}" in ldd, ldd
    frames = write_point_frames(tmp_path / "frames.txt", point_frames)
    got = run_program(point_bundle, frames, program=build / "er_detect")
    py = Pipeline(point_bundle)
    assert len(got) == len(point_frames)
    for rows, frame in zip(got, point_frames):
        _assert_rows_match(rows, py.push(*frame))


def test_onnxruntime_root_without_headers_is_one_clear_error(tmp_path):
    proc = subprocess.run(["make", "-C", str(RUNTIME), f"BUILD={tmp_path / 'build'}",
                           f"ONNXRUNTIME_ROOT={tmp_path}"], capture_output=True, text=True)
    assert proc.returncode != 0
    assert f"ONNXRUNTIME_ROOT={tmp_path} holds no include/onnxruntime_c_api.h" in proc.stderr


def test_example_program_reports_bad_input_and_exits_2(c_build, tmp_path, point_bundle):
    exe = compile_c(RUNTIME / "examples" / "er_detect.c", tmp_path / "er_detect", c_build)
    (tmp_path / "bad.txt").write_text("frame 1.0 1\n" + " ".join(["1"] * 16) + "\nnan 0 0 0 0\n")
    proc = subprocess.run([str(exe), str(point_bundle), str(tmp_path / "bad.txt")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: er_pipeline_run_points: ") and "NaN/Inf" in proc.stderr


def test_many_pipelines_in_many_threads_give_the_same_boxes(c_build, point_bundle, tensor_bundle, point_frames,
                                                           tensor_frames):
    def points_run():
        with CPipeline(point_bundle, threads=1) as c:
            return [np.column_stack([d.boxes, d.velocities, d.scores]) for d in (c.push(*f) for f in point_frames)]

    def tensor_run():
        with CPipeline(tensor_bundle, threads=1) as c:
            return [np.column_stack([d.boxes, d.velocities, d.scores]) for d in map(c.detect_tensor, tensor_frames)]

    want_points, want_tensor = points_run(), tensor_run()
    assert all(len(b) for b in want_points + want_tensor)
    with concurrent.futures.ThreadPoolExecutor(max_workers=6) as pool:  # ctypes releases the GIL: C runs at once
        jobs = [pool.submit(points_run) for _ in range(4)] + [pool.submit(tensor_run) for _ in range(2)]
        results = [j.result() for j in jobs]
    for got in results[:4]:
        assert all(np.array_equal(g, w) for g, w in zip(got, want_points))
    for got in results[4:]:
        assert all(np.array_equal(g, w) for g, w in zip(got, want_tensor))


# ------------------------------------------------------------------------------------- bad input

def _bundle_copy(src, dst):
    shutil.copytree(src, dst)
    return dst


def _rehash(bundle, name):
    digest = hashlib.sha256((bundle / name).read_bytes()).hexdigest()
    return _edit_manifest(bundle, lambda m: m["files"][name].update(sha256=digest))


@pytest.fixture()
def bad_bundles(tensor_bundle, tmp_path):
    """(bundle, code, message fragment) for each way a bundle can be wrong."""
    def copy(name):
        return _bundle_copy(tensor_bundle, tmp_path / name)

    empty = tmp_path / "empty"
    empty.mkdir()
    no_model = copy("no_model")
    (no_model / "model.onnx").unlink()
    tampered = copy("tampered")
    with open(tampered / "model.onnx", "ab") as fh:
        fh.write(b"tampered")
    not_json = copy("not_json")
    (not_json / "manifest.json").write_text('{"format": "edgeradar-bundle",\n "format_version": 1,,}')
    garbage_graph = copy("garbage_graph")
    (garbage_graph / "model.onnx").write_bytes(b"not an onnx graph")
    _rehash(garbage_graph, "model.onnx")
    return [
        (tmp_path / "missing", "ER_EBUNDLE", "no manifest.json (not an edgeradar bundle?)"),
        (empty, "ER_EBUNDLE", "no manifest.json"),
        (not_json, "ER_EBUNDLE", "not valid JSON (expected a member name at line 2)"),
        (no_model, "ER_EBUNDLE", "model.onnx: missing from the bundle"),
        (tampered, "ER_EHASH", "model.onnx: sha256 does not match the manifest"),
        (_edit_manifest(copy("v7"), lambda m: m.update(format_version=7)), "ER_EVERSION",
         "bundle format version 7; this runtime reads 1"),
        (_edit_manifest(copy("other_format"), lambda m: m.update(format="other")), "ER_EVERSION",
         "format other; expected 'edgeradar-bundle'"),
        (_edit_manifest(copy("three_bins"), lambda m: m["box_coding"].update(dir_bins=3)), "ER_EVERSION",
         "3 direction bins"),
        (_edit_manifest(copy("no_threshold"), lambda m: m["postprocess"].pop("score_threshold")), "ER_EBUNDLE",
         "postprocess.score_threshold missing or not a finite number"),
        (garbage_graph, "ER_EORT", "model.onnx: cannot load the graph: onnxruntime:"),
    ]


def _error_paths(c_build, tmp_path, tensor_bundle, point_bundle, tensor_frames, bad, valgrind=()):
    exe = compile_c(HERE / "error_paths.c", tmp_path / "error_paths", c_build)
    tensor_frames[0].tofile(tmp_path / "tensor.bin")
    shape = ",".join(map(str, tensor_frames[0].shape))
    cmd = [*valgrind, str(exe), str(tensor_bundle), str(tmp_path / "tensor.bin"), shape, str(point_bundle),
           *[str(b) for b, _, _ in bad]]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-4000:]
    cases = {}
    for line in proc.stdout.splitlines():
        name, rc, count, message = line.split(" ", 3)
        cases[name] = (int(rc), int(count), message)
    return cases, proc


# case: (code, message fragment); every class the issue names, NULL pointers of every argument
EXPECTED = {
    "open_null_out": ("ER_EARG", "out is NULL"),
    "open_null_dir": ("ER_EARG", "bundle_dir is NULL"),
    "open_negative_threads": ("ER_EARG", "intra_op_threads is -1"),
    "open_unknown_provider": ("ER_EARG", "providers: NoSuchExecutionProvider not in this onnxruntime build"),
    "tensor_null_pipeline": ("ER_EARG", "p is NULL"),
    "tensor_null_count": ("ER_EARG", "count is NULL"),
    "tensor_null_boxes": ("ER_EARG", "boxes is NULL with capacity"),
    "tensor_null_data": ("ER_EARG", "data is NULL"),
    "tensor_null_shape": ("ER_EARG", "shape is NULL"),
    "tensor_ndim_3": ("ER_ESHAPE", "(3 axes); this bundle reads (16, 64, 27, 9) (doppler, range, azimuth, elevation)"),
    "tensor_wrong_shape": ("ER_ESHAPE", "tensor has shape (16, 63, 27, 9) (4 axes); this bundle reads"),
    "tensor_nan": ("ER_EVALUE", "tensor holds NaN/Inf or negative power"),
    "tensor_negative_power": ("ER_EVALUE", "tensor holds NaN/Inf or negative power"),
    "tensor_on_point_bundle": ("ER_EKIND", "a point bundle; use er_pipeline_run_points"),
    "points_on_tensor_bundle": ("ER_EKIND", "a tensor bundle; use er_pipeline_run_tensor"),
    "tensor_capacity_0": ("ER_ETRUNC", "boxes for a capacity of 0"),
    "tensor_capacity_1": ("ER_ETRUNC", "boxes for a capacity of 1"),
    "last_run_null": ("ER_EARG", "p is NULL"),
    "last_run_null_stats": ("ER_EARG", "stats is NULL"),
    "points_null_pose": ("ER_EARG", "pose is NULL"),
    "points_null_points": ("ER_EARG", "points is NULL"),
    "points_4_features": ("ER_ESHAPE", "points have shape (200, 4); expected (N, 5) x, y, z, rcs, v_r"),
    "points_nan": ("ER_EVALUE", "1 point(s) with NaN/Inf (first at point 7)"),
    "pose_not_finite": ("ER_EVALUE", "pose holds NaN/Inf (entry 3 is inf); expected a finite 4x4 matrix"),
    "pose_not_rigid": ("ER_EVALUE", "pose is not rigid"),
    "timestamp_nan": ("ER_EVALUE", "timestamp is nan; expected a finite time in seconds"),
    "points_too_many": ("ER_ETOOMANY", "2048 points; the graph holds at most 1024 per frame"),
    "timestamp_backwards": ("ER_EORDER", "timestamp 0.500000 s is not after the last frame's 1.000000 s"),
    "timestamp_repeated": ("ER_EORDER", "timestamp 1.000000 s is not after the last frame's 1.000000 s"),
    "points_capacity_0": ("ER_ETRUNC", "boxes for a capacity of 0"),
}


def test_every_bad_input_class_returns_its_code_and_a_readable_message(c_build, tmp_path, tensor_bundle,
                                                                       point_bundle, tensor_frames, bad_bundles):
    cases, _ = _error_paths(c_build, tmp_path, tensor_bundle, point_bundle, tensor_frames, bad_bundles)
    for name, (code, fragment) in EXPECTED.items():
        rc, _, message = cases[name]
        assert rc == CODES[code] and fragment in message, (name, rc, message)
    for i, (_, code, fragment) in enumerate(bad_bundles):
        rc, _, message = cases[f"open_bad_{i}"]
        assert rc == CODES[code] and fragment in message, (i, rc, message)
        assert f"open_bad_{i}_out_not_null" not in cases
    assert all(code < 0 for code in CODES.values())
    # a provider this onnxruntime build lacks is refused by name; one it has opens
    rc, _, message = cases["open_cuda_provider"]
    assert rc == 0 or (rc == CODES["ER_EARG"] and "CUDAExecutionProvider not in this onnxruntime build" in message), \
        message
    # successes leave no message; truncation fills what fits and reports the total
    total = cases["tensor_ok"][1]
    assert cases["tensor_ok"][0] == 0 and total > 1
    assert cases["tensor_error_after_success_is_empty"][0] == 1
    assert cases["tensor_capacity_0"][1] == total and cases["tensor_capacity_1"][1] == total
    assert cases["tensor_capacity_1_first_box_kept"][0] == 1
    assert f"{total} boxes for a capacity of 1" in cases["tensor_capacity_1"][2]
    # after every refusal the pipelines still run, and refused frames left the history untouched
    assert cases["tensor_after_errors"][:2] == (0, total) and cases["tensor_after_errors_same"][0] == 1
    assert cases["points_first"][0] == 0 and cases["points_second"][0] == 0 and cases["points_second"][1] > 0
    assert cases["history_unchanged_by_refused_frames"][0] == 1
    assert cases["points_after_reset"][0] == 0
    assert cases["open_null_dir_sets_out_null"][0] == 1
    assert cases["null_close_and_reset"][0] == 1 and cases["max_boxes_null"][0] == 1


SAME_TREATMENT = {
    # case: (call on a pipeline, error class, fragment both messages share)
    "wrong tensor shape": ("tensor", lambda p, t, f: p.detect_tensor(t[0][:, :10]), RuntimeInputError,
                           "this bundle reads"),
    "NaN tensor": ("tensor", lambda p, t, f: p.detect_tensor(np.where(np.arange(t[0].size).reshape(t[0].shape) == 5,
                                                                       np.nan, t[0])), RuntimeInputError, "NaN/Inf"),
    "points on a tensor bundle": ("tensor", lambda p, t, f: p.push(*f[0]), RuntimeInputError, "a tensor bundle"),
    "tensor on a point bundle": ("points", lambda p, t, f: p.detect_tensor(t[0]), RuntimeInputError,
                                 "a point bundle"),
    "NaN points": ("points", lambda p, t, f: p.push(np.full((3, 5), np.nan), f[0][1], f[0][2]), RuntimeInputError,
                   "3 point(s) with NaN/Inf (first at point 0)"),
    "4 columns": ("points", lambda p, t, f: p.push(f[0][0][:, :4], f[0][1], f[0][2]), RuntimeInputError,
                  "expected (N, 5) x, y, z, rcs, v_r"),
    "pose not finite": ("points", lambda p, t, f: p.push(f[0][0], np.full((4, 4), np.inf), f[0][2]),
                        RuntimeInputError, "pose holds NaN/Inf"),
    "pose not rigid": ("points", lambda p, t, f: p.push(f[0][0], 2 * np.eye(4), f[0][2]), RuntimeInputError,
                       "pose is not rigid"),
    "timestamp NaN": ("points", lambda p, t, f: p.push(f[0][0], f[0][1], float("nan")), RuntimeInputError,
                      "timestamp is nan; expected a finite time in seconds"),
    "pose of another shape": ("points", lambda p, t, f: p.push(f[0][0], np.eye(3), f[0][2]), RuntimeInputError,
                              "pose has shape (3, 3); expected a 4x4 sensor-to-world matrix"),
    "complex points": ("points", lambda p, t, f: p.push(f[0][0].astype(complex), f[0][1], f[0][2]),
                       RuntimeInputError, "expected real numbers"),
    "points of 3 axes": ("points", lambda p, t, f: p.push(f[0][0][None], f[0][1], f[0][2]), RuntimeInputError,
                         "expected (N, 5) x, y, z, rcs, v_r"),
    "too many points": ("points", lambda p, t, f: p.push(np.zeros((1025, 5)), f[0][1], f[0][2]), RuntimeInputError,
                        "the graph holds at most 1024 per frame"),
    "timestamps backwards": ("points", lambda p, t, f: [p.push(*f[1]), p.push(*f[0])], RuntimeInputError,
                             "(timestamps out of order)"),
}


@pytest.mark.parametrize("case", sorted(SAME_TREATMENT))
def test_bad_input_gets_the_python_runtimes_treatment(c_build, tensor_bundle, point_bundle, tensor_frames,
                                                      point_frames, case):
    kind, call, error, fragment = SAME_TREATMENT[case]
    bundle = tensor_bundle if kind == "tensor" else point_bundle
    c = CPipeline(bundle)
    for pipe in (Pipeline(bundle), c):
        with pytest.raises(error, match=None) as info:
            call(pipe, tensor_frames, point_frames)
        assert fragment in str(info.value), (type(pipe).__name__, str(info.value))
    c.reset()  # still usable after the refusal
    det = c.detect_tensor(tensor_frames[0]) if kind == "tensor" else c.push(*point_frames[0])
    assert len(det) > 0
    c.close()


def test_closed_pipeline_is_refused_like_pythons(c_build, point_bundle, point_frames):
    for pipe in (Pipeline(point_bundle), CPipeline(point_bundle)):
        pipe.close()
        pipe.close()  # idempotent
        with pytest.raises(RuntimeInputError, match="push on a closed"):
            pipe.push(*point_frames[0])


def test_providers_and_threads_resolve_as_in_python(c_build, tensor_bundle, monkeypatch):
    """Short names, EDGERADAR_PROVIDERS / EDGERADAR_THREADS and refusals: the C library reads what Python reads."""
    from edgeradar_runtime.providers import PROVIDERS_ENV, SHORT_NAMES, THREADS_ENV

    import onnxruntime

    have = set(onnxruntime.get_available_providers())
    for short, full in SHORT_NAMES.items():
        if full in have:
            CPipeline(tensor_bundle, providers=[short]).close()
        else:
            with pytest.raises(RuntimeInputError, match=f"providers: {full} not in this onnxruntime build"):
                CPipeline(tensor_bundle, providers=[short])
            with pytest.raises(RuntimeInputError, match=f"{full} not in this onnxruntime build"):
                Pipeline(tensor_bundle, providers=[short])
    missing = next(full for full in SHORT_NAMES.values() if full not in have)
    monkeypatch.setenv(PROVIDERS_ENV, f"{missing},cpu")
    with pytest.raises(RuntimeInputError, match=f"{PROVIDERS_ENV}: {missing} not in this onnxruntime build"):
        CPipeline(tensor_bundle)
    CPipeline(tensor_bundle, providers=["CPUExecutionProvider"]).close()  # an explicit list wins over the variable
    monkeypatch.setenv(PROVIDERS_ENV, "cpu")
    monkeypatch.setenv(THREADS_ENV, "two")
    with pytest.raises(RuntimeInputError, match=f"{THREADS_ENV}: 'two' is not a positive integer"):
        CPipeline(tensor_bundle)
    monkeypatch.setenv(THREADS_ENV, "1")
    CPipeline(tensor_bundle).close()


def test_bundle_errors_raise_the_python_runtimes_errors(c_build, bad_bundles):
    for bundle, _, fragment in bad_bundles:
        with pytest.raises(BundleError) as info:
            CPipeline(bundle)
        assert fragment in str(info.value)
        with pytest.raises(BundleError):   # the Python runtime refuses every one of them too
            Pipeline(bundle)


def test_every_listed_file_is_hashed_whatever_its_length(c_build, tensor_bundle, tmp_path):
    """SHA-256 padding edges (55, 56, 63, 64, 65 bytes) and a file longer than the 1 MiB read chunk."""
    bundle = _bundle_copy(tensor_bundle, tmp_path / "extra")
    rng = np.random.default_rng(0)
    sizes = [0, 1, 55, 56, 63, 64, 65, 119, 120, (1 << 20) + 3]
    for n in sizes:
        (bundle / f"extra_{n}.bin").write_bytes(rng.integers(0, 256, n, dtype=np.uint8).tobytes())
        _edit_manifest(bundle, lambda m: m["files"].update(
            {f"extra_{n}.bin": {"sha256": hashlib.sha256((bundle / f"extra_{n}.bin").read_bytes()).hexdigest(),
                                "bytes": n}}))
    CPipeline(bundle).close()
    for n in sizes[1:]:
        path = bundle / f"extra_{n}.bin"
        data = bytearray(path.read_bytes())
        data[-1] ^= 1
        path.write_bytes(bytes(data))
        with pytest.raises(BundleError, match=f"extra_{n}.bin: sha256 does not match the manifest"):
            CPipeline(bundle)
        data[-1] ^= 1
        path.write_bytes(bytes(data))


def test_manifest_read_as_pythons_json_writes_it(c_build, tensor_bundle, tensor_frames, tmp_path):
    """NaN, escapes, non-ASCII text and deep nesting elsewhere in the manifest do not disturb the C reader."""
    bundle = _bundle_copy(tensor_bundle, tmp_path / "json")
    _edit_manifest(bundle, lambda m: m["training"].update(
        note="Stra\u00dfe \"quoted\" \\ tab\t \U0001F697", loss=float("nan"), best=float("inf"),
        nested=[[[{"a": [1e-300, -0.0, 12345678901234567890]}]]], flag=False, nothing=None))
    assert "NaN" in (bundle / "manifest.json").read_text()
    with CPipeline(bundle) as c:
        assert_same_detections(c.detect_tensor(tensor_frames[0]), Pipeline(tensor_bundle).detect_tensor(tensor_frames[0]))


# ------------------------------------------------------------------------------------- valgrind

VALGRIND_FLAGS = ["--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect,possible",
                  f"--suppressions={HERE / 'onnxruntime.supp'}"]


def _valgrind():
    exe = shutil.which("valgrind")
    if exe is None:
        pytest.skip("valgrind not on PATH")
    return [exe, *VALGRIND_FLAGS]


def _assert_clean(stderr: str):
    assert "ERROR SUMMARY: 0 errors" in stderr, stderr[-4000:]
    assert "definitely lost: 0 bytes" in stderr or "no leaks are possible" in stderr, stderr[-4000:]


@pytest.mark.slow
def test_valgrind_open_run_close_is_clean(c_build, tmp_path, tensor_bundle, point_bundle, tensor_frames,
                                          point_frames):
    exe = compile_c(RUNTIME / "examples" / "er_detect.c", tmp_path / "er_detect", c_build)
    np.save(tmp_path / "one.npy", tensor_frames[0])
    points = write_point_frames(tmp_path / "one.txt", point_frames[:1])
    for bundle, frames in ((tensor_bundle, tmp_path / "one.npy"), (point_bundle, points)):
        proc = subprocess.run([*_valgrind(), str(exe), str(bundle), str(frames)], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr[-4000:]
        assert "boxes" in proc.stdout
        _assert_clean(proc.stderr)


@pytest.mark.slow
def test_valgrind_every_error_path_is_clean(c_build, tmp_path, tensor_bundle, point_bundle, tensor_frames,
                                            bad_bundles):
    cases, proc = _error_paths(c_build, tmp_path, tensor_bundle, point_bundle, tensor_frames, bad_bundles,
                               valgrind=_valgrind())
    assert set(EXPECTED) <= set(cases)
    _assert_clean(proc.stderr)


def test_readme_c_example_compiles_and_prints_pythons_boxes(c_build, tmp_path, point_bundle):
    readme = (RUNTIME.parent / "README.md").read_text()
    deploy = readme[readme.index("## Deploy"):]
    source = deploy[deploy.index("```c\n") + 5:deploy.index("\n```", deploy.index("```c\n"))]
    (tmp_path / "app.c").write_text(source + "\n")
    exe = compile_c(tmp_path / "app.c", tmp_path / "app", c_build)
    proc = subprocess.run([str(exe), str(point_bundle)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    points = np.array([[12.0, -1.5, 0.4, 8.0, 3.1], [12.3, -1.2, 0.6, 6.5, 3.0], [30.0, 4.0, 1.0, 2.0, -0.5]],
                      dtype=np.float32)
    det = Pipeline(point_bundle).push(points, np.eye(4), 0.1)
    rows = [line.split() for line in proc.stdout.splitlines()]
    assert len(det) > 0 and len(rows) == len(det)
    assert all(r[0::2] == ["x", "y", "yaw", "score"] for r in rows)
    got = np.array([[float(v) for v in r[1::2]] for r in rows])
    want = np.column_stack([det.boxes[:, 0], det.boxes[:, 1], det.boxes[:, 6], det.scores])
    np.testing.assert_allclose(got, want, atol=0.0051, rtol=0)  # printed to 2 and 3 decimals
