"""``edgeradar-runtime bench BUNDLE --profile-dir [DIR]``: where a bundle's time goes, by operator.

:func:`profile_bundle` runs the Python :class:`~.pipeline.Pipeline` on the benchmark's inputs
(:func:`~.bench.bench_inputs`: ``warmup`` frames, a ``reset()``, ``frames`` frames) with
onnxruntime's profiler on, and writes onnxruntime's own JSON profile (Chrome trace format,
one event per operator run) of each graph into a folder: ``preprocess.onnxruntime-profile.json``
and ``model.onnxruntime-profile.json``; with no folder given, a fresh temporary one
(``tempfile``), never the working directory; never the bundle or a folder inside it. Profiling adds its own overhead, so this is a
separate run after the benchmark's timed one; its shares, not its absolute times, are the result.

The summary per graph counts the timed frames only (the warm-up runs are skipped by their
``model_run`` events): ``node_ms_per_run`` (the operators' kernel time per run, summed),
``ops`` (per operator type: ``ms_per_run`` and ``share`` of ``node_ms_per_run``, largest
first) and ``nodes`` (the :data:`TOP_NODES` largest single nodes). For tensor bundles
``memory_pass_ms`` is the median ``np.sum`` over the input, timed between the frames as in
:func:`~.bench.bench_bundle`.
"""

from __future__ import annotations

import bisect
import json
import math
import os
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

from .bench import DEFAULT_FRAMES, DEFAULT_WARMUP, bench_setup, time_memory_pass, timed_frames
from .errors import RuntimeInputError
from .inputs import check_not_an_input
from .pipeline import GRAPHS, Pipeline

PROFILE_SUFFIX = ".onnxruntime-profile.json"
TOP_NODES = 10


def profile_files(out_dir: Path) -> dict[str, Path]:
    """Where :func:`profile_bundle` writes each graph's profile in ``out_dir``."""
    return {g: out_dir / f"{g}{PROFILE_SUFFIX}" for g in GRAPHS}


def _within(ts: float, runs: list[tuple[float, float]]) -> bool:
    """``ts`` inside one of the sorted ``runs`` (start, end): a bisection, not a scan of every run."""
    k = bisect.bisect_right(runs, (ts, math.inf)) - 1
    return k >= 0 and ts <= runs[k][1]


def summarise_profile(path: str | Path, skip_runs: int = 0) -> dict:
    """Kernel time by operator type and by node in an onnxruntime profile, without its first ``skip_runs`` runs."""
    try:
        events = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise RuntimeInputError(f"{path}: not an onnxruntime profile ({exc})") from None
    runs = sorted((e["ts"], e["ts"] + e["dur"]) for e in events
                  if e.get("cat") == "Session" and e.get("name") == "model_run")[skip_runs:]
    by_op, by_node = defaultdict(float), defaultdict(float)
    op_of = {}
    for e in events:
        name = e.get("name", "")
        if e.get("cat") != "Node" or not name.endswith("_kernel_time"):
            continue
        if not _within(e["ts"], runs):
            continue
        op = e.get("args", {}).get("op_name", "?")
        node = name[:-len("_kernel_time")]
        by_op[op] += e["dur"] / 1e3
        by_node[node] += e["dur"] / 1e3
        op_of[node] = op
    n = max(len(runs), 1)
    total = sum(by_op.values()) / n

    def rows(table, key):
        out = []
        for k, ms in sorted(table.items(), key=lambda kv: -kv[1]):
            row = {key: k, "ms_per_run": ms / n, "share": (ms / n) / total if total else None}
            if key == "node":
                row["op"] = op_of[k]
            out.append(row)
        return out

    return {"runs": len(runs), "node_ms_per_run": total, "ops": rows(by_op, "op"),
            "nodes": rows(by_node, "node")[:TOP_NODES]}


def check_profile_dir(out_dir: str | Path, force: bool, bundle: str | Path) -> Path:
    """Refuse a ``--profile-dir`` that is a file or holds profiles (unless ``force``), or is ``bundle`` or inside it
    (even with ``force``: the profiler never writes into its input), before any work is done."""
    out_dir = Path(out_dir)
    check_not_an_input("--profile-dir", out_dir, [bundle], "folder")
    if out_dir.exists() and not out_dir.is_dir():
        raise RuntimeInputError(f"--profile-dir {out_dir}: exists and is not a folder")
    existing = [p for p in profile_files(out_dir).values() if p.exists()]
    if existing and not force:
        raise RuntimeInputError(f"--profile-dir {out_dir}: {existing[0].name} exists; choose another folder "
                                f"or pass --force")
    return out_dir


def _output_dir(out_dir: str | Path | None, force: bool, bundle: Path) -> Path:
    if out_dir is None:
        return Path(tempfile.mkdtemp(prefix="edgeradar-profile-"))
    out_dir = check_profile_dir(out_dir, force, bundle)
    out_dir.mkdir(parents=True, exist_ok=True)
    return out_dir


def profile_bundle(bundle: str | Path, out_dir: str | Path | None = None, frames: int = DEFAULT_FRAMES,
                   warmup: int = DEFAULT_WARMUP, providers=None, threads: int | None = None, force: bool = False) -> dict:
    """Profile ``bundle``'s graphs by operator (see the module docstring); returns the summary."""
    bundle, manifest, kind, providers, threads, inputs, source = bench_setup("profile", bundle, frames, warmup,
                                                                            providers, threads)
    out_dir = _output_dir(out_dir, force, bundle)
    targets = profile_files(out_dir)
    memory_pass = []
    with tempfile.TemporaryDirectory(dir=out_dir, prefix=".profile-tmp-") as tmp:
        pipe = Pipeline(bundle, providers, threads, profile_dir=tmp)
        try:
            for frame, _, _ in timed_frames(pipe, kind, inputs, warmup, frames):
                if kind == "tensor":
                    memory_pass.append(time_memory_pass(frame.tensor))
            written = pipe.end_profiling()
        finally:
            pipe.close()
        graphs = {g: summarise_profile(written[g], skip_runs=warmup) for g in GRAPHS}
        for g in GRAPHS:
            os.replace(written[g], targets[g])   # same folder: a rename, never a half-written profile
    return {"bundle": str(bundle), "kind": kind, "model": manifest["model"].get("name"),
            "preprocess": manifest["preprocess"].get("method"), "frames": frames, "warmup": warmup,
            "providers": providers, "threads": threads, "input_source": source, "dir": str(out_dir),
            "memory_pass_ms": float(np.median(memory_pass)) if memory_pass else None,
            "graphs": {g: {"file": str(targets[g]), **graphs[g]} for g in GRAPHS}}
