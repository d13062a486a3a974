"""Torch ops written for the ONNX graphs they export to (measured in onnxruntime, CPU)."""

from __future__ import annotations

import torch


def take(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``values[index]`` along the first axis.

    ``values[index]`` exports as ``GatherND``; a vector is taken with ``GatherElements``,
    anything else with ``Gather``. Measured on 211,776 indices into 665k cells: GatherND
    ~5x and Gather ~3x slower than GatherElements (Gather copies each element by itself).
    """
    if values.dim() == 1:
        return torch.gather(values, 0, index)
    return torch.index_select(values, 0, index)
