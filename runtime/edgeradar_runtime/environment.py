"""What a timing was measured with: this runtime (version and source), its libraries, the machine.

:func:`timing_environment` is recorded by ``edgeradar-runtime bench`` (``"machine"`` in its JSON)
and compared by whoever caches a timing (``edgeradar experiment``, through
:func:`same_environment`): a figure measured by another runtime, library or machine is measured
again rather than reused. The runtime's source is hashed, not only its version, because the
version moves with releases and the code between them. The hash is taken when the package is
imported, so it names the code this process runs even if the files are edited under it.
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
# what a timing's code is: another value of any of these is another runtime
SOFTWARE_KEYS = ("edgeradar_runtime", "runtime_source_sha256", "onnxruntime", "numpy", "python")
# what a timing's machine is
MACHINE_KEYS = ("platform", "cpu_model", "cpus")


def source_sha256(package_dir: str | Path = PACKAGE_DIR) -> str | None:
    """SHA-256 over the package's modules (each ``*.py`` file's name and bytes, in name order), or None where
    there are none to read (a zipped or frozen install). Editor files such as ``.#bench.py`` are not modules."""
    modules = sorted(p for p in Path(package_dir).glob("*.py") if p.stem.isidentifier() and p.is_file())
    if not modules:
        return None
    digest = hashlib.sha256()
    for path in modules:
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


RUNTIME_SOURCE_SHA256 = source_sha256()  # at import: the code this process runs


def timing_environment() -> dict:
    """The runtime, libraries and machine a benchmark runs on: :data:`SOFTWARE_KEYS` and
    :data:`MACHINE_KEYS` (strict-JSON values). A new dict each call, of values read once per process."""
    return dict(_environment_once())


@functools.lru_cache(maxsize=1)
def _environment_once() -> dict:
    import onnxruntime as ort

    return {"edgeradar_runtime": __version__, "runtime_source_sha256": RUNTIME_SOURCE_SHA256,
            "onnxruntime": ort.__version__, "numpy": np.__version__, "python": platform.python_version(),
            "platform": platform.platform(), "cpu_model": cpu_model(), "cpus": os.cpu_count()}


def same_environment(recorded, machine: bool = True) -> bool:
    """Whether ``recorded`` (a benchmark's ``machine``) names this process's runtime and libraries and, with
    ``machine``, this machine. Anything that is not such a record (None, from before it was kept) is not."""
    if not isinstance(recorded, dict):
        return False
    now = timing_environment()
    return all(recorded.get(k) == now[k] for k in SOFTWARE_KEYS + (MACHINE_KEYS if machine else ()))
