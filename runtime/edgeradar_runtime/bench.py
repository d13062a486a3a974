"""``edgeradar-runtime bench BUNDLE``: per-stage latency, FPS and peak memory, Python and C side by side.

:func:`bench_bundle` returns the JSON object the profiler (``edgeradar profile --measured``)
and the real-time work read (the shape is fixed in docs/runtime.md). For each path
(Python :class:`~.pipeline.Pipeline`; the C pipeline when ``libedgeradar.so`` is built):

- ``warmup`` untimed frames, a ``reset()``, then ``frames`` timed frames from the start of the
  same input sequence (the warmup frames are its first frames, not a prefix the timed run skips),
  the same inputs for both paths; so on a bundle's reference frames the timed run is the sequence
  ``check`` replays and ``boxes`` is the reference's box count over those frames;
- per stage (``preprocess``, ``detector``, ``postprocess``: what each path reports for its
  last call) and ``total`` (wall time of the whole call, input checks included): the median
  and the 99th percentile (numpy's linear interpolation) in milliseconds;
- ``fps``: timed frames over the sum of their ``total`` times;
- ``peak_rss_mb``: the peak resident memory of the process while the path opened the bundle
  and ran (Linux: the high-water mark is reset before each path through
  ``/proc/self/clear_refs``; elsewhere the process peak so far, said in ``peak_rss_scope``);
- ``boxes``: boxes over all timed frames;
- ``machine``: the runtime (version and a hash of its Python source), libraries and machine that ran it
  (:func:`~.environment.timing_environment`), so a cached timing can tell it was made by another; the C
  path adds ``library_sha256``, the SHA-256 of the C library it loaded.

Inputs: the bundle's reference frames when it holds some (cycled; point frames shifted in
time so that timestamps keep increasing), otherwise synthetic frames of the manifest's
declared shape (a full-size bundle gets a full-size (64, 256, 107, 37) tensor): exponential
power for tensors, ``max_points`` points spread over the ROI for point bundles.
``input.source`` says which. For tensor bundles, ``memory_pass_ms`` is the median time of one
``np.sum`` over the same input tensor, timed in the same run between the Python path's frames:
the cost of reading the input once, the yardstick for the other figures.
"""

from __future__ import annotations

import resource
import sys
import time
from pathlib import Path

import numpy as np

from .bundle_format import bundle_precision, read_manifest
from .environment import timing_environment
from .errors import RuntimeInputError
from .native import c_library_sha256, c_pipeline_class, open_c_pipeline
from .pipeline import STAGES, Pipeline
from .providers import resolve_providers, resolve_threads
from .reference import ReferenceFrame, read_reference, run_frame

DEFAULT_FRAMES = 10      # timed frames, and untimed ones before them: the bench's, the op profile's, the CLI's
DEFAULT_WARMUP = 2
SYNTHETIC_SEED = 0
FRAME_PERIOD_S = 0.1     # synthetic point frames: 10 Hz
EGO_SPEED_MPS = 10.0     # synthetic point frames: straight ahead


