"""Configuration of the 4D radar simulator: one frozen dataclass per physical part.

Every default is documented with its source or the measurement it was
calibrated against (``docs/simulator.md`` has the full story). Units are in the
field names: ``_m`` metres, ``_mps`` m/s, ``_db`` decibels of linear tensor
power (10 log10), ``_dbsm`` dB relative to 1 m^2, ``_deg`` degrees, ``_s`` seconds.
"""

from __future__ import annotations

import dataclasses

from .._config import Flag, Interval, Nested, OptionalNumber, Options, Pair, ValidatedConfig, non_negative, positive
from ..errors import ConfigError

WINDOWS = ("boxcar", "hann", "hamming", "blackman", "taylor", "chebwin")


@dataclasses.dataclass(frozen=True)
class AxisResponse(ValidatedConfig):
    """The aperture behind one tensor axis (its FFT gives the point-spread response).

    Parameters
    ----------
    aperture : int
        Fast-time samples (range), chirps (Doppler) or virtual array elements (angles).
    window : {boxcar, hann, hamming, blackman, taylor, chebwin}
        Taper applied before the FFT; sets main-lobe width and sidelobe level.
    sidelobe_db : float, default=25
        Sidelobe level below the peak for ``taylor`` / ``chebwin`` (ignored otherwise).
    phase_error_deg : float, default=0
        RMS per-element phase error (angle axes only): calibration residue that
        raises an irregular sidelobe floor.
    """

    aperture: int = 256
    window: str = "hann"
    sidelobe_db: float = 25.0
    phase_error_deg: float = 0.0

    _constraints = {
        "aperture": Interval(2, 4096, integer=True),
        "window": Options(WINDOWS),
        "sidelobe_db": Interval(10, 120),
        "phase_error_deg": Interval(0, 45),
    }


@dataclasses.dataclass(frozen=True)
class RadarModel(ValidatedConfig):
    """The sensor: apertures, power law with range, IF filter, noise floor, leakage.

    Received power of a point scatterer with radar cross-section ``rcs`` (m^2)
    at range ``r`` (before fluctuation, weather and occlusion)::

        P = 10^(point_target_db_at_10m / 10) * rcs * (r / 10)^(-range_exponent)
            * H_if(r) / H_if(10) * cos(az)^q * cos(el)^q
        H_if(r) = x^(2n) / (1 + x^(2n)),  x = r / if_highpass_cutoff_m,  n = if_highpass_order

    ``H_if`` is the analogue high-pass filter in the IF chain that FMCW radars use
    to flatten near-range returns (beat frequency grows with range). With the
    defaults it makes a sedan's peak power flat between 6 and 21 m, which is what
    K-Radar shows (``object_power_vs_range.csv``: 131 dB mean, no trend;
    ``tests/sim/test_calibration.py`` checks the simulator against it).

    Noise: exponentially distributed power per cell (complex Gaussian noise)
    with mean ``noise_floor_db`` shaped by ``H_if`` plus an unshaped
    ``adc_floor_db``. Leakage: TX-to-RX coupling at the first range bins, K-Radar's
    near-range FFT artefact (DPFT crops bins 0-3).
    """

    range_response: AxisResponse = AxisResponse(aperture=256, window="hann")
    doppler_response: AxisResponse = AxisResponse(aperture=64, window="hann")
    azimuth_response: AxisResponse = AxisResponse(aperture=24, window="taylor", sidelobe_db=25.0, phase_error_deg=4.0)
    elevation_response: AxisResponse = AxisResponse(aperture=12, window="taylor", sidelobe_db=20.0, phase_error_deg=4.0)
    point_target_db_at_10m: float = 140.0
    range_exponent: float = 4.0
    if_highpass_cutoff_m: float = 30.0
    if_highpass_order: int = 2
    element_gain_exponent: float = 2.0
    noise_floor_db: float = 98.0
    adc_floor_db: float = 75.0
    leakage_db: float = 160.0
    leakage_decay_db_per_bin: float = 20.0
    leakage_bins: int = 6
    swerling_fluctuation: bool = True
    calibration_seed: int = 7

    _constraints = {
        "range_response": Nested(AxisResponse), "doppler_response": Nested(AxisResponse),
        "azimuth_response": Nested(AxisResponse), "elevation_response": Nested(AxisResponse),
        "point_target_db_at_10m": Interval(0, 300),
        "range_exponent": Interval(0, 6),
        "if_highpass_cutoff_m": positive(),
        "if_highpass_order": Interval(0, 4, integer=True),
        "element_gain_exponent": Interval(0, 10),
        "noise_floor_db": Interval(-50, 300),
        "adc_floor_db": Interval(-50, 300),
        "leakage_db": Interval(-50, 300),
        "leakage_decay_db_per_bin": positive(),
        "leakage_bins": Interval(0, 64, integer=True),
        "swerling_fluctuation": Flag(),
        "calibration_seed": non_negative(integer=True),
    }


