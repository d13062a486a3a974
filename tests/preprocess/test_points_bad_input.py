import shutil

import numpy as np
import pytest

from edgeradar_runtime.errors import RuntimeInputError
from edgeradar_runtime.frames import Frame, FrameHistory, pack_frames

from edgeradar.errors import FormatError, InputError
from edgeradar.preprocess.point_methods import process_frames
from edgeradar.preprocess.points_runner import preprocess_points_dataset

from .point_helpers import simulated_frames, stack


@pytest.fixture()
def frames(tmp_path):
    return simulated_frames(tmp_path, seed=9)[0]


def test_nan_coordinates(frames):
    bad = frames[0].points.copy()
    bad[4, 1] = np.nan
    with pytest.raises(InputError, match=r"frame t-0: 1 point\(s\) with NaN/Inf \(first at point 4\)"):
        process_frames([Frame(bad, frames[0].pose, frames[0].timestamp)], "align")


def test_non_rigid_pose(frames):
    pose = frames[1].pose.copy()
    pose[0, 0] *= 1.5
    with pytest.raises(InputError, match="frame t-1: pose is not rigid"):
        process_frames([frames[2], Frame(frames[1].points, pose, frames[1].timestamp)], "align")


def test_timestamps_out_of_order(frames):
    with pytest.raises(InputError, match="timestamps out of order"):
        process_frames([frames[1], frames[3], frames[2]], "mfkde")
    history = FrameHistory(3)
    history.push(frames[2].points, frames[2].pose, frames[2].timestamp)
    with pytest.raises(RuntimeInputError, match="not after the last frame"):
        history.push(frames[1].points, frames[1].pose, frames[1].timestamp)


def test_a_frame_with_zero_points_is_valid_and_contributes_nothing(frames):
    empty = Frame(np.zeros((0, 5), np.float32), frames[3].pose, frames[3].timestamp)
    st = stack(frames, 4)
    with_empty = [st[0], empty] + st[2:]
    for backend in ("reference", "torch"):
        out = process_frames(with_empty, "mfkde", backend=backend)
        assert not np.any(np.isclose(out[:, 6], -0.1, atol=1e-6))
    only_empty = process_frames([Frame(np.zeros((0, 5), np.float32), frames[0].pose, 1.0)], "none")
    assert only_empty.shape == (0, 7)


def test_more_points_than_the_graph_holds_is_an_error_not_a_truncation(frames):
    with pytest.raises(RuntimeInputError, match="holds at most 16 per frame"):
        pack_frames(stack(frames, 2), 5, max_points=16)
    history = FrameHistory(5, max_points=16)
    with pytest.raises(RuntimeInputError, match="at most 16"):
        history.push(frames[0].points, frames[0].pose, frames[0].timestamp)


def test_missing_or_unreadable_poses(tmp_path):
    _, seq = simulated_frames(tmp_path, seed=10)
    root = tmp_path / "broken"
    shutil.copytree(seq.path.parent, root)
    (root / seq.name / "poses.txt").unlink()
    with pytest.raises(FormatError, match="poses.txt: poses file not found"):
        preprocess_points_dataset(root, tmp_path / "out", "align")
    assert not (tmp_path / "out").exists()
    (root / seq.name / "poses.txt").write_text("1 0 0 x 0 1 0 0 0 0 1 0\n")
    with pytest.raises(FormatError, match="non-numeric pose value"):
        preprocess_points_dataset(root, tmp_path / "out", "align")
