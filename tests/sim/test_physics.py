"""The simulated tensor is hard the way real ones are, for the reasons the docs give."""

import numpy as np
import pytest

from edgeradar.data.axes import kradar_axes
from edgeradar.geometry import PAPER_ROI, rotation_z
from edgeradar.preprocess.doppler import doppler_reduce
from edgeradar.sim import RadarModel, SceneModel, SequenceScene, TensorRenderer, weather_model
from edgeradar.sim.dataset import frame_rng, scene_rng

from .helpers import frame_with, sedan

AXES = kradar_axes()


@pytest.fixture(scope="module")
def renderer():
    return TensorRenderer(AXES)


@pytest.fixture(scope="module")
def quiet():
    """No leakage, no fluctuation: single-scatterer responses are deterministic."""
    radar = RadarModel(leakage_bins=0, swerling_fluctuation=False)
    return TensorRenderer(AXES, radar)


def _distance_to_boxes(xyz, boxes):
    """Distance from points (..., 3) to the nearest box surface (0 inside)."""
    best = np.full(xyz.shape[:-1], np.inf)
    for b in boxes:
        local = (xyz[..., :2] - b[:2]) @ rotation_z(-b[6])[:2, :2].T
        dx = np.maximum(np.abs(local[..., 0]) - b[3] / 2, 0)
        dy = np.maximum(np.abs(local[..., 1]) - b[4] / 2, 0)
        dz = np.maximum(np.abs(xyz[..., 2] - b[2]) - b[5] / 2, 0)
        best = np.minimum(best, np.sqrt(dx ** 2 + dy ** 2 + dz ** 2))
    return best


def test_top_five_percent_holds_sidelobes_and_clutter(renderer):
    """Top-5 % of the ROI by power contains many cells farther than 2 m from every object."""
    scene = SequenceScene(SceneModel(), 1, scene_rng(21, 0))
    frame = scene.frame(0)
    drae, _ = renderer.render(frame, weather_model("normal"), frame_rng(21, 0, 0))
    power = doppler_reduce(drae, AXES.doppler_mps)[0]
    xyz = AXES.cell_xyz()
    roi = PAPER_ROI.contains(xyz)
    vals = power[roi]
    k = int(vals.size * 5 / 100)
    top = np.argsort(vals)[-k:]
    far = _distance_to_boxes(xyz[roi][top], [o.box for o in frame.objects]) > 2.0
    assert far.mean() > 0.25, far.mean()
    assert far.mean() < 0.99  # and objects are in there too


def test_strong_target_leaves_sidelobe_ridge_along_azimuth(quiet):
    frame = frame_with([sedan(20.0, 0.0)])
    drae, _ = quiet.render(frame, weather_model("normal"), np.random.default_rng(0))
    empty, _ = quiet.render(frame_with(), weather_model("normal"), np.random.default_rng(0))
    p = doppler_reduce(drae, AXES.doppler_mps)[0]
    p0 = doppler_reduce(empty, AXES.doppler_mps)[0]
    r_bin = int(np.argmax(p[:, 53].max(axis=1)))  # the range bin of the strongest return
    assert abs(AXES.range_m[r_bin] - 17.75) < 1.5  # the sedan's rear face
    e_bin = int(np.argmax(p[r_bin, 53]))
    row, noise = p[r_bin, :, e_bin], p0[r_bin, :, e_bin]  # across azimuth at the target's elevation
    off_target = (np.abs(AXES.azimuth_deg) > 8) & (np.abs(AXES.azimuth_deg) < 30)  # 2.5-10 m sideways
    assert np.median(row[off_target]) > 3 * np.median(noise[off_target])


def test_doppler_wraps_around_kradar_span(quiet):
    span = AXES.doppler_span_mps
    # a sedan receding at 3.0 m/s on boresight: beyond +1.87 m/s, so it aliases
    assert 3.0 > AXES.doppler_mps[-1]
    obj = sedan(25.0, 0.0, v=(3.0, 0.0, 0.0))
    frame = frame_with([obj])
    drae, _ = quiet.render(frame, weather_model("normal"), np.random.default_rng(1))
    r_bin = int(np.argmin(np.abs(AXES.range_m - 22.75)))
    a_bin, e_bin = 53, 18
    peak_bin = int(np.argmax(drae[:, r_bin - 2:r_bin + 3, a_bin - 3:a_bin + 4, e_bin - 3:e_bin + 4].sum(axis=(1, 2, 3))))
    expected = 3.0 - span  # -0.865 m/s
    assert abs(AXES.doppler_mps[peak_bin] - expected) <= 2 * AXES.doppler_step_mps


