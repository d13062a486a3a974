"""preprocess tensor over workers: the one-process bytes, resumable, failed frames named with the others written."""

import json
import os

import numpy as np
import pytest

from edgeradar.errors import OutputError
from edgeradar.scale import ItemsFailedError, ScaleOptions
from edgeradar.preprocess.tensor_methods import method_config
from edgeradar.preprocess.tensor_runner import preprocess_tensor_dataset

ENGINE_FIELDS = {"engine", "workers"}


def _frame_bytes(out):
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*.npy"))}


@pytest.fixture(scope="module")
def one_process(small_tensor_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("scale") / "inline"
    manifest = preprocess_tensor_dataset(small_tensor_dataset, out, "p3dp", with_density=True)
    return out, manifest


def test_a_local_pool_writes_the_bytes_of_a_one_process_run(small_tensor_dataset, one_process, tmp_path):
    inline_out, inline_manifest = one_process
    out = tmp_path / "pool"
    manifest = preprocess_tensor_dataset(small_tensor_dataset, out, "p3dp", with_density=True,
                                         scale=ScaleOptions(workers=2))
    assert len(_frame_bytes(out)) == 4 and _frame_bytes(out) == _frame_bytes(inline_out)
    assert (manifest["engine"], manifest["workers"]) == ("local", 2)
    assert (inline_manifest["engine"], inline_manifest["workers"]) == ("inline", 1)
    on_disk = json.loads((out / "manifest.json").read_text())
    inline_disk = json.loads((inline_out / "manifest.json").read_text())
    assert {k for k in on_disk if on_disk[k] != inline_disk[k]} == ENGINE_FIELDS  # the manifest differs only there
    assert [f["file"] for f in on_disk["frames"]] == sorted(f["file"] for f in on_disk["frames"])  # input order


def test_a_rerun_skips_finished_frames_and_redoes_a_changed_or_corrupt_one(small_tensor_dataset, tmp_path):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(small_tensor_dataset, data)
    out = tmp_path / "out"
    first = preprocess_tensor_dataset(data, out, "p3dp")
    with pytest.raises(OutputError, match="exists; choose another --out, pass --resume"):
        preprocess_tensor_dataset(data, out, "p3dp")
    same = preprocess_tensor_dataset(data, out, "p3dp", resume=True)
    assert same["resumed_frames"] == 4 and same["frames"] == first["frames"]  # idempotent: nothing redone

    (out / first["frames"][0]["file"]).write_bytes(b"corrupt")  # an output damaged after the run
    cube = data / "2" / "rdr_polar_3d" / "polar3d_00001.npy"  # an input changed after the run
    arr = np.load(cube)
    np.save(cube, arr * 2)
    os.utime(cube, ns=(os.stat(cube).st_atime_ns, os.stat(cube).st_mtime_ns + 10**9))
    again = preprocess_tensor_dataset(data, out, "p3dp", resume=True)
    assert again["resumed_frames"] == 2
    assert again["frames"][0] == first["frames"][0]  # redone, same bytes as before it was damaged
    changed = [f for f in again["frames"] if f["file"] == "2/tesseract_00001.npy"][0]
    assert changed["source_stat"] != [f for f in first["frames"] if f["file"] == changed["file"]][0]["source_stat"]
    assert np.load(out / changed["file"]).shape[0] > 0


def test_resume_refuses_an_output_of_another_configuration(small_tensor_dataset, tmp_path):
    out = tmp_path / "out"
    preprocess_tensor_dataset(small_tensor_dataset, out, "p3dp")
    with pytest.raises(OutputError, match="made with another configuration .* never mixes two"):
        preprocess_tensor_dataset(small_tensor_dataset, out, "p3dp", config=method_config("p3dp", k_percent=5.0), resume=True)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_corrupt_frame_is_named_at_the_end_and_a_rerun_redoes_only_it(small_tensor_dataset, tmp_path, workers):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(small_tensor_dataset, data)
    bad = data / "1" / "rdr_polar_3d" / "polar3d_00002.npy"
    good = bad.read_bytes()
    bad.write_bytes(b"\x93NUMPY not really")
    out = tmp_path / "out"
    with pytest.raises(ItemsFailedError, match=r"1 of 4 frames failed \(the other frames are written in .*partial-"
                                              r".*: .*polar3d_00002.npy: ") as err:
        preprocess_tensor_dataset(data, out, "p3dp", scale=ScaleOptions(workers=workers))
    assert not out.exists()  # incomplete: not renamed into place
    partial = next(tmp_path.glob(".out.partial-*"))
    assert len(list(partial.rglob("*.npy"))) == 3 and err.value.failures[0].name == str(bad)
    bad.write_bytes(good)
    done = preprocess_tensor_dataset(data, out, "p3dp", scale=ScaleOptions(workers=workers))
    assert done["resumed_frames"] == 3 and len(done["frames"]) == 4 and not partial.exists()


def test_another_configuration_never_continues_this_ones_partial_folder(small_tensor_dataset, tmp_path):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(small_tensor_dataset, data)
    (data / "1" / "rdr_polar_3d" / "polar3d_00002.npy").write_bytes(b"broken")
    out = tmp_path / "out"
    with pytest.raises(ItemsFailedError):
        preprocess_tensor_dataset(data, out, "p3dp")
    shutil.copy(small_tensor_dataset / "1" / "rdr_polar_3d" / "polar3d_00002.npy", data / "1" / "rdr_polar_3d")
    other = preprocess_tensor_dataset(data, out, "p3dp", config=method_config("p3dp", keep=30.0))
    assert other["resumed_frames"] == 0 and len(list(tmp_path.glob(".out.partial-*"))) == 1  # the first one's


def test_the_command_takes_workers_and_records_them(small_tensor_dataset, tmp_path):
    from typer.testing import CliRunner

    from edgeradar.cli import app

    out = tmp_path / "cli"
    res = CliRunner().invoke(app, ["preprocess", "tensor", str(small_tensor_dataset), "--out", str(out),
                                   "--workers", "2", "--json"])
    assert res.exit_code == 0, res.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert (manifest["engine"], manifest["workers"], len(manifest["frames"])) == ("local", 2, 4)
    res = CliRunner().invoke(app, ["preprocess", "tensor", str(small_tensor_dataset), "--out", str(out)])
    assert res.exit_code != 0 and "pass --resume to keep its frames" in str(res.exception)


def test_preprocess_points_over_two_workers_writes_the_one_process_bytes(point_dataset, tmp_path):
    from edgeradar.preprocess.points_runner import preprocess_points_dataset

    one = preprocess_points_dataset(point_dataset, tmp_path / "one", "mfkde")
    two = preprocess_points_dataset(point_dataset, tmp_path / "two", "mfkde", scale=ScaleOptions(workers=2))
    assert len(_frame_bytes(tmp_path / "one")) == 16
    assert _frame_bytes(tmp_path / "one") == _frame_bytes(tmp_path / "two") and one["frames"] == two["frames"]
    assert [f["frames_aligned"] for f in two["frames"][:6]] == [1, 2, 3, 4, 5, 5]
    again = preprocess_points_dataset(point_dataset, tmp_path / "two", "mfkde", resume=True)
    assert again["resumed_frames"] == 16
