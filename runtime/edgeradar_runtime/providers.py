"""onnxruntime execution providers and session options, chosen by the caller.

``providers`` is a list of onnxruntime provider names (``"CPUExecutionProvider"``,
``"CUDAExecutionProvider"``, ``"TensorrtExecutionProvider"``, ...) or their short forms
(``cpu``, ``cuda``, ``tensorrt``), in order of preference. ``None`` reads the environment
variable :data:`PROVIDERS_ENV` (a comma list, the same variable the C library reads), and
without it the CPU. A provider this onnxruntime build lacks is a
:class:`~edgeradar_runtime.errors.RuntimeInputError` naming the ones it has; the CPU
provider is appended last (unless listed) as onnxruntime's fallback for nodes the others cannot run.

``threads`` (intra-op threads) ``None`` reads :data:`THREADS_ENV`, and without it lets
onnxruntime use all cores.
"""

from __future__ import annotations

import os

from .errors import RuntimeInputError

PROVIDERS_ENV = "EDGERADAR_PROVIDERS"
THREADS_ENV = "EDGERADAR_THREADS"
CPU = "CPUExecutionProvider"
SHORT_NAMES = {"cpu": CPU, "cuda": "CUDAExecutionProvider", "tensorrt": "TensorrtExecutionProvider",
               "trt": "TensorrtExecutionProvider", "openvino": "OpenVINOExecutionProvider",
               "rocm": "ROCMExecutionProvider", "coreml": "CoreMLExecutionProvider"}


def _split(text: str) -> list[str]:
    return [p.strip() for p in text.split(",") if p.strip()]


def resolve_providers(providers=None) -> list[str]:
    """The onnxruntime provider list for ``providers`` (see the module docstring)."""
    import onnxruntime as ort

    where = "providers"
    if providers is None:
        env = os.environ.get(PROVIDERS_ENV, "")
        providers, where = (_split(env), PROVIDERS_ENV) if env.strip() else ([CPU], "providers")
    elif isinstance(providers, str):
        providers = _split(providers)
    if not providers or not all(isinstance(p, str) for p in providers):
        raise RuntimeInputError(f"{where}: expected a list of provider names, got {providers!r}")
    available = ort.get_available_providers()
    names = [SHORT_NAMES.get(p.lower(), p) for p in providers]
    missing = [p for p in names if p not in available]
    if missing:
        raise RuntimeInputError(f"{where}: {', '.join(missing)} not in this onnxruntime build "
                                f"(onnxruntime {ort.__version__} has {', '.join(available)})")
    out = list(dict.fromkeys(names))
    return out if CPU in out else out + [CPU]


def resolve_threads(threads=None) -> int | None:
    """Intra-op thread count: ``threads``, else :data:`THREADS_ENV`, else ``None`` (onnxruntime's default)."""
    where = "threads"
    if threads is None:
        env = os.environ.get(THREADS_ENV, "").strip()
        if not env:
            return None
        where = THREADS_ENV
        try:
            threads = int(env)
        except ValueError:
            raise RuntimeInputError(f"{THREADS_ENV}: {env!r} is not an integer") from None
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise RuntimeInputError(f"{where}: {threads!r}; expected a positive integer (intra-op threads)")
    return threads


def session_options(threads: int | None):
    """onnxruntime session options of every edgeradar session: all graph optimisations, ``threads``
    intra-op threads (None: onnxruntime's default), and no spin-waiting.

    Spinning is off (as in the C library): after a run, spinning intra-op threads keep a core
    busy for a while. Measured on the 2-core machine (docs/export.md#speed), an ``np.sum`` right
    after a spinning P3DP session took 75 ms instead of 40 (so a memory pass timed between frames
    looked slower than it is), and the loaded machine ran the graph itself slower (103 vs 75 ms);
    on a vehicle computer spinning threads take the cores from the other processes.
    """
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    if threads:
        opts.intra_op_num_threads = threads
    return opts