def _reset_peak_rss() -> bool:
    """Reset the kernel's resident-memory high-water mark (Linux >= 4.0); False where not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def _peak_rss_mb() -> float:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1 << 20) if sys.platform == "darwin" else peak / 1024


def _synthetic_frames(manifest: dict, n: int) -> list[ReferenceFrame]:
    rng = np.random.default_rng(SYNTHETIC_SEED)
    pre = manifest["preprocess"]
    if pre["kind"] == "tensor":
        tensor = rng.exponential(1.0, size=tuple(pre["shape"])).astype(np.float32)
        return [ReferenceFrame(tensor=tensor)]
    roi = manifest.get("roi", {})
    lo = [roi.get("x_min_m", 0.0), roi.get("y_min_m", -16.0), roi.get("z_min_m", -2.0)]
    hi = [roi.get("x_max_m", 73.0), roi.get("y_max_m", 16.0), roi.get("z_max_m", 6.0)]
    frames = []
    for i in range(n):
        xyz = rng.uniform(lo, hi, size=(pre["max_points"], 3))
        pts = np.column_stack([xyz, rng.normal(0, 5, (len(xyz), 1)), rng.normal(0, 2, (len(xyz), 1))])
        pose = np.eye(4)
        pose[0, 3] = EGO_SPEED_MPS * FRAME_PERIOD_S * i
        frames.append(ReferenceFrame(points=pts.astype(np.float32), pose=pose, timestamp=FRAME_PERIOD_S * i))
    return frames


def bench_inputs(bundle: Path, manifest: dict, n: int) -> tuple[list[ReferenceFrame], str]:
    """``n`` input frames (reference frames cycled, else synthetic) and where they came from."""
    if manifest.get("reference", {}).get("frames"):
        ref, _ = read_reference(bundle, manifest)
        source = "reference frames"
    else:
        ref = _synthetic_frames(manifest, n)
        source = "synthetic"
    if manifest["preprocess"]["kind"] == "tensor":
        return [ref[i % len(ref)] for i in range(n)], source
    span = ref[-1].timestamp - ref[0].timestamp + FRAME_PERIOD_S
    return [ReferenceFrame(points=ref[i % len(ref)].points, pose=ref[i % len(ref)].pose,
                           timestamp=ref[i % len(ref)].timestamp + span * (i // len(ref))) for i in range(n)], source


def check_counts(where: str, frames, warmup) -> None:
    """Refuse a frame count below 1 or a warm-up count below 0 (one line naming ``where``)."""
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
        raise RuntimeInputError(f"{where}: frames {frames!r}; expected a positive integer")
    if isinstance(warmup, bool) or not isinstance(warmup, int) or warmup < 0:
        raise RuntimeInputError(f"{where}: warmup {warmup!r}; expected an integer >= 0")


def bench_setup(where: str, bundle, frames, warmup, providers, threads) -> tuple:
    """Checked arguments of a benchmark run: (bundle, manifest, kind, providers, threads, inputs, source)."""
    check_counts(where, frames, warmup)
    bundle = Path(bundle)
    manifest = read_manifest(bundle)
    inputs, source = bench_inputs(bundle, manifest, max(warmup, frames))
    return (bundle, manifest, manifest["preprocess"]["kind"], resolve_providers(providers), resolve_threads(threads),
            inputs, source)


def time_memory_pass(tensor: np.ndarray) -> float:
    """Milliseconds of one ``np.sum`` over ``tensor``: the memory pass."""
    t0 = time.perf_counter()
    np.sum(tensor)
    return 1e3 * (time.perf_counter() - t0)


def _summary(values_ms) -> dict:
    v = np.asarray(values_ms, dtype=np.float64)
    return {"median_ms": float(np.median(v)), "p99_ms": float(np.percentile(v, 99))}


def _stage_ms(pipe, det) -> dict:
    """What a path reports for its last call: the C pipeline's ``stage_ms``, or the Detections' milliseconds."""
    ms = getattr(pipe, "stage_ms", None) or det.milliseconds
    return {s: float(ms[s]) for s in STAGES}


def timed_frames(pipe, kind: str, inputs: list[ReferenceFrame], warmup: int, frames: int):
    """Run the first ``warmup`` frames, reset the history, then yield ``(frame, detections, ms)``
    for the first ``frames`` frames: from the sequence's start again, so the history is the reference's."""
    for frame in inputs[:warmup]:
        run_frame(pipe, kind, frame)
    pipe.reset()
    for frame in inputs[:frames]:
        t0 = time.perf_counter()
        det = run_frame(pipe, kind, frame)
        yield frame, det, 1e3 * (time.perf_counter() - t0)


def _run_path(open_pipe, kind: str, inputs: list[ReferenceFrame], warmup: int, frames: int,
              memory_pass: list | None) -> dict:
    scoped = _reset_peak_rss()
    pipe = open_pipe()
    try:
        stages = {s: [] for s in STAGES + ("total",)}
        boxes = 0
        for frame, det, total_ms in timed_frames(pipe, kind, inputs, warmup, frames):
            stages["total"].append(total_ms)
            for s, ms in _stage_ms(pipe, det).items():
                stages[s].append(ms)
            boxes += len(det.scores)
            if memory_pass is not None:
                memory_pass.append(time_memory_pass(frame.tensor))
        peak = _peak_rss_mb()
    finally:
        pipe.close()
    return {"stages": {s: _summary(v) for s, v in stages.items()}, "fps": 1e3 * len(stages["total"]) /
            float(np.sum(stages["total"])), "peak_rss_mb": peak, "boxes": boxes, "_scoped": scoped}


def bench_bundle(bundle: str | Path, frames: int = DEFAULT_FRAMES, warmup: int = DEFAULT_WARMUP, providers=None, threads: int | None = None,
                 use_c: bool | None = None) -> dict:
    """Benchmark ``bundle`` (see the module docstring); ``use_c`` None: the C path when it is built."""
    bundle, manifest, kind, providers, threads, inputs, source = bench_setup("bench", bundle, frames, warmup,
                                                                            providers, threads)
    environment = timing_environment()   # before the timed runs: what is timed is what was loaded
    memory_pass = [] if kind == "tensor" else None
    paths = {"python": _run_path(lambda: Pipeline(bundle, providers, threads), kind, inputs, warmup, frames,
                                   memory_pass),
             "c": None}
    c_class, reason = (None, "not requested (--no-c)") if use_c is False else c_pipeline_class()
    if c_class is None and use_c:
        raise RuntimeInputError(f"bench: the C library cannot be used: {reason}")
    if c_class is not None:
        paths["c"] = _run_path(lambda: open_c_pipeline(c_class, bundle, providers, threads), kind, inputs, warmup,
                               frames, None)
        paths["c"]["library_sha256"] = c_library_sha256()   # the C code timed, as "machine" names the Python
    scoped = all(p.pop("_scoped") for p in paths.values() if p is not None)
    pre = manifest["preprocess"]
    out = {"bundle": str(bundle), "kind": kind, "model": manifest["model"].get("name"), "preprocess": pre.get("method"),
           "precision": bundle_precision(manifest), "frames": frames, "warmup": warmup, "providers": providers, "threads": threads,
           "input": ({"shape": list(pre["shape"])} if kind == "tensor" else
                     {"points_per_frame": int(np.median([len(f.points) for f in inputs[:frames]])),
                      "history_frames": pre["frames"]}) | {"source": source},
           "memory_pass_ms": float(np.median(memory_pass)) if memory_pass else None,
           "peak_rss_scope": "path" if scoped else "process",
           "machine": environment, "paths": paths}
    if c_class is None:
        out["c_unavailable"] = reason
    return out
