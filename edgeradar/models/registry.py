"""Detector registry: name -> class; refuses duplicates, lists the valid names on a miss."""

from __future__ import annotations

from ..registry import Registry
from .mfnet import MFNet
from .pointpillars import PointPillars
from .radarpillars import RadarPillars
from .rpfa import RPFANet
from .rtnh import RTNH

MODELS = Registry("model")
for _cls in (PointPillars, RadarPillars, RPFANet, MFNet, RTNH):
    MODELS.register(_cls.name, _cls)


def build_model(name: str, config: dict | None, features, stats, grid, roi):
    cls = MODELS.get(name)
    cfg = cls.config_type.from_dict(config or {})
    return cls(cfg, tuple(features), stats, grid, roi)
