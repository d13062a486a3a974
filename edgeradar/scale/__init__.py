"""Scale-out: one function mapped over many items (frames, experiment cells), results in input order.

- :func:`map_ordered` (:mod:`.mapping`): in this process (one worker), a local pool of worker
  processes (:mod:`.local_pool`, the default: one worker per core) or Ray tasks on a local
  instance or an existing cluster (:mod:`.ray_tasks`). A worker that dies costs its item,
  which is retried; an item that fails for its own reason comes back as :class:`ItemFailed`
  and the others still run.
- :class:`ScaleOptions` (:mod:`.options`): what ``--workers`` and ``--ray`` / ``--ray-address`` mean,
  and what a manifest records about the engine.
- :mod:`.resume`: output folders that a rerun with the same configuration continues.
"""

from .failures import ItemFailed, ItemsFailedError, raise_failures
from .mapping import map_ordered
from .options import RAY_LOCAL, ScaleOptions

__all__ = ["ItemFailed", "ItemsFailedError", "RAY_LOCAL", "ScaleOptions", "map_ordered", "raise_failures"]
