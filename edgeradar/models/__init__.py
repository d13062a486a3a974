"""Detectors: shared pillar / voxel parts, one file per detector, and the registry.

``pointpillars``, ``radarpillars`` (RadarPillar-Net), ``rpfa`` (RPFA-Net), ``mfnet``
(MF-Net-style), ``rtnh`` (RTNH-style). Every one maps points + mask to raw anchor-head maps
in one exportable forward; decoding and NMS are ``edgeradar_runtime.postprocess``.
"""

from .detector import Detector
from .grid import GridConfig
from .registry import MODELS, build_model
