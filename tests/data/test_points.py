import numpy as np
import pytest

from edgeradar.data.points import (BoxLabels, PointSequence, read_box_labels, read_points_bin, read_poses,
                                   read_timestamps, write_box_labels, write_points_bin, write_poses, write_timestamps)
from edgeradar.errors import FormatError
from edgeradar.geometry import make_pose


def test_points_round_trip(tmp_path):
    pts = np.random.default_rng(0).normal(size=(37, 5)).astype(np.float32)
    write_points_bin(tmp_path / "a.bin", pts)
    assert (tmp_path / "a.bin").stat().st_size == 37 * 5 * 4
    np.testing.assert_array_equal(read_points_bin(tmp_path / "a.bin"), pts)
    write_points_bin(tmp_path / "empty.bin", np.zeros((0, 5)))
    assert read_points_bin(tmp_path / "empty.bin").shape == (0, 5)


def test_truncated_and_nan_bins(tmp_path):
    pts = np.ones((4, 5), np.float32)
    (tmp_path / "t.bin").write_bytes(pts.tobytes()[:-6])
    with pytest.raises(FormatError, match="truncated"):
        read_points_bin(tmp_path / "t.bin")
    pts[2, 1] = np.nan
    (tmp_path / "n.bin").write_bytes(pts.tobytes())
    with pytest.raises(FormatError, match="NaN/Inf values \\(first at point 2\\)"):
        read_points_bin(tmp_path / "n.bin")


def test_poses_round_trip_and_rigidity(tmp_path):
    poses = np.stack([make_pose(1.0 * i, 0.5 * i, 0.9, 0.1 * i) for i in range(4)])
    write_poses(tmp_path / "poses.txt", poses)
    np.testing.assert_allclose(read_poses(tmp_path / "poses.txt"), poses, atol=1e-8)
    bad = poses.copy()
    bad[2, 0, 0] = 2.0  # scales x: not a rotation
    write_poses(tmp_path / "bad.txt", bad)
    with pytest.raises(FormatError, match=r"bad.txt:3: pose is not rigid"):
        read_poses(tmp_path / "bad.txt")
    (tmp_path / "short.txt").write_text("1 0 0 0 0 1 0 0\n")
    with pytest.raises(FormatError, match="expected 12 values"):
        read_poses(tmp_path / "short.txt")


def test_timestamps_must_increase(tmp_path):
    write_timestamps(tmp_path / "t.txt", np.array([0.0, 0.1, 0.2]))
    np.testing.assert_allclose(read_timestamps(tmp_path / "t.txt"), [0.0, 0.1, 0.2])
    (tmp_path / "o.txt").write_text("0.0\n0.2\n0.1\n")
    with pytest.raises(FormatError, match="o.txt:3: timestamps out of order"):
        read_timestamps(tmp_path / "o.txt")


def test_box_labels_round_trip(tmp_path):
    labels = BoxLabels(("Car", "Pedestrian"), np.array([[10, 1, -0.2, 4.5, 1.8, 1.5, 0.1], [5, -2, 0, 0.6, 0.6, 1.7, 3.0]]),
                       np.array([[3.0, 0.2], [0.0, 1.1]]))
    write_box_labels(tmp_path / "l.txt", labels)
    back = read_box_labels(tmp_path / "l.txt")
    assert back.classes == labels.classes
    np.testing.assert_allclose(back.boxes, labels.boxes, atol=1e-6)
    np.testing.assert_allclose(back.velocities, labels.velocities, atol=1e-6)
    assert back.select(("Car",)).boxes.shape == (1, 7)
    (tmp_path / "bad.txt").write_text("Car 1 2 3 4 5\n")
    with pytest.raises(FormatError, match="bad.txt:1: expected 'class x y z l w h yaw vx vy'"):
        read_box_labels(tmp_path / "bad.txt")


def test_simulated_point_sequence_reads(point_dataset):
    seq = PointSequence(point_dataset / "0001")
    assert len(seq.frames) == 8
    frame = seq.frames[3]
    pts = frame.points()
    assert pts.ndim == 2 and pts.shape[1] == 5 and pts.shape[0] > 50
    assert frame.pose.shape == (4, 4)
    assert frame.timestamp == pytest.approx(0.3)
    lab = frame.labels()
    assert "Car" in lab.classes and lab.velocities.shape == (len(lab.classes), 2)
