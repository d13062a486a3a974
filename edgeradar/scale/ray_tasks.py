"""The same per-item function as Ray tasks, on a local Ray instance or an existing cluster.

Ray is an optional extra (``pip install 'edgeradar[ray]'``): it is imported only here, and its
absence is one line (:data:`RAY_MISSING`). Each item is one task of one CPU; a task whose
worker dies (killed process, lost node) is retried by Ray itself (``max_retries``), and an
exception raised by the function is caught inside the task and comes back as the item's
:class:`~.failures.ItemFailed`, so Ray never retries an item for its own fault. At most
``2 x workers`` tasks are in flight and results are taken back as they finish: the driver
holds small results only (what a frame wrote, never its tensor).
"""

from __future__ import annotations

import os
import time
from typing import Any, Callable, Sequence

from ..errors import ConfigError
from .failures import ItemFailed, reason_of
from .options import RAY_LOCAL

RAY_MISSING = ("--ray needs Ray, which is not installed; install it with: pip install 'edgeradar[ray]' "
               "(or pip install 'ray>=2.9')")


def import_ray():
    """The ``ray`` module, or a :class:`ConfigError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError(RAY_MISSING) from None
    return ray


def _run_item(fn: Callable, item: Any) -> tuple[bool, Any]:
    try:
        return True, fn(item)
    except Exception as exc:  # the item's own failure, not a reason for Ray to retry
        return False, reason_of(exc)


def connect(ray_address: str, workers: int | None) -> tuple[Any, bool, float]:
    """``(ray, started_here, seconds)``: a local instance of ``workers`` CPUs, or a connection to a cluster."""
    ray = import_ray()
    t0 = time.perf_counter()
    if ray.is_initialized():
        return ray, False, 0.0
    if ray_address == RAY_LOCAL:
        ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    else:
        ray.init(address=ray_address, log_to_driver=False, configure_logging=False)
    return ray, True, time.perf_counter() - t0


def map_ray(fn: Callable, items: Sequence, workers: int | None, ray_address: str, names: Sequence[str],
            retries: int, on_done: Callable[[int, Any], None]) -> dict:
    """Run ``fn`` on every item as Ray tasks; ``on_done(index, result_or_ItemFailed)`` as each finishes.

    Returns ``{"workers": CPUs used, "start_s": seconds to start or join Ray}``.
    """
    ray, started_here, start_s = connect(ray_address, workers)
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        slots = max(1, min(workers or cpus, cpus) if ray_address == RAY_LOCAL else (workers or cpus))
        task = ray.remote(num_cpus=1, max_retries=retries, retry_exceptions=False)(_run_item)
        fn_ref = ray.put(fn)
        pending: dict = {}
        next_item = 0
        while next_item < len(items) or pending:
            while next_item < len(items) and len(pending) < 2 * slots:
                pending[task.remote(fn_ref, items[next_item])] = next_item
                next_item += 1
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i = pending.pop(ref)
                try:
                    ok, value = ray.get(ref)
                except ray.exceptions.RayError as exc:  # the worker or node died more than max_retries times
                    on_done(i, ItemFailed(i, names[i], f"Ray task failed after {retries} retries: "
                                                       f"{reason_of(exc).splitlines()[0][:300]}"))
                    continue
                on_done(i, value if ok else ItemFailed(i, names[i], value))
        return {"workers": slots, "start_s": start_s}
    finally:
        if started_here:
            ray.shutdown()
