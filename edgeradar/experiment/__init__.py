"""The paper's two tables on simulated (or the user's) data with one command, with seeds and spreads.

- :mod:`.spec`: the tables' rows, the run sizes (``QUICK_SIZES``, ``FULL_SIZES``), :class:`CellSpec`
- :mod:`.cells`: :func:`run_cell`, one cell (train, evaluate, export, FPS, profile), cached by config hash
- :mod:`.runner`: :func:`run_experiment` with a pluggable ``map_cells`` (:func:`sequential_map`)
- :mod:`.aggregate`: mean, spread and which differences exceed the spread
- :mod:`.paper`, :mod:`.table`: the paper's numbers and claims; the table in the paper's shape
"""

from .cells import run_cell
from .runner import run_experiment, sequential_map
from .spec import FULL_SEEDS, FULL_SIZES, QUICK_SEEDS, QUICK_SIZES, TABLES, CellSpec, RunSizes

__all__ = ["FULL_SEEDS", "FULL_SIZES", "QUICK_SEEDS", "QUICK_SIZES", "TABLES", "CellSpec", "RunSizes", "run_cell",
           "run_experiment", "sequential_map"]
