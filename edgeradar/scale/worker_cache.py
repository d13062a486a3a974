"""What a worker process loads once per run (a dataset listing, a model) and reuses for every item it gets.

Keyed by a run id that the driver draws per run: a worker serving a new run (or this process,
when it runs items itself, on a later call) starts afresh instead of reusing another run's
dataset listing or model. One run's entry is kept at a time.
"""

from __future__ import annotations

from typing import Any, Callable

_LOADED: dict[str, Any] = {}


def per_run(run_id: str, load: Callable[[], Any]) -> Any:
    if run_id not in _LOADED:
        _LOADED.clear()
        _LOADED[run_id] = load()
    return _LOADED[run_id]
