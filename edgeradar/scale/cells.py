"""The experiment runner's ``map_cells`` (contract 2) on a local pool or Ray.

``run_experiment(..., map_cells=CellMapper(options))``: each cell (one training run, its
evaluation and, for the first seed, its FPS benchmark) is one item of
:func:`~.mapping.map_ordered`. Cells are idempotent and cached by their config hash, so a cell
whose worker dies is run again, and a rerun after a failed cell reads the finished ones back.
A cell that fails comes back as an :class:`~.failures.ItemFailed` in its place (``str()`` is
its reason), which the runner names at the end.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

from .mapping import engine_fields, map_ordered
from .options import ScaleOptions

ONE_PROCESS = engine_fields({})  # where work ran when nothing reported otherwise


def _cell_name(item: Any) -> str:
    return str(getattr(item, "name", None) or item)


class CellMapper:
    """``map_cells(fn, items, progress) -> list`` in input order on ``options``' engine; ``record`` says where."""

    def __init__(self, options: ScaleOptions):
        self.options = options
        self.record: dict = dict(ONE_PROCESS)

    @property
    def one_machine(self) -> bool:
        """Whether the cells all run here (the runner compares a cached timing's machine only then)."""
        return self.options.one_machine

    def __call__(self, fn: Callable, items: Sequence, progress: Callable[..., None] | None = None) -> list:
        info: dict = {}
        results = map_ordered(fn, items, progress=progress, name=_cell_name, info=info, **self.options.map_kwargs())
        self.record = engine_fields(info)
        return results


def engine_record(map_cells: Callable) -> dict:
    """Where the cells ran: a :class:`CellMapper`'s record, else one process (``sequential_map``)."""
    return dict(getattr(map_cells, "record", ONE_PROCESS))
