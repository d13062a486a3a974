"""``edgeradar experiment tensor|points``: every cell of a paper table, at every seed, into one folder.

:func:`run_experiment` prepares the data (simulated, or the user's train/test split), preprocesses
each split once per method, builds one :class:`~.spec.CellSpec` per (row, seed), hands them to
``map_cells`` (sequential by default; a pool or Ray map has the same signature) and aggregates
the cells into rows. The folder (``out``) is the experiment's cache: rerun with the same
arguments, it reads finished cells back; interrupted, it resumes. Another experiment's folder
(another table or data) is refused. The result's JSON is described in docs/experiments.md
("The folder, resuming, JSON").
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from pathlib import Path
from typing import Callable, Sequence

from .. import __version__
from .._io import check_output, write_json, write_text
from ..errors import OutputError
from ..profile.run import FIELD_UNITS
from .aggregate import aggregate_rows, fps_machines_note
from .cells import FPS_BASIS, run_cell
from .data import data_fingerprints, simulated_splits, user_splits
from .paper import check_claims
from .spec import CellSpec, RunSizes, table_rows
from ..scale.cells import engine_record
from ..scale.failures import ItemFailed, raise_failures, reason_of
from .table import markdown_table

EXPERIMENT_FILE = "experiment.json"
ROWS_FILE = "rows.json"
TABLE_FILE = "table.md"
FORMAT = "edgeradar-experiment/1"


def sequential_map(fn: Callable, items: Sequence, progress: Callable[..., None] | None = None) -> list:
    """``[fn(item) for item in items]``, saying which item runs (``progress(0, now=..)``) and when it is done."""
    out = []
    for item in items:
        if progress:
            progress(0, now=str(item))
        out.append(fn(item))
        if progress:
            progress(1, done=str(item))
    return out


def _identity(table: str, data: Path | None, sizes: RunSizes) -> dict:
    """What makes two runs the same experiment (seeds and training sizes may differ: cells are keyed apart)."""
    if data is not None:
        source = {"source": "user", "path": str(Path(data).resolve())}
    else:
        source = {"source": "simulated", **{k: getattr(sizes, k) for k in
                                            ("train_sequences", "train_frames_per_sequence", "test_sequences",
                                             "test_frames_per_sequence")}}
    return {"format": FORMAT, "table": table, "data": source}


def _claim_folder(out: Path, identity: dict, data: Path | None) -> None:
    """Refuse a folder that is not this experiment's; mark a new one as this experiment's."""
    check_output(out, force=True, inputs=[data])  # never the input nor inside it; writable
    marker = out / EXPERIMENT_FILE
    if out.exists():
        if not marker.is_file():
            raise OutputError(f"{out} exists and is not an experiment folder; choose another --out")
        held = json.loads(marker.read_text())
        if held != identity:
            raise OutputError(f"{out} holds another experiment ({held.get('table')}, data {held.get('data')}); "
                              f"choose another --out (the same arguments resume this one)")
        return
    out.mkdir(parents=True)
    write_json(marker, identity)


def _as_failure(index: int, spec: CellSpec, cell):
    """A cell's result as it is, or whatever a map put in its place as an :class:`ItemFailed` naming the cell."""
    if isinstance(cell, (dict, ItemFailed)):
        return cell
    return ItemFailed(index, str(spec), reason_of(cell) if isinstance(cell, BaseException) else str(cell))


def _describe_data(identity: dict, train: Path, test: Path) -> str:
    src = identity["data"]
    if src["source"] == "user":
        return f"user data {train} / {test}"
    return (f"simulated: train {src['train_sequences']} x {src['train_frames_per_sequence']} frames, test "
            f"{src['test_sequences']} x {src['test_frames_per_sequence']} frames (other scenes), sequences in "
            f"K-Radar's seven weather conditions in turn")


def run_experiment(table: str, out: str | Path, *, seeds: Sequence[int] = (0, 1, 2), sizes: RunSizes = RunSizes(),
                   data: str | Path | None = None, models: list[str] | None = None,
                   preprocess: list[str] | None = None, map_cells: Callable = sequential_map,
                   progress: Callable[..., None] | None = None, retime: bool = False) -> dict:
    """Run (or resume) the ``table`` experiment in ``out``; returns the result (also ``out/rows.json``).

    ``progress(n, **fields)`` is called with ``n = 0`` and ``now=..`` while the data is made and
    each cell starts, and with ``n = 1`` as each cell finishes (``len(seeds) x rows`` in all).
    ``retime``: time every row's bundle again (its measured cell), reading the rest back.
    """
    t0 = time.perf_counter()
    rows = table_rows(table, models, preprocess)  # unknown names are refused before anything runs
    if not seeds or len(set(seeds)) != len(seeds):
        raise OutputError(f"experiment: seeds must be distinct and at least one, got {list(seeds)}")
    out = Path(out)
    data = Path(data) if data is not None else None
    train, test = user_splits(data, table) if data is not None else (None, None)
    identity = _identity(table, data, sizes)
    _claim_folder(out, identity, data)
    if data is None:
        train, test = simulated_splits(out, table, sizes, progress)
    fingerprints = data_fingerprints(train, test, sorted({p for _, p in rows}), out, progress)
    specs = [CellSpec.build(table, m, p, seed, sizes, train, test, fingerprints[p], measure=seed == seeds[0])
             for seed in seeds for m, p in rows]  # seed-major: the first seed's table is complete first
    # a cluster's cells run on any node: a timing made on another node is kept (its timed_with says where)
    one_machine = getattr(map_cells, "one_machine", True)
    cells = map_cells(functools.partial(run_cell, work_dir=out, retime=retime, one_machine=one_machine), specs,
                      progress)
    # a pool map puts a failure in the cell's place (ours an ItemFailed, another map maybe its exception);
    # finished cells stay cached for the rerun
    raise_failures([_as_failure(i, spec, cell) for i, (spec, cell) in enumerate(zip(specs, cells))],
                   "experiment cells", f"the others are kept in {out}; rerun to retry these", shown=None)
    aggregated = aggregate_rows(cells, rows)
    result = {"table": table, "seeds": list(seeds), "rows": aggregated, "fps_basis": FPS_BASIS,
              "units": {**FIELD_UNITS, "spread": "sample standard deviation across seeds (null with one seed)"},
              "claims": check_claims(table, aggregated), "sizes": dataclasses.asdict(sizes),
              "data": {**identity["data"], "train": str(train), "test": str(test),
                       "description": _describe_data(identity, train, test)},
              "cells": len(cells), "cells_cached": sum(bool(c.get("cached")) for c in cells),
              "cells_retimed": sum(bool(c.get("retimed")) for c in cells),
              "wall_seconds": time.perf_counter() - t0, "out": str(out), "edgeradar_version": __version__,
              **engine_record(map_cells)}
    if result["workers"] > 1:  # said beside the FPS column: the cells shared the cores while one was timed
        result["fps_alongside"] = (f"{result['workers']} cells ran side by side ({result['engine']}): a cell's FPS "
                                   f"was measured while others ran; --workers 1 measures each alone")
    mixed = fps_machines_note(aggregated)
    if mixed:  # said beside the FPS column, as fps_alongside
        result["fps_machines"] = mixed
    write_json(out / ROWS_FILE, result)
    write_text(out / TABLE_FILE, markdown_table(result))
    return result
