import numpy as np

from edgeradar_runtime.frames import Frame

from edgeradar.preprocess.doppdrive import DoppDriveConfig, keep_within_tolerance, radial_shift
from edgeradar.preprocess.point_methods import process_frames


def _frames(points_old, points_cur=np.zeros((0, 5), np.float32), age=0.4):
    pose = np.eye(4)
    return [Frame(np.asarray(points_cur, np.float32), pose, 10.0), Frame(np.asarray(points_old, np.float32), pose, 10.0 - age)]


def test_radial_correction_moves_receding_points_outward():
    p = np.array([[20.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    shifted = radial_shift(p, np.array([5.0, -2.0]), 0.4)
    np.testing.assert_allclose(shifted, [[22.0, 0.0, 0.0], [0.0, 9.2, 0.0]])


def test_a_car_driving_away_is_put_back_on_itself():
    # a car at 20 m receding at 5 m/s was seen 0.4 s ago at 18 m, on boresight
    old = [[18.0, 0.0, 0.0, 10.0, 5.0]]
    out_align = process_frames(_frames(old), "align", backend="reference")
    out_dd = process_frames(_frames(old), "doppdrive", backend="reference")
    assert out_align[0, 0] == np.float32(18.0)
    assert out_dd[0, 0] == np.float32(20.0)


def test_tangential_limit_drops_points_with_large_predicted_error():
    cfg = DoppDriveConfig(tangential_tolerance_m=0.5)
    xyz = np.array([[20.0, 0.0, 0.0], [10.0, 10.0, 0.0], [10.0, 10.0, 0.0], [20.0, 2.0, 0.0], [-1.0, 5.0, 0.0]])
    v_r = np.array([5.0, 5.0, 0.0, 5.0, 1.0])
    keep = keep_within_tolerance(xyz, v_r, 0.4, cfg.tangential_tolerance_m)
    # boresight: kept; 45 deg at 5 m/s for 0.4 s -> 2 m error: dropped; static: kept;
    # tan(az)=0.1 -> 0.2 m: kept; behind the sensor and moving: dropped
    assert keep.tolist() == [True, False, True, True, False]
    old = np.column_stack([xyz, np.zeros(5), v_r]).astype(np.float32)
    out = process_frames(_frames(old[:4]), "doppdrive", cfg, backend="reference")
    assert len(out) == 3


def test_current_frame_is_untouched_and_torch_agrees():
    cur = np.array([[30.0, 5.0, 0.5, 1.0, 8.0]], np.float32)
    old = np.array([[25.0, 6.0, 0.5, 1.0, 8.0], [40.0, -3.0, 0.0, 2.0, -4.0]], np.float32)
    ref = process_frames(_frames(old, cur), "doppdrive", backend="reference")
    np.testing.assert_allclose(ref[0, :3], cur[0, :3])
    got = process_frames(_frames(old, cur), "doppdrive", backend="torch")
    np.testing.assert_allclose(got, ref, atol=1e-5)
