"""The experiment runner's ``map_cells`` (contract 2) on a local pool or Ray.

``run_experiment(..., map_cells=cell_mapper(options))``: each cell (one training run and its
evaluation) is one item of :func:`~.mapping.map_ordered`. Cells are idempotent and cached by
their config hash, so a cell whose worker dies is simply run again, and a rerun after a failed
cell reads the finished ones back; the failed cells are named together at the end.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

from .failures import raise_failures
from .mapping import map_ordered
from .options import ScaleOptions


def _cell_name(item: Any) -> str:
    return str(getattr(item, "name", None) or item)


def cell_mapper(options: ScaleOptions) -> Callable[..., list]:
    """A ``map_cells(fn, items, progress) -> list`` (results in input order) that runs on ``options``' engine."""

    def map_cells(fn: Callable, items: Sequence, progress: Callable[..., None] | None = None) -> list:
        results = map_ordered(fn, items, progress=progress, name=_cell_name, **options.map_kwargs())
        return raise_failures(results, "cells", "the finished cells are cached: a rerun reads them back")

    return map_cells