def test_static_world_doppler_follows_ego_motion(quiet):
    """A pole ahead while the ego drives at 1 m/s approaches at -1 m/s (no wrap at this speed)."""
    frame = frame_with(ego_velocity=(1.0, 0.0, 0.0), static_xyz=[[30.0, 0.0, 0.0]], static_rcs=[30.0])
    drae, _ = quiet.render(frame, weather_model("normal"), np.random.default_rng(2))
    cube = doppler_reduce(drae, AXES.doppler_mps)
    r_bin = int(np.argmin(np.abs(AXES.range_m - 30.0)))
    assert cube[1, r_bin, 53, 18] == pytest.approx(-1.0, abs=0.1)


def test_power_falls_with_range_by_the_configured_law(quiet):
    gains = [quiet.path_gain(np.array([r]), weather_model("normal"))[0] for r in (60.0, 90.0)]
    radar = quiet.radar
    expected = (90 / 60) ** -radar.range_exponent * quiet.if_gain(90.0) / quiet.if_gain(60.0)
    assert gains[1] / gains[0] == pytest.approx(expected)
    peaks = []
    for x in (60.0, 90.0):
        drae, _ = quiet.render(frame_with(static_xyz=[[x, 0.0, 0.0]], static_rcs=[50.0]), weather_model("normal"),
                               np.random.default_rng(3))
        p = doppler_reduce(drae, AXES.doppler_mps)[0]
        r_bin = int(np.argmin(np.abs(AXES.range_m - x)))
        peaks.append(p[r_bin - 1:r_bin + 2, 52:55, 17:20].max())
    assert 10 * np.log10(peaks[0] / peaks[1]) == pytest.approx(10 * np.log10(gains[0] / gains[1]), abs=1.5)


def test_noise_is_exponential_with_the_configured_floor(quiet):
    drae, _ = quiet.render(frame_with(), weather_model("normal"), np.random.default_rng(4))
    far = drae[:, 200:220]  # ~95-100 m: beyond the IF cutoff, no clutter without structures... road aside
    radar = quiet.radar
    # the road at that range lies in the lowest elevation bins; take the upper half
    noise = far[..., :15].ravel().astype(np.float64)
    mean_expected = 10 ** (radar.noise_floor_db / 10) * quiet.if_gain(AXES.range_m[210]) + 10 ** (radar.adc_floor_db / 10)
    assert noise.mean() == pytest.approx(mean_expected, rel=0.03)
    assert noise.std() / noise.mean() == pytest.approx(1.0, abs=0.05)  # exponential: std == mean


def test_rain_raises_clutter_and_attenuates_targets(quiet):
    frame = frame_with([sedan(40.0, 0.0)])
    dry, _ = quiet.render(frame, weather_model("normal"), np.random.default_rng(5))
    wet, stats = quiet.render(frame, weather_model("rain"), np.random.default_rng(5))
    p_dry, p_wet = (doppler_reduce(t, AXES.doppler_mps)[0] for t in (dry, wet))
    assert stats.parts["weather clutter"] > 0
    assert np.median(p_wet[20:60]) > 1.5 * np.median(p_dry[20:60])  # volume clutter at 9-28 m
    r_bin = int(np.argmin(np.abs(AXES.range_m - 38.5)))
    assert p_wet[r_bin, 50:57].max() < p_dry[r_bin, 50:57].max()  # attenuation + radome loss


def test_ground_multipath_ghost_below_the_road(quiet):
    obj = sedan(15.0, 0.0)
    frame = frame_with([obj])
    drae, _ = quiet.render(frame, weather_model("normal"), np.random.default_rng(6))
    p = doppler_reduce(drae, AXES.doppler_mps)[0]
    xyz = AXES.cell_xyz()
    below = (xyz[..., 2] < -1.5) & (np.abs(xyz[..., 0] - 13.5) < 1.5) & (np.abs(xyz[..., 1]) < 1.5)
    empty, _ = quiet.render(frame_with(), weather_model("normal"), np.random.default_rng(6))
    p0 = doppler_reduce(empty, AXES.doppler_mps)[0]
    assert p[below].max() > 10 * p0[below].max()  # the mirror image lights cells under the road
    from edgeradar.sim import scatterers

    sc = scatterers.object_scatterers(frame, np.random.default_rng(0))
    assert sc.ghost.any() and (sc.xyz[sc.ghost, 2] < -frame.sensor_height_m).all()
