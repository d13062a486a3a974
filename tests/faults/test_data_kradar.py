"""K-Radar readers under bad and real-world input: non-real dtypes, missing calibration, released cube scale.

Before: a complex cube lost its imaginary part silently (numpy's cast), a missing
``info_calib/calib_radar_lidar.txt`` silently used K-Radar's constant offsets, and K-Radar's
released ``rdr_polar_3d`` cubes (power / 1e13, Doppler bin 0 dropped) were read as they are,
130 dB away from the power the deployed graph computes from a raw tensor.
"""

import shutil

import numpy as np
import pytest
import scipy.io

from edgeradar.data.kradar import DEFAULT_CALIB, KRadarDataset, read_polar_cube, read_tesseract
from edgeradar.errors import FormatError, InputError
from edgeradar.preprocess.tensor_input import frame_input
from edgeradar.preprocess.tensor_methods import extract_points, tensor_module
from edgeradar.preprocess.tensor_runner import load_tensor_file, preprocess_tensor_dataset

from ..preprocess.helpers import simulated_tensor


def _one_line(exc) -> str:
    assert "\n" not in str(exc.value)
    return str(exc.value)


@pytest.mark.parametrize("dtype", [np.complex64, np.complex128, np.bool_])
def test_non_real_cube_file_is_an_error_naming_it(tmp_path, dtype):
    path = tmp_path / "rdr_polar_3d" / "polar3d_00001.npy"
    path.parent.mkdir()
    np.save(path, np.ones((2, 4, 3, 2), dtype=dtype))
    for read in (read_polar_cube, load_tensor_file):
        with pytest.raises(FormatError, match=rf"{path.name}: holds {np.dtype(dtype).name} \(\w+\) values; expected real") as exc:
            read(path)
        assert str(path) in _one_line(exc)


def test_non_real_tensor_files_are_errors_naming_them(tmp_path):
    mat = tmp_path / "tesseract_00001.mat"
    scipy.io.savemat(mat, {"arrDREA": np.ones((4, 5, 3, 2), dtype=np.complex64)})
    with pytest.raises(FormatError, match=r"tesseract_00001\.mat: holds complex64 \(complex\) values"):
        read_tesseract(mat)
    npy = tmp_path / "drae.npy"
    np.save(npy, np.array([["a"] * 3] * 2))
    with pytest.raises(FormatError, match=r"drae\.npy: holds <U1 \(text\) values"):
        load_tensor_file(npy)


@pytest.mark.parametrize("backend", ["torch", "reference"])
def test_non_real_array_is_an_input_error(backend):
    drae, axes, _ = simulated_tensor(1)
    with pytest.raises(InputError, match=r"p3dp: array of complex64 \(complex\) values") as exc:
        extract_points(drae.astype(np.complex64), axes, "p3dp", backend=backend)
    _one_line(exc)


def test_missing_calibration_is_an_error_naming_the_file(small_tensor_dataset, tmp_path):
    root = tmp_path / "kradar"
    shutil.copytree(small_tensor_dataset, root)
    calib = root / "1" / "info_calib" / "calib_radar_lidar.txt"
    with_file = KRadarDataset(root).sequences[0].frames[0].label.boxes()
    calib.unlink()
    with pytest.raises(FormatError, match=r"calib_radar_lidar\.txt: calibration file not found.*--calib-default") as exc:
        KRadarDataset(root).sequences[0].frames[0].label
    assert str(calib) in _one_line(exc)
    assumed = KRadarDataset(root, calib_default=True).sequences[0].frames[0].label.boxes()
    assert len(assumed) == len(with_file) > 0
    assert KRadarDataset(root, calib_default=True).sequences[0].calib == DEFAULT_CALIB


def _released_cube(drae: np.ndarray, doppler_mps: np.ndarray) -> np.ndarray:
    """K-Radar's save_polar_3d (kradar.md 1.2 (b)): bin 0 dropped, / 1e13, float64."""
    t = drae[1:].astype(np.float64) / 1e13
    power = t.mean(axis=0)
    total = t.sum(axis=0)
    doppler = np.einsum("d,drae->rae", doppler_mps[1:], t) / np.where(total > 0, total, 1)
    return np.stack([power, doppler])


