import numpy as np

from edgeradar.data.kradar import read_tesseract
from edgeradar.sim import simulate_points_dataset, simulate_tensor_dataset

SHAPE = (8, 48, 21, 7)


def _files(root):
    return sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())


def test_same_seed_same_tensor_dataset(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for out, seed in ((a, 11), (b, 11), (c, 12)):
        simulate_tensor_dataset(out, sequences=2, frames=2, seed=seed, shape=SHAPE)
    assert _files(a) == _files(b)
    for rel in _files(a):
        if rel.suffix == ".mat" and rel.parent.name == "radar_tesseract":
            np.testing.assert_array_equal(read_tesseract(a / rel), read_tesseract(b / rel))
        elif rel.suffix in (".npy", ".txt"):
            assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
    cube = "1/rdr_polar_3d/polar3d_00001.npy"
    assert not np.array_equal(np.load(a / cube), np.load(c / cube))


def test_same_seed_same_point_dataset(tmp_path):
    simulate_points_dataset(tmp_path / "a", sequences=2, frames=4, seed=4)
    simulate_points_dataset(tmp_path / "b", sequences=2, frames=4, seed=4)
    files = _files(tmp_path / "a")
    assert files == _files(tmp_path / "b") and len(files) > 10
    for rel in files:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel


def test_more_frames_do_not_change_earlier_ones(tmp_path):
    simulate_points_dataset(tmp_path / "short", sequences=1, frames=3, seed=9)
    simulate_points_dataset(tmp_path / "long", sequences=1, frames=6, seed=9)
    for i in range(3):
        rel = f"0001/radar/{i:06d}.bin"
        assert (tmp_path / "short" / rel).read_bytes() == (tmp_path / "long" / rel).read_bytes()
