"""The tensor methods behind one interface: ``extract_points`` (either form) and ``tensor_module``.

``backend="reference"`` runs the numpy/scipy reference; ``backend="torch"`` runs the
torch module (the graph that export/ turns into ONNX). Both validate their input
first (shape against the axes, NaN/Inf, negative power, empty ROI) and raise one-line
:class:`~edgeradar.errors.InputError` s.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np
import torch

from ..data.axes import RadarAxes
from ..errors import ConfigError, InputError
from ..geometry import PAPER_ROI, Roi
from ..registry import Registry, method_config_of
from .cfar import CFARConfig, CFARModule, cfar_reference
from .p3dp import P3DPConfig, P3DPModule, p3dp_density, p3dp_reference
from .percentile import PercentileConfig, PercentileModule, percentile_reference
from .tensor_common import DogDensity, TensorGrid, check_cube, reduce_input, tensor_grid


@dataclasses.dataclass(frozen=True)
class TensorMethod:
    name: str
    config_type: type
    reference: Callable[..., np.ndarray]
    module: Callable[..., torch.nn.Module]
    summary: str


TENSOR_METHODS: Registry[TensorMethod] = Registry("tensor preprocessing method")
TENSOR_METHODS.register("p3dp", TensorMethod("p3dp", P3DPConfig, p3dp_reference, P3DPModule,
                                             "P3DP: r^2 normalisation, top-K %, DoG density, keep the low-density half"))
TENSOR_METHODS.register("percentile", TensorMethod("percentile", PercentileConfig, percentile_reference,
                                                   PercentileModule, "top percent % of ROI cells by power"))
TENSOR_METHODS.register("cfar", TensorMethod("cfar", CFARConfig, cfar_reference, CFARModule,
                                             "CA-CFAR on the Doppler-mean power"))


def method_config(method: str, config: Any = None, **params) -> Any:
    """The config object of ``method``: ``config`` itself, or built from ``params`` (defaults otherwise)."""
    return method_config_of(TENSOR_METHODS, method, config, params)


def extract_points(x: np.ndarray, axes: RadarAxes, method: str = "p3dp", config: Any = None, *,
                   with_density: bool = False, backend: str = "torch", roi: Roi = PAPER_ROI) -> np.ndarray:
    """Run a tensor method on one DRAE tensor or (2, R, A, E) cube; returns float32 (N, 5|6).

    Columns: x, y, z, power, doppler[, density]; rows sorted by flat (R, A, E) cell index.
    ``with_density`` appends P3DP's density (for percentile and CFAR: with
    :class:`P3DPConfig`'s defaults).
    """
    spec = TENSOR_METHODS.get(method)
    config = method_config(method, config)
    grid = tensor_grid(axes, roi)
    if backend == "reference":
        cube = reduce_input(x, axes, method)
        _check_counts(method, config, grid)
        if method == "p3dp":
            return spec.reference(cube, grid, config, with_density=with_density)
        density_of = (lambda c: p3dp_density(c, grid, P3DPConfig())) if with_density else None
        return spec.reference(cube, grid, config, density_of)
    if backend != "torch":
        raise ConfigError(f"backend: expected 'torch' or 'reference', got {backend!r}")
    x = np.asarray(x)
    kind = _input_kind(x, axes, method)
    _check_counts(method, config, grid)
    module = tensor_module(axes, method, config, input_kind=kind, with_density=with_density, roi=roi)
    with torch.inference_mode():
        points, invalid = module(torch.as_tensor(np.ascontiguousarray(x, dtype=np.float32)))
    if int(invalid) > 0:
        check_cube(reduce_input(x, axes, method), method)  # names the first bad cell
    return points.numpy()


def tensor_module(axes: RadarAxes, method: str, config: Any = None, *, input_kind: str = "tensor",
                  with_density: bool = False, roi: Roi = PAPER_ROI) -> torch.nn.Module:
    """The exportable torch module of ``method`` for tensors on ``axes``.

    ``forward(x)`` returns ``(points, invalid_cells)``: float32 (N, 5|6) and the number
    of cells that failed validation (the runtime raises when it is not 0).
    """
    spec = TENSOR_METHODS.get(method)
    config = method_config(method, config)
    grid = tensor_grid(axes, roi)
    _check_counts(method, config, grid)
    if method == "p3dp":
        module = spec.module(grid, config, input_kind, with_density)
    else:
        density = DogDensity(1.0, 2.0, P3DPConfig().domain) if with_density else None
        module = spec.module(grid, config, input_kind, density)
    return module.eval()


def _input_kind(x: np.ndarray, axes: RadarAxes, where: str) -> str:
    d, r, a, e = axes.shape
    if x.ndim == 4 and x.shape == (d, r, a, e):
        return "tensor"
    if x.ndim == 4 and x.shape == (2, r, a, e):
        return "cube"
    reduce_input(x, axes, where)  # raises the one-line shape error
    raise InputError(f"{where}: unexpected input shape {x.shape}")  # pragma: no cover


def _check_counts(method: str, config: Any, grid: TensorGrid) -> None:
    if method == "p3dp":
        keep = config.keep_count(grid)
        if keep < 1:
            raise InputError(f"p3dp: k_percent {config.k_percent} and keep {config.keep} of {grid.roi_count} ROI cells "
                             f"keep {keep} points; raise --k-percent or --keep")
    elif method == "percentile":
        if grid.count_of(config.percent) < 1:
            raise InputError(f"percentile: {config.percent} % of {grid.roi_count} ROI cells is 0 points; raise --percent")
