"""What ``--workers N``, ``--ray`` and ``--ray-address ADDR`` mean: their one home.

- no option: a local pool of worker processes, one per core (``os.cpu_count()``);
- ``--workers 1``: everything in this process (the one-process run the others are held to);
- ``--ray``: Ray tasks on a local Ray instance started for the run (``--workers`` CPUs);
- ``--ray-address ADDR`` (implies ``--ray``): an existing cluster, ``auto`` (the one this machine
  belongs to) or an address such as ``ray://head:10001``; ``--workers`` then caps the tasks in flight
  (default: the cluster's CPUs).
"""

from __future__ import annotations

import dataclasses
import os

from ..errors import ConfigError

RAY_LOCAL = "local"  # ray_address of a local instance started for the run
INLINE, LOCAL_POOL, RAY = "inline", "local", "ray"  # engine names, as manifests record them


def default_workers() -> int:
    return os.cpu_count() or 1


@dataclasses.dataclass(frozen=True)
class ScaleOptions:
    """``workers``: None = one per core (local) or the cluster's CPUs (Ray); ``ray_address``: None = no Ray."""

    workers: int | None = None
    ray_address: str | None = None
    one_worker_pool: bool = False  # bench scale: one worker process instead of this process, to compare pools

    def __post_init__(self):
        if self.workers is not None and (isinstance(self.workers, bool) or not isinstance(self.workers, int)
                                         or self.workers < 1):
            raise ConfigError(f"--workers expects a whole number >= 1, got {self.workers!r}")
        if self.ray_address is not None and not str(self.ray_address).strip():
            raise ConfigError("--ray-address expects 'auto' or an address such as ray://head:10001, got ''")

    @classmethod
    def from_cli(cls, workers: int | None, ray: bool, ray_address: str | None) -> "ScaleOptions":
        address = ray_address if ray_address is not None else (RAY_LOCAL if ray else None)
        return cls(workers, address)

    @classmethod
    def for_experiment(cls, workers: int | None, ray: bool, ray_address: str | None) -> "ScaleOptions":
        """As :meth:`from_cli`, but one cell at a time unless ``--workers`` or Ray is asked for: a cell
        measures its row's FPS, which needs the machine to itself."""
        asked = workers is not None or ray or ray_address is not None
        return cls.from_cli(workers if asked else 1, ray, ray_address)

    @property
    def engine(self) -> str:
        if self.ray_address is not None:
            return RAY
        return INLINE if self.resolved_workers() == 1 and not self.one_worker_pool else LOCAL_POOL

    @property
    def one_machine(self) -> bool:
        """Whether the work runs on this machine only: no Ray, or a local Ray instance started for the run."""
        return self.ray_address in (None, RAY_LOCAL)

    def resolved_workers(self) -> int:
        """Workers of a local run; a Ray cluster's count is known only once connected (see ``record``)."""
        return self.workers if self.workers is not None else default_workers()

    def record(self, workers_used: int | None = None) -> dict:
        """What a manifest says about the run: ``{"engine", "workers"}`` (and the Ray address when given)."""
        rec = {"engine": self.engine, "workers": workers_used if workers_used is not None else self.resolved_workers()}
        if self.ray_address is not None and self.ray_address != RAY_LOCAL:
            rec["ray_address"] = self.ray_address
        return rec

    def check_available(self) -> None:
        """Refuse ``--ray`` before any work when Ray is not installed (one line saying how to install it)."""
        if self.ray_address is not None:
            from .ray_tasks import import_ray

            import_ray()

    def map_kwargs(self) -> dict:
        return {"workers": self.workers, "ray_address": self.ray_address, "one_worker_pool": self.one_worker_pool}
