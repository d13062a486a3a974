import numpy as np
import pytest

from edgeradar.errors import ConfigError, InputError
from edgeradar.geometry import Roi
from edgeradar.preprocess.p3dp import P3DPConfig
from edgeradar.preprocess.percentile import PercentileConfig
from edgeradar.preprocess.tensor_methods import extract_points, method_config

from .helpers import simulated_tensor

BACKENDS = ["reference", "torch"]


@pytest.fixture(scope="module")
def frame():
    return simulated_tensor(30)


def _one_line(exc):
    assert "\n" not in str(exc.value)
    return str(exc.value)


@pytest.mark.parametrize("backend", BACKENDS)
def test_wrong_rank(frame, backend):
    drae, axes, _ = frame
    with pytest.raises(InputError, match=r"tensor has 3 axes \(16, 64, 27\); expected 4") as exc:
        extract_points(drae[:, :, :, 0], axes, "p3dp", backend=backend)
    _one_line(exc)


@pytest.mark.parametrize("backend", BACKENDS)
def test_shape_not_matching_axes(frame, backend):
    drae, axes, _ = frame
    with pytest.raises(InputError, match="does not match the bin axes"):
        extract_points(drae[:, :60], axes, "cfar", backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_cells_are_an_error(frame, backend, bad):
    drae, axes, _ = frame
    x = drae.copy()
    x[3, 10, 5, 2] = bad
    with pytest.raises(InputError, match=r"1 cell\(s\) hold NaN/Inf \(first at range, azimuth, elevation bin \(10, 5, 2\)\)"):
        extract_points(x, axes, "percentile", backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
def test_negative_power_is_an_error(frame, backend):
    drae, axes, _ = frame
    x = drae.copy()
    x[:, 7, 7, 3] = -1.0
    with pytest.raises(InputError, match="negative Doppler-mean power"):
        extract_points(x, axes, "p3dp", backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
def test_empty_roi(frame, backend):
    drae, axes, _ = frame
    roi = Roi(x_min_m=200, x_max_m=300)
    with pytest.raises(InputError, match="contains no cell"):
        extract_points(drae, axes, "p3dp", backend=backend, roi=roi)


@pytest.mark.parametrize("value", [0, -1, 100.5, float("nan")])
def test_percent_outside_0_100(value):
    with pytest.raises(ConfigError, match=r"expected a number in \(0, 100\]"):
        PercentileConfig(percent=value)
    with pytest.raises(ConfigError, match=r"P3DPConfig.k_percent: expected a number in \(0, 100\]"):
        P3DPConfig(k_percent=value)


def test_percent_that_selects_nothing_is_an_error_not_an_empty_result(frame):
    drae, axes, _ = frame
    with pytest.raises(InputError, match="is 0 points"):
        extract_points(drae, axes, "percentile", PercentileConfig(percent=1e-6))


def test_config_errors():
    with pytest.raises(ConfigError, match="unknown tensor preprocessing method 'foo'; expected one of p3dp, percentile, cfar"):
        method_config("foo")
    with pytest.raises(ConfigError, match="unknown parameter"):
        method_config("p3dp", sigma=3)
    with pytest.raises(ConfigError, match="sigma1_cells: expected < sigma2_cells"):
        P3DPConfig(sigma1_cells=2, sigma2_cells=1)
    with pytest.raises(ConfigError, match="domain: expected one of"):
        P3DPConfig(domain="log")
    from edgeradar.preprocess.cfar import CFARConfig

    with pytest.raises(ConfigError, match="pfa"):
        CFARConfig(pfa=1.5)
    with pytest.raises(ConfigError, match="guard_cells"):
        CFARConfig(guard_cells=(1, 2))
