import numpy as np
import pytest

from edgeradar.geometry import PAPER_ROI
from edgeradar.preprocess.align import relative_transform
from edgeradar.preprocess.point_methods import process_frames

from .point_helpers import moving_sensor_frames, simulated_frames, stack


def test_static_world_points_align_onto_themselves():
    rng = np.random.default_rng(0)
    world = rng.uniform([15, -10, 0.0], [60, 10, 2.0], (40, 3))
    frames = moving_sensor_frames(world)                      # current first
    out = process_frames(frames, "align", backend="reference")
    cur = frames[0]
    expected = (world - cur.pose[:3, 3]) @ cur.pose[:3, :3]   # inv(T_cur) applied to the world points
    inside = PAPER_ROI.contains(expected)
    n = int(inside.sum())
    assert len(out) == 5 * n
    for k in range(5):  # every frame's copy of the world lands on the current view of it
        np.testing.assert_allclose(out[k * n:(k + 1) * n, :3], expected[inside], atol=1e-4)
        np.testing.assert_allclose(out[k * n:(k + 1) * n, 6], frames[k].timestamp - cur.timestamp, atol=1e-6)


def test_relative_transform_is_inv_cur_times_pose():
    from edgeradar.geometry import make_pose

    a, b = make_pose(5e5, 5.7e6, 30, 1.0), make_pose(5e5 + 3, 5.7e6 - 2, 30.1, 1.05)
    np.testing.assert_allclose(relative_transform(a, b), np.linalg.inv(a) @ b, atol=1e-9)


def test_order_columns_and_sequence_start(tmp_path):
    frames, _ = simulated_frames(tmp_path, seed=1)
    out = process_frames(stack(frames, 2), "align", backend="reference")  # only 3 frames exist at index 2
    dts = out[:, 6]
    np.testing.assert_allclose(np.unique(dts), [-0.2, -0.1, 0.0], atol=1e-6)
    assert np.all(np.diff(dts) <= 1e-9)  # current first, then older, newest first
    cur = frames[2].points
    in_roi = PAPER_ROI.contains(cur[:, :3].astype(np.float64))
    np.testing.assert_allclose(out[:in_roi.sum(), :3], cur[in_roi, :3], atol=1e-5)  # file order kept
    np.testing.assert_array_equal(out[:in_roi.sum(), 3], cur[in_roi, 4])  # v_r
    np.testing.assert_array_equal(out[:in_roi.sum(), 4], cur[in_roi, 3])  # rcs
    assert np.all(out[:, 5] == 0)  # no density without MF-KDE
    assert PAPER_ROI.contains(out[:, :3].astype(np.float64)).all()
    none = process_frames(stack(frames, 2), "none", backend="reference")
    np.testing.assert_array_equal(none, out[:in_roi.sum()])


@pytest.mark.parametrize("method", ["none", "align", "doppdrive", "mfkde"])
@pytest.mark.parametrize("seed", [2, 3])
def test_torch_graph_matches_reference(tmp_path, method, seed):
    frames, _ = simulated_frames(tmp_path, seed=seed)
    for i in (0, 3, 7):
        ref = process_frames(stack(frames, i), method, backend="reference")
        got = process_frames(stack(frames, i), method, backend="torch")
        assert got.shape == ref.shape
        np.testing.assert_allclose(got[:, :3], ref[:, :3], atol=1e-4)
        np.testing.assert_allclose(got[:, [3, 4, 6]], ref[:, [3, 4, 6]], atol=1e-5)
        np.testing.assert_allclose(got[:, 5], ref[:, 5], rtol=1e-4, atol=1e-12)
