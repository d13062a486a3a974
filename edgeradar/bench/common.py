"""Timing helpers shared by the benchmarks."""

from __future__ import annotations

import statistics
import time
from typing import Callable

from ..errors import ConfigError


def time_ms(fn: Callable[[], object], repeat: int = 5, warmup: int = 1) -> dict:
    """Median / min / max wall time of ``fn()`` in milliseconds over ``repeat`` runs after ``warmup``."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000)
    return {"median_ms": statistics.median(times), "min_ms": min(times), "max_ms": max(times), "runs": repeat}


def interleaved(contenders: dict, repeat: int, warmup: int = 3) -> dict:
    """Median / min / max ms of each of ``contenders`` (name -> fn), run in turn A B C A B C ... so that
    the machine's drift hits all alike."""
    if repeat < 1:
        raise ConfigError(f"bench: --repeat must be at least 1, got {repeat}")
    for _ in range(warmup):
        for fn in contenders.values():
            fn()
    times = {name: [] for name in contenders}
    for _ in range(repeat):
        for name, fn in contenders.items():
            t0 = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - t0) * 1000)
    return {name: {"median_ms": statistics.median(t), "min_ms": min(t), "max_ms": max(t)} for name, t in times.items()}


def machine_info() -> dict:
    """The runtime's timing environment (versions, source hash, machine) plus torch's version and threads."""
    import torch
    from edgeradar_runtime import timing_environment

    return {**timing_environment(), "torch": torch.__version__, "torch_threads": torch.get_num_threads()}
