import numpy as np
import pytest
import scipy.io

from edgeradar.data.axes import KRADAR_SHAPE, RadarAxes, axes_for, kradar_axes, read_axes, write_axes
from edgeradar.errors import FormatError


def test_shipped_axes_are_kradar_real_files(fixtures):
    axes = kradar_axes()
    real = read_axes(fixtures / "kradar")
    assert axes.equals(real)
    assert axes.shape == KRADAR_SHAPE
    assert axes.range_m[0] == 0.0 and axes.range_m[1] == pytest.approx(0.462890625)
    assert axes.azimuth_deg[0] == -53 and axes.azimuth_deg[-1] == 53
    assert axes.elevation_deg[0] == -18 and axes.elevation_deg[-1] == 18
    assert axes.doppler_mps[32] == 0.0
    assert axes.doppler_span_mps == pytest.approx(64 * 0.0603935, rel=1e-4)


def test_cell_xyz_follows_kradar_sign_convention(fixtures):
    """az = -arrAzimuth, el = -arrElevation; x = r cos(el) cos(az), y = r cos(el) sin(az), z = r sin(el)."""
    info = scipy.io.loadmat(fixtures / "kradar" / "info_arr.mat")
    rng_m = info["arrRange"].ravel()
    az_deg = info["arrAzimuth"].ravel().astype(float)
    el_deg = info["arrElevation"].ravel().astype(float)
    xyz = kradar_axes().cell_xyz()
    assert xyz.shape == (256, 107, 37, 3)
    for ri, ai, ei in [(100, 10, 3), (50, 80, 30), (200, 53, 18)]:
        az, el, r = np.deg2rad(-az_deg[ai]), np.deg2rad(-el_deg[ei]), rng_m[ri]
        expected = [r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)]
        np.testing.assert_allclose(xyz[ri, ai, ei], expected, rtol=1e-12)
    # a stored positive azimuth bin lies to the right (y < 0), a stored positive elevation below (z < 0)
    a_pos = int(np.argmax(az_deg == 20))
    e_pos = int(np.argmax(el_deg == 10))
    assert xyz[100, a_pos, 18, 1] < 0
    assert xyz[100, 53, e_pos, 2] < 0


def test_axes_round_trip_and_uniform(tmp_path):
    axes = RadarAxes.uniform((16, 64, 27, 9))
    assert axes.shape == (16, 64, 27, 9)
    real = kradar_axes()
    assert axes.azimuth_deg[0] == real.azimuth_deg[0] and axes.azimuth_deg[-1] == real.azimuth_deg[-1]
    assert axes.doppler_span_mps == pytest.approx(real.doppler_span_mps)
    write_axes(tmp_path, axes)
    assert read_axes(tmp_path).equals(axes)
    write_axes(tmp_path / "k", real)
    assert scipy.io.loadmat(tmp_path / "k" / "info_arr.mat")["arrAzimuth"].dtype == np.int16
    assert read_axes(tmp_path / "k").equals(real)


def test_axes_errors(tmp_path):
    with pytest.raises(FormatError, match="axis file not found"):
        read_axes(tmp_path)
    scipy.io.savemat(tmp_path / "info_arr.mat", {"arrRange": np.arange(4.0)})
    scipy.io.savemat(tmp_path / "arr_doppler.mat", {"arr_doppler": np.arange(4.0)})
    with pytest.raises(FormatError, match="variable 'arrAzimuth' missing"):
        read_axes(tmp_path)
    # without axis files only the full-size shape may fall back to K-Radar's axes
    assert axes_for(tmp_path / "none", KRADAR_SHAPE).equals(kradar_axes())
    with pytest.raises(FormatError, match="not K-Radar's"):
        axes_for(tmp_path / "none", (16, 64, 27, 9))
