"""Peak resident memory of this process, which a worker reports with each result.

On Linux it is ``VmHWM`` of ``/proc/self/status``: the high-water mark of this process's own
address space. ``ru_maxrss`` would not do for a worker: Linux carries it across ``fork`` and
``exec``, so a spawned worker would report at least the driver's size when it was started.
Elsewhere ``ru_maxrss`` is the fallback.
"""

from __future__ import annotations

import resource
import sys


def peak_rss_mb() -> float:
    """Peak resident set of this process in MB (1e6 bytes)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024 / 1e6  # kB
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux, bytes on macOS
    return peak / 1e6 if sys.platform == "darwin" else peak * 1024 / 1e6
