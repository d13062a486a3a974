"""Item functions the scale tests map (top-level, so that worker processes can unpickle them)."""

from __future__ import annotations

import os
from pathlib import Path


def square(x: int) -> int:
    return x * x


def pid_of(x: int) -> tuple[int, int]:
    return x, os.getpid()


def fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError(f"item {x} is corrupt")
    return x * x


def die_once(arg: tuple[int, str]) -> int:
    """Kills its own worker process the first time it sees item 2 (a marker file says it did)."""
    x, marker_dir = arg
    marker = Path(marker_dir) / f"died-{x}"
    if x == 2 and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(9)
    return x * 10


def always_die(arg: tuple[int, str]) -> int:
    x, _ = arg
    if x == 1:
        os._exit(9)
    return x