@pytest.fixture()
def released_layout(small_tensor_dataset, tmp_path):
    """The small dataset with K-Radar's released cubes in <root>/rdr_polar_3d/<seq>/ instead of edgeradar's."""
    root = tmp_path / "released"
    shutil.copytree(small_tensor_dataset, root)
    ds = KRadarDataset(root)
    for frame in ds.frames():
        drae = frame.tensor()
        out = root / "rdr_polar_3d" / frame.sequence.name / f"polar3d_{frame.rdr_idx}.npy"
        out.parent.mkdir(parents=True, exist_ok=True)
        np.save(out, _released_cube(drae, ds.axes_for_shape(drae.shape).doppler_mps))
    for seq in ds.sequences:
        shutil.rmtree(seq.path / "rdr_polar_3d")
    return root


def test_released_cube_is_read_in_the_tensor_scale(released_layout):
    ds = KRadarDataset(released_layout)
    frame = ds.frames()[0]
    inp = frame_input(ds, frame)
    assert inp.kind == "cube" and frame.cube_path.parent.parent.name == "rdr_polar_3d"
    from edgeradar.preprocess.doppler import doppler_reduce

    full = doppler_reduce(frame.tensor(), inp.axes.doppler_mps)[0]
    ratio_db = 10 * np.log10(np.median(inp.cube[0] / full))
    assert abs(ratio_db) < 0.3, f"released cube power {ratio_db:.1f} dB from the tensor's"


def test_a_float64_cube_in_edgeradars_layout_is_refused(small_tensor_dataset, tmp_path):
    root = tmp_path / "mixed"
    shutil.copytree(small_tensor_dataset, root)
    path = KRadarDataset(root).frames()[0].cube_path
    np.save(path, np.load(path).astype(np.float64))
    with pytest.raises(FormatError, match="a float64 cube outside K-Radar's release layout"):
        KRadarDataset(root).frames()[0].cube()


@pytest.mark.parametrize("method", ["p3dp", "percentile"])
def test_train_on_released_cubes_deploy_on_raw_tensors(released_layout, tmp_path, method):
    """Training preprocesses the released cubes; the deployed graph reads the raw tensor: same points, same power."""
    manifest = preprocess_tensor_dataset(released_layout, tmp_path / "pre", method)
    ds = KRadarDataset(released_layout)
    for frame, entry in zip(ds.frames(), manifest["frames"]):
        trained_on = np.load(tmp_path / "pre" / entry["file"])
        drae = frame.tensor()
        axes = ds.axes_for_shape(drae.shape)
        import torch

        with torch.inference_mode():
            deployed, invalid = tensor_module(axes, method, input_kind="tensor")(torch.from_numpy(drae))
        deployed = deployed.numpy()
        assert int(invalid) == 0 and len(deployed) == len(trained_on) > 0
        same = {tuple(p) for p in np.round(trained_on[:, :3], 3)} & {tuple(p) for p in np.round(deployed[:, :3], 3)}
        assert len(same) >= 0.9 * len(deployed), f"{len(same)} of {len(deployed)} cells shared"
        gap_db = abs(10 * np.log10(np.median(trained_on[:, 3]) / np.median(deployed[:, 3])))
        assert gap_db < 0.3, f"power feature {gap_db:.1f} dB apart"


def test_cli_names_the_complex_cube_in_one_error_line(tmp_path):
    from .cli_helpers import run_cli

    path = tmp_path / "c.npy"
    np.save(path, np.ones((2, 256, 107, 37), dtype=np.complex64))
    proc = run_cli("preprocess", "tensor", path, "--out", tmp_path / "out.npy")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"error: {path}: holds complex64 (complex) values; expected real "
                                                f"linear power (float or integer)"]
    assert not (tmp_path / "out.npy").exists()