@dataclasses.dataclass(frozen=True)
class WeatherModel(ValidatedConfig):
    """How one weather condition changes the measurement.

    Parameters
    ----------
    noise_rise_db : float
        Extra receiver noise (wet radome, hydrometeor thermal emission).
    attenuation_db_per_km : float
        One-way specific attenuation at 77 GHz (rain ~10 dB/km at 25 mm/h,
        ITU-R P.838; fog < 1 dB/km); applied two-way, ``2 * a * r / 1000`` dB.
    volume_clutter_db_at_10m : float or None
        Mean backscatter power of rain / snow per (range, azimuth, elevation)
        cell at 10 m, in its peak Doppler bin (volume clutter, power ~ r^-2
        H_if(r)); the Doppler mean of the cube is ~16 dB lower (Hann Doppler
        response). ``None`` for none.
    radome_loss_db : float
        Flat two-way loss of all returns (water film or snow on the radome).
    detection_factor : float
        Point simulator: multiplies each object's detection rate.
    false_alarm_factor : float
        Point simulator: multiplies the false-alarm rate.
    """

    noise_rise_db: float = 0.0
    attenuation_db_per_km: float = 0.0
    volume_clutter_db_at_10m: float | None = None
    radome_loss_db: float = 0.0
    detection_factor: float = 1.0
    false_alarm_factor: float = 1.0

    _constraints = {
        "noise_rise_db": Interval(0, 60),
        "attenuation_db_per_km": Interval(0, 100),
        "volume_clutter_db_at_10m": OptionalNumber(Interval(-50, 300)),
        "radome_loss_db": Interval(0, 40),
        "detection_factor": Interval(0, 1),
        "false_alarm_factor": Interval(0, 20),
    }


# K-Radar's seven conditions. Attenuation from ITU-R P.838 / P.840 orders of magnitude at 77 GHz;
# clutter and radome figures are the simulator's choices (docs/simulator.md).
WEATHER_MODELS: dict[str, WeatherModel] = {
    "normal": WeatherModel(),
    "overcast": WeatherModel(noise_rise_db=0.2),
    "fog": WeatherModel(noise_rise_db=0.5, attenuation_db_per_km=0.8, detection_factor=0.97, false_alarm_factor=1.1),
    "rain": WeatherModel(noise_rise_db=1.5, attenuation_db_per_km=10.0, volume_clutter_db_at_10m=100.0,
                         radome_loss_db=1.5, detection_factor=0.88, false_alarm_factor=1.6),
    "sleet": WeatherModel(noise_rise_db=2.5, attenuation_db_per_km=12.0, volume_clutter_db_at_10m=103.0,
                          radome_loss_db=3.0, detection_factor=0.82, false_alarm_factor=1.8),
    "lightsnow": WeatherModel(noise_rise_db=1.0, attenuation_db_per_km=3.0, volume_clutter_db_at_10m=96.0,
                              radome_loss_db=1.0, detection_factor=0.92, false_alarm_factor=1.3),
    "heavysnow": WeatherModel(noise_rise_db=3.5, attenuation_db_per_km=8.0, volume_clutter_db_at_10m=106.0,
                              radome_loss_db=5.0, detection_factor=0.72, false_alarm_factor=2.2),
}


def weather_model(name: str) -> WeatherModel:
    if name not in WEATHER_MODELS:
        raise ConfigError(f"weather: expected one of {', '.join(WEATHER_MODELS)}, got {name!r}")
    return WEATHER_MODELS[name]


