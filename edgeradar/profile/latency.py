"""Latency on a target: measured here (onnxruntime), estimated (roofline), or read from the device.

- ``measure`` targets (``cpu-here``): each graph runs ``repeat`` times after ``warmup`` runs
  on the candidate's representative frame; median and p99 per stage and of their sum.
- ``estimate`` targets: a per-op roofline. Each op takes
  ``max(MACs / peak MACs per second, bytes moved / memory bandwidth) + op_overhead_us``:
  peak at the target's roofline precision (1 MAC = 2 FLOPs), bytes as :mod:`.cost` counts
  them (inputs read and outputs written once, no fusion, no cache reuse), one fixed cost
  per op for its launch. Post-processing (decoding, NMS on the CPU) is not included.
- ``--measured FILE.json``: the runtime's benchmark JSON (``edgeradar-runtime bench BUNDLE
  --json``) taken on the real device; its C path when present, else its Python path.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable

import numpy as np

from .._io import read_json
from ..errors import FormatError
from .cost import GraphCost
from .targets import PRECISIONS, Target

STAGES = ("preprocess", "detector", "postprocess")


def _stats(ms: list[float]) -> dict:
    a = np.asarray(ms, dtype=np.float64)
    return {"median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99))}


def time_stages(stages: dict[str, Callable[[], object]], repeat: int = 20, warmup: int = 3,
                progress: Callable[..., None] | None = None) -> dict:
    """Run the stages in order ``warmup`` times, then time ``repeat`` runs; median and p99 per stage and total."""
    for _ in range(warmup):
        for fn in stages.values():
            fn()
    per: dict[str, list[float]] = {k: [] for k in stages}
    totals = []
    for _ in range(repeat):
        total = 0.0
        for name, fn in stages.items():
            t0 = time.perf_counter()
            fn()
            dt = 1e3 * (time.perf_counter() - t0)
            per[name].append(dt)
            total += dt
        totals.append(total)
        if progress:
            progress(1)
    out = {"stages": {k: _stats(v) for k, v in per.items()}, "total": _stats(totals)}
    out["fps"] = 1e3 / out["total"]["median_ms"]
    out["basis"] = f"measured here: onnxruntime, median of {repeat} runs after {warmup} warm-up runs"
    return out


def roofline_ms(cost: GraphCost, target: Target) -> float:
    peak, bw = target.peak_macs_per_s, target.bandwidth_gb_s * 1e9
    overhead = target.op_overhead_us * 1e-6
    return 1e3 * sum(max(n.macs / peak, n.bytes / bw) + overhead for n in cost.nodes)


def roofline(costs: dict[str, GraphCost], target: Target) -> dict:
    """Estimated latency per graph (``preprocess``, ``detector``) and in total, with its assumptions."""
    stages = {k: {"median_ms": roofline_ms(c, target), "p99_ms": None} for k, c in costs.items() if c is not None}
    total = sum(s["median_ms"] for s in stages.values())
    return {"stages": stages, "total": {"median_ms": total, "p99_ms": None}, "fps": 1e3 / total if total else None,
            "basis": (f"estimate (roofline): per op max(MACs / {target.peak_tera[PRECISIONS[target.precision]]:g} "
                      f"{'TOPS' if target.precision == 'int8' else 'TFLOPS'} {target.precision} peak, bytes / "
                      f"{target.bandwidth_gb_s:g} GB/s) + {target.op_overhead_us:g} us per op; unfused ops, "
                      f"no cache reuse, post-processing not included")}


def read_measured(path: str | Path) -> dict:
    """The runtime benchmark JSON (HELPERS contract) as a latency record; one-line errors naming the key."""
    path = Path(path)
    doc = read_json(path, "measured-latency")
    for key in ("bundle", "paths"):
        if key not in doc:
            raise FormatError(f"{path}: missing key {key} (expected edgeradar-runtime bench --json output)")
    paths = doc["paths"]
    which = "c" if isinstance(paths, dict) and paths.get("c") else "python"
    run = paths.get(which) if isinstance(paths, dict) else None
    if not isinstance(run, dict) or "stages" not in run or "fps" not in run:
        raise FormatError(f"{path}: missing key paths.{which}.stages / paths.{which}.fps")
    if not isinstance(run["stages"], dict):
        raise FormatError(f"{path}: paths.{which}.stages must be an object of stages")
    if isinstance(run["fps"], bool) or not isinstance(run["fps"], (int, float)) or not math.isfinite(run["fps"]) \
            or run["fps"] <= 0:
        raise FormatError(f"{path}: paths.{which}.fps must be a number > 0, got {run['fps']!r}")
    stages = {}
    for name in (*STAGES, "total"):
        s = run["stages"].get(name)
        median = s.get("median_ms") if isinstance(s, dict) else None
        if isinstance(median, bool) or not isinstance(median, (int, float)) or not math.isfinite(median) or median < 0:
            raise FormatError(f"{path}: paths.{which}.stages.{name}.median_ms must be a number >= 0, got {median!r}")
        stages[name] = {"median_ms": float(s["median_ms"]), "p99_ms": s.get("p99_ms")}
    total = stages.pop("total")
    return {"stages": stages, "total": total, "fps": float(run["fps"]), "peak_rss_mb": run.get("peak_rss_mb"),
            "bundle": doc["bundle"], "model": doc.get("model"), "preprocess": doc.get("preprocess"),
            "precision": doc.get("precision"),
            "basis": f"measured on the device ({path.name}: {which} path, {doc.get('frames')} frames, "
                     f"providers {doc.get('providers')}, {_measured_where(doc.get('machine'))}, detector precision "
                     f"{doc.get('precision') or 'not recorded'})"}


def _measured_where(machine) -> str:
    """The bench JSON's ``machine`` in a few words: the processor, its cores, the runtime's version."""
    if not isinstance(machine, dict):
        return "machine not recorded"   # a bench JSON of a runtime before it was recorded
    cores = f"{machine['cpus']} cores" if isinstance(machine.get("cpus"), int) else "cores not recorded"
    return (f"on {machine.get('cpu_model') or 'an unnamed processor'} ({cores}), "
            f"edgeradar-runtime {machine.get('edgeradar_runtime')}")
