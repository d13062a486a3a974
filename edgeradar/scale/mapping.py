"""``map_ordered``: one function over many items, in this process, a local pool or Ray; results in input order.

Contract 4 (HELPERS.md): results come back in the order of ``items`` whatever the scheduling;
an item that fails is an :class:`~.failures.ItemFailed` in its place, named, and the others are
still done; a worker that dies costs its item, which is retried ``retries`` times. The driver
keeps only what ``fn`` returns, so ``fn`` should write its large outputs itself and return a
summary (the dataset runners return a frame's manifest entry, never its tensor).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

from .failures import ItemFailed, reason_of
from .options import INLINE, ScaleOptions
from .rate import Throughput

DEFAULT_RETRIES = 2


def _inline(fn: Callable, items: Sequence, names: Sequence[str], on_done: Callable[[int, Any], None],
            progress: Callable[..., None] | None = None) -> None:
    for i, item in enumerate(items):
        if progress is not None:  # one item at a time: the bar can say which one runs
            progress(0, now=names[i])
        try:
            value = fn(item)
        except Exception as exc:  # the item's own failure; KeyboardInterrupt goes through
            value = ItemFailed(i, names[i], reason_of(exc))
        on_done(i, value)


def engine_fields(info: dict) -> dict:
    """Where work ran, from the ``info`` a :func:`map_ordered` call filled: ``engine`` and ``workers``
    (this process, one worker, where no call filled it: work done without the mapping)."""
    return {"engine": info.get("engine", INLINE), "workers": info.get("workers", 1)}


def map_ordered(fn: Callable, items: Sequence, *, workers: int | None = None, ray_address: str | None = None,
                progress: Callable[..., None] | None = None, retries: int = DEFAULT_RETRIES,
                name: Callable[[Any], str] = str, on_result: Callable[[int, Any], None] | None = None,
                info: dict | None = None, one_worker_pool: bool = False) -> list:
    """``[fn(item) for item in items]``, spread over workers; a failed item is an :class:`ItemFailed` in its place.

    ``workers``: 1 runs in this process; None = one per core. ``ray_address``: None (no Ray),
    ``"local"`` (a local Ray instance), ``"auto"`` or a cluster address. ``fn`` must be picklable
    (a top-level function or a ``functools.partial`` of one) unless it runs in this process.
    ``progress(1, per_s=.., left_s=..)`` after each item (and, in this process, ``progress(0, now=name)``
    before it); ``on_result(index, value)`` in the driver as
    each item finishes (in completion order), e.g. to journal it. ``name(item)`` names a failed item.
    ``info``, when given, receives ``engine``, ``workers``, ``processes_started`` and for Ray ``start_s``.
    ``one_worker_pool``: with ``workers=1``, one worker process rather than this process (``bench scale``).
    """
    items = list(items)
    options = ScaleOptions(workers, ray_address, one_worker_pool)
    names = [name(it) for it in items]
    results: list = [None] * len(items)
    rate = Throughput(len(items))

    def on_done(index: int, value: Any) -> None:
        results[index] = value
        if on_result is not None:
            on_result(index, value)
        if progress is not None:
            progress(1, **rate.advance())

    record = {"engine": options.engine, "workers": options.resolved_workers()}
    if options.engine == "ray":
        from .ray_tasks import map_ray

        ray_info = map_ray(fn, items, workers, ray_address, names, retries, on_done)
        record.update(ray_info)
    elif options.engine == "local" and items:
        from .local_pool import map_local_pool

        record["processes_started"] = map_local_pool(fn, items, options.resolved_workers(), names, retries, on_done)
    else:
        _inline(fn, items, names, on_done, progress)
    if info is not None:
        info.update(record)
    return results
