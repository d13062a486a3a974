"""``edgeradar bench sim``: time to generate and write one full-size K-Radar frame."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..data.axes import kradar_axes
from ..data.kradar import write_polar_cube, write_tesseract
from ..preprocess.doppler import doppler_reduce
from ..sim import SceneModel, SequenceScene, TensorRenderer, render_points, weather_model
from ..sim.config import PointSensorModel
from ..sim.dataset import frame_rng, scene_rng
from .common import machine_info, time_ms


def bench_sim(repeat: int = 5, seed: int = 0) -> dict:
    """Median milliseconds of each step for one (64, 256, 107, 37) frame, and for one point-cloud frame."""
    axes = kradar_axes()
    renderer = TensorRenderer(axes)
    scene = SequenceScene(SceneModel(), 1, scene_rng(seed, 0))
    frame = scene.frame(0)
    weather = weather_model("normal")
    state = {}

    def render():
        state["drae"], _ = renderer.render(frame, weather, frame_rng(seed, 0, 0))

    render_t = time_ms(render, repeat)
    drae = state["drae"]
    reduce_t = time_ms(lambda: doppler_reduce(drae, axes.doppler_mps), repeat)
    cube = doppler_reduce(drae, axes.doppler_mps)
    with tempfile.TemporaryDirectory() as tmp:
        write_mat_t = time_ms(lambda: write_tesseract(Path(tmp) / "t.mat", drae), max(1, repeat // 2))
        write_cube_t = time_ms(lambda: write_polar_cube(Path(tmp) / "c.npy", cube), repeat)
    points_t = time_ms(lambda: render_points(frame, PointSensorModel(), weather, np.random.default_rng(seed)), repeat)
    return {
        "benchmark": "sim", "shape": list(axes.shape), "machine": machine_info(),
        "tensor_render_ms": render_t, "doppler_reduce_ms": reduce_t,
        "write_tesseract_mat_ms": write_mat_t, "write_polar_cube_ms": write_cube_t,
        "generate_frame_ms": render_t["median_ms"] + reduce_t["median_ms"],
        "point_frame_ms": points_t,
    }