@dataclasses.dataclass(frozen=True)
class SceneModel(ValidatedConfig):
    """What is in a sequence: road, traffic, roadside structures, ego motion.

    The road is straight along world x; lanes are ``lane_width_m`` wide. Sedan
    dimensions follow the issue's ranges (l 3.5-5, w 1.6-2.0, h 1.3-1.7 m).
    ``sensor_height_m`` 0.9 matches K-Radar's labels (sedan centres at
    z ~ 0.2 m in the radar frame with h ~ 2.2 m boxes).
    """

    cars_min: int = 3
    cars_max: int = 9
    parked_fraction: float = 0.25
    crossing_car_probability: float = 0.35
    trucks_max: int = 2
    pedestrians_max: int = 3
    cyclists_max: int = 2
    sedan_length_m: tuple[float, float] = (3.5, 5.0)
    sedan_width_m: tuple[float, float] = (1.6, 2.0)
    sedan_height_m: tuple[float, float] = (1.3, 1.7)
    spawn_range_m: tuple[float, float] = (4.0, 78.0)
    ego_speed_mps: tuple[float, float] = (0.0, 14.0)
    ego_yaw_wobble_deg: float = 2.0
    lane_width_m: float = 3.5
    sensor_height_m: float = 0.9
    guard_rail_probability: float = 0.6
    building_probability: float = 0.6
    pole_spacing_m: float = 25.0
    frame_period_s: float = 0.1

    _constraints = {
        "cars_min": Interval(0, 50, integer=True),
        "cars_max": Interval(0, 50, integer=True),
        "parked_fraction": Interval(0, 1),
        "crossing_car_probability": Interval(0, 1),
        "trucks_max": Interval(0, 20, integer=True),
        "pedestrians_max": Interval(0, 20, integer=True),
        "cyclists_max": Interval(0, 20, integer=True),
        "sedan_length_m": Pair(positive()), "sedan_width_m": Pair(positive()), "sedan_height_m": Pair(positive()),
        "spawn_range_m": Pair(non_negative()), "ego_speed_mps": Pair(non_negative()),
        "ego_yaw_wobble_deg": Interval(0, 30),
        "lane_width_m": positive(),
        "sensor_height_m": Interval(0.1, 5),
        "guard_rail_probability": Interval(0, 1),
        "building_probability": Interval(0, 1),
        "pole_spacing_m": positive(),
        "frame_period_s": positive(),
    }

    def _check(self) -> None:
        if self.cars_min > self.cars_max:
            raise ConfigError(f"SceneModel.cars_min: expected <= cars_max ({self.cars_max}), got {self.cars_min}")


@dataclasses.dataclass(frozen=True)
class PointSensorModel(ValidatedConfig):
    """An ARS548-like point-cloud radar (Dual-Radar's ARS548 RDI: 243-800 points, mean 523).

    Detections per object are Poisson with mean
    ``detections_at_10m * sqrt(rcs_total / 10 m^2) * (10 / r)^detection_range_exponent``,
    drawn from the object's visible scatterers, with Gaussian noise in range,
    azimuth and elevation (ARS548 resolution: 0.22 m, 1.2 deg, 2.3 deg).
    """

    detections_at_10m: float = 12.0
    detection_range_exponent: float = 0.8
    range_sigma_m: float = 0.10
    azimuth_sigma_deg: float = 0.5
    elevation_sigma_deg: float = 1.0
    velocity_sigma_mps: float = 0.08
    rcs_sigma_db: float = 2.5
    static_detection_probability: float = 0.45
    false_alarms_per_frame: float = 70.0
    ghost_probability: float = 0.25
    max_range_m: float = 100.0
    azimuth_fov_deg: float = 60.0
    elevation_fov_deg: float = 14.0

    _constraints = {
        "detections_at_10m": positive(),
        "detection_range_exponent": Interval(0, 4),
        "range_sigma_m": non_negative(),
        "azimuth_sigma_deg": non_negative(),
        "elevation_sigma_deg": non_negative(),
        "velocity_sigma_mps": non_negative(),
        "rcs_sigma_db": non_negative(),
        "static_detection_probability": Interval(0, 1),
        "false_alarms_per_frame": non_negative(),
        "ghost_probability": Interval(0, 1),
        "max_range_m": positive(),
        "azimuth_fov_deg": Interval(1, 90),
        "elevation_fov_deg": Interval(1, 90),
    }
