"""The 4D radar simulator: a product feature for users without K-Radar, and what every test uses.

Parts (one module each): :mod:`.scene` (road, traffic, ego motion),
:mod:`.scatterers` (where energy comes back from), :mod:`.psf` (windowed FFT
responses), :mod:`.tensor` (4D tensor renderer), :mod:`.points` (ARS548-like
point clouds), :mod:`.dataset` (writers), :mod:`.config` (every parameter).
"""

from .config import (WEATHER_MODELS, AxisResponse, PointSensorModel, RadarModel, SceneModel, WeatherModel,
                     weather_model)
from .dataset import simulate_points_dataset, simulate_tensor_dataset
from .points import render_points
from .scene import SceneFrame, SequenceScene
from .tensor import TensorRenderer
