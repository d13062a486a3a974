"""What a timing was measured with: this runtime (version and source), its libraries, the machine.

:func:`timing_environment` is recorded by ``edgeradar-runtime bench`` (``"machine"`` in its JSON)
and compared by whoever caches a timing (``edgeradar experiment``): a figure measured by another
runtime, library or machine is measured again rather than reused. The runtime's source is
hashed, not only its version, because the version moves with releases and the code between them.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
from pathlib import Path

import numpy as np

from . import __version__

PACKAGE_DIR = Path(__file__).resolve().parent


def source_sha256(package_dir: str | Path = PACKAGE_DIR) -> str:
    """SHA-256 over the package's Python files (each one's name and bytes, in name order)."""
    digest = hashlib.sha256()
    for path in sorted(Path(package_dir).glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def cpu_model() -> str | None:
    """The processor's model name (Linux ``/proc/cpuinfo``), else what ``platform`` knows, else None."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


@functools.lru_cache(maxsize=1)
def _source_sha256_once() -> str:
    return source_sha256()   # the files of a running process do not change under it (reinstall: a new process)


def timing_environment() -> dict:
    """The runtime, libraries and machine a benchmark ran on (strict-JSON values)."""
    import onnxruntime as ort

    return {"edgeradar_runtime": __version__, "runtime_source_sha256": _source_sha256_once(),
            "onnxruntime": ort.__version__, "numpy": np.__version__, "python": platform.python_version(),
            "platform": platform.platform(), "cpu_model": cpu_model(), "cpus": os.cpu_count()}
