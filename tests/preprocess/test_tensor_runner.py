import json

import numpy as np
import pytest
from typer.testing import CliRunner

from edgeradar.cli import app
from edgeradar.data.kradar import KRadarDataset
from edgeradar.errors import OutputError
from edgeradar.preprocess.tensor_methods import extract_points
from edgeradar.preprocess.tensor_runner import preprocess_tensor_dataset, preprocess_tensor_file

runner = CliRunner()


def test_dataset_mode_writes_one_file_per_frame_and_a_manifest(small_tensor_dataset, tmp_path):
    out = tmp_path / "p3dp"
    manifest = preprocess_tensor_dataset(small_tensor_dataset, out, "p3dp", with_density=True)
    assert manifest["method"] == "p3dp" and manifest["params"]["k_percent"] == 10.0
    assert manifest["columns"] == ["x", "y", "z", "power", "doppler", "density"]
    assert len(manifest["frames"]) == 4
    on_disk = json.loads((out / "manifest.json").read_text())
    assert on_disk["frames"] == manifest["frames"]
    ds = KRadarDataset(small_tensor_dataset)
    frame = ds.sequences[1].frames[0]
    pts = np.load(out / "2" / "tesseract_00001.npy")
    want = extract_points(frame.cube(), ds.axes_for_shape((16, 64, 27, 9)), "p3dp", with_density=True,
                          backend="reference")
    np.testing.assert_allclose(pts[:, :3], want[:, :3], atol=1e-4)
    with pytest.raises(OutputError, match="exists"):
        preprocess_tensor_dataset(small_tensor_dataset, out, "p3dp")


def test_single_file_from_mat_with_axes(small_tensor_dataset, tmp_path):
    summary = preprocess_tensor_file(small_tensor_dataset / "1" / "radar_tesseract" / "tesseract_00002.mat",
                                     tmp_path / "one.npy", "cfar", axes_dir=small_tensor_dataset, reference=True)
    assert np.load(tmp_path / "one.npy").shape == (summary["points"], 5)


def test_single_file_without_axes_needs_full_size_shape(small_tensor_dataset, tmp_path):
    from edgeradar.errors import FormatError

    with pytest.raises(FormatError, match="not K-Radar's"):
        preprocess_tensor_file(small_tensor_dataset / "1" / "rdr_polar_3d" / "polar3d_00001.npy",
                               tmp_path / "x.npy", "p3dp")


def test_cli_dataset_and_flags(small_tensor_dataset, tmp_path):
    res = runner.invoke(app, ["preprocess", "tensor", str(small_tensor_dataset), "--method", "percentile",
                              "--percent", "2", "--out", str(tmp_path / "pc"), "--json", "--reference"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["params"] == {"percent": 2.0}
    res = runner.invoke(app, ["preprocess", "tensor", str(small_tensor_dataset), "--method", "cfar",
                              "--guard", "1,1,1", "--train", "2,2,2", "--pfa", "0.01", "--out", str(tmp_path / "cf")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["preprocess", "tensor", "--help"])
    assert "--k-percent" in res.output and "--with-density" in res.output


def test_cli_flag_of_another_method_is_refused(small_tensor_dataset, tmp_path):
    from ..faults.cli_helpers import run_cli

    proc = run_cli("preprocess", "tensor", small_tensor_dataset, "--method", "p3dp", "--pfa", "0.1",
                   "--out", tmp_path / "x")
    assert proc.returncode == 2
    assert "--pfa applies to --method cfar, not p3dp" in proc.stderr
