"""The C library's Python binding, if it is built: imported lazily so that its absence is a reason, not an error.

``edgeradar_runtime.clib`` (ctypes over ``runtime/build/libedgeradar.so``) is part of the
C side; until it is installed, or while the library is not built, :func:`c_pipeline_class`
returns ``None`` and a one-line reason that bench and check print instead of C figures.
"""

from __future__ import annotations


def c_pipeline_class():
    """``(CPipeline, None)`` when the C library can be used, else ``(None, reason)``."""
    try:
        from . import clib
    except ImportError as exc:
        if "clib" in str(exc):
            return None, "the C library's binding edgeradar_runtime/clib.py is not installed"
        return None, f"the C library's binding edgeradar_runtime.clib cannot be imported ({exc})"
    if not clib.available():
        return None, clib.unavailable_reason()
    return clib.CPipeline, None


def c_library_sha256() -> str:
    """SHA-256 of the C library file the binding loads (call once :func:`c_pipeline_class` found it usable)."""
    from . import clib
    from .bundle_format import file_sha256

    return file_sha256(clib.library_path())


def open_c_pipeline(c_class, bundle, providers: list[str], threads: int | None):
    """Open a C pipeline with the same providers and threads as the Python one.

    ``CPipeline(bundle, providers=..., threads=...)`` when the binding takes them (the C
    library's ``er_pipeline_open_with`` options); otherwise ``CPipeline(bundle)`` with
    ``EDGERADAR_PROVIDERS`` / ``EDGERADAR_THREADS`` set for that call (what
    ``er_pipeline_open`` reads, docs/runtime.md) and restored after.
    """
    import inspect
    import os

    from .providers import PROVIDERS_ENV, THREADS_ENV

    try:
        params = inspect.signature(c_class).parameters
    except (TypeError, ValueError):
        params = {}
    if "providers" in params and "threads" in params:
        return c_class(str(bundle), providers=providers, threads=threads)
    saved = {k: os.environ.get(k) for k in (PROVIDERS_ENV, THREADS_ENV)}
    os.environ[PROVIDERS_ENV] = ",".join(providers)
    if threads:
        os.environ[THREADS_ENV] = str(threads)
    else:
        os.environ.pop(THREADS_ENV, None)
    try:
        return c_class(str(bundle))
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
