"""``edgeradar bench scale``: P3DP over a simulated full-size dataset with 1 and 2 local workers and Ray.

Everything is measured side by side in one run on the same files (in a temporary folder):

- a memory pass first (every ``.mat`` read once as raw bytes, from the page cache), so that
  every engine then finds the files in the page cache; its rate is the reference for the read;
- ``local_1`` (a pool of one worker process), ``local_2``, ``ray_2`` (a local Ray instance of
  2 CPUs, its start timed apart), then ``one_process`` (this process, after the others: it raises
  this process's peak memory, which is reported before it as the driver's);
- frames per second of each (``frames_per_s``: frames / wall time, fixed costs included;
  ``frames_per_s_busy``: workers x frames / the seconds workers spent on frames, what a long run
  approaches), the scaling efficiency of both (throughput with N workers / N x that of ``local_1``), the per-frame split (read the .mat, the P3DP graph, write the
  points; medians), each worker's peak resident memory;
- one frame's read taken apart (the file's bytes, ``loadmat``, the DREA -> DRAE transposing copy,
  and a plain copy of the same bytes as its reference);
- a cold read: the same files dropped from the page cache (``posix_fadvise DONTNEED``, only
  these files) and read again, the disk's read rate for this dataset.

The cubes the simulator writes are removed, so every frame reads its 260 MB ``.mat`` as a
K-Radar frame would. The machine may be shared: the load average before and after is reported.
"""

from __future__ import annotations

import multiprocessing
import os
import statistics
import tempfile
import time
from pathlib import Path

from ..data.axes import KRADAR_SHAPE
from ..data.kradar import CUBE_FOLDER
from ..preprocess.tensor_runner import preprocess_tensor_dataset
from ..scale import ScaleOptions
from ..scale.memory import peak_rss_mb
from .common import machine_info

SPLIT_KEYS = ("read_s", "graph_s", "write_s")
CPU_KEYS = ("read_cpu_s", "graph_cpu_s", "write_cpu_s")


def _simulate(out: str, sequences: int, frames: int, seed: int, shape: tuple) -> None:
    from ..sim import simulate_tensor_dataset

    simulate_tensor_dataset(out, sequences=sequences, frames=frames, seed=seed, shape=shape)


def simulate_in_child(out: Path, sequences: int, frames: int, seed: int, shape: tuple) -> None:
    """Simulate in a separate process, so that this (the driver's) peak memory stays the driver's own."""
    proc = multiprocessing.get_context("spawn").Process(target=_simulate,
                                                        args=(str(out), sequences, frames, seed, shape))
    proc.start()
    proc.join()
    if proc.exitcode != 0:
        raise RuntimeError(f"simulating the benchmark dataset failed (exit code {proc.exitcode})")


def _read_all(paths: list[Path], drop_cache: bool = False) -> dict:
    total, t0 = 0, time.perf_counter()
    for p in paths:
        with open(p, "rb") as fh:
            if drop_cache:
                os.posix_fadvise(fh.fileno(), 0, 0, os.POSIX_FADV_DONTNEED)
                continue
            while block := fh.read(1 << 24):
                total += len(block)
    seconds = time.perf_counter() - t0
    return {"bytes": total, "seconds": seconds, "gb_per_s": total / seconds / 1e9 if seconds > 0 else None}


def read_split(path: Path) -> dict:
    """Where reading one tesseract goes, side by side (seconds): the file's bytes, ``loadmat``, the DREA -> DRAE
    transposing copy :func:`~edgeradar.data.kradar.read_tesseract` makes, and a plain copy of as many bytes."""
    import numpy as np
    import scipy.io

    from ..data.kradar import read_tesseract

    marks = {}

    def timed(name, fn):
        t0 = time.perf_counter()
        value = fn()
        marks[name] = time.perf_counter() - t0
        return value

    timed("file_bytes_s", path.read_bytes)
    arr = timed("loadmat_s", lambda: scipy.io.loadmat(path, variable_names=["arrDREA"])["arrDREA"])
    drae = timed("transpose_copy_s", lambda: np.ascontiguousarray(np.transpose(arr, (0, 1, 3, 2)), dtype=np.float32))
    timed("plain_copy_s", drae.copy)
    timed("read_tesseract_s", lambda: read_tesseract(path))
    return marks


def _run(data: Path, out: Path, scale: ScaleOptions) -> dict:
    stats: list = []
    t0 = time.perf_counter()
    manifest = preprocess_tensor_dataset(data, out, "p3dp", force=True, scale=scale, frame_stats=stats)
    wall = time.perf_counter() - t0
    per_worker: dict[int, float] = {}
    for s in stats:
        per_worker[s["pid"]] = max(per_worker.get(s["pid"], 0.0), s["peak_rss_mb"])
    frames = len(manifest["frames"])
    busy = sum(sum(s["timing"].values()) for s in stats)  # seconds the workers spent on frames
    return {"engine": manifest["engine"], "workers": manifest["workers"], "frames": frames, "wall_s": wall,
            "frames_per_s": frames / wall,
            # without the fixed costs (worker start, imports, the dataset listing): what a long run approaches
            "frames_per_s_busy": manifest["workers"] * frames / busy,
            "fixed_s": wall - busy / manifest["workers"],
            "split_median_s": {k: statistics.median(s["timing"][k] for s in stats) for k in SPLIT_KEYS},
            "frame_total_median_s": statistics.median(sum(s["timing"].values()) for s in stats),
            "frame_cpu_median_s": statistics.median(s["cpu_s"] for s in stats),
            "split_cpu_median_s": {k: statistics.median(s["cpu_timing"][k] for s in stats) for k in CPU_KEYS},
            "peak_rss_mb_per_worker": sorted(per_worker.values()), "processes": len(per_worker)}


def _ray_run(data: Path, out: Path, workers: int) -> dict:
    from ..scale.ray_tasks import connect

    ray, started, start_s = connect("local", workers)  # timed apart: Ray's fixed cost
    try:
        result = _run(data, out, ScaleOptions(workers=workers, ray_address="local"))
    finally:
        if started:
            ray.shutdown()
    result["start_s"] = start_s
    result["frames_per_s_with_start"] = result["frames"] / (result["wall_s"] + start_s)
    return result


def bench_scale(sequences: int = 2, frames: int = 4, seed: int = 0, ray: bool = True,
                shape: tuple[int, int, int, int] = KRADAR_SHAPE) -> dict:
    """The measurements above; ``shape`` smaller than K-Radar's only for tests."""
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="edgeradar-bench-scale-") as tmp:
        data = Path(tmp) / "kradar"
        simulate_in_child(data, sequences, frames, seed, shape)
        for cube_dir in data.glob(f"*/{CUBE_FOLDER}"):  # read the 4D tensor, as K-Radar's frames are read
            for f in cube_dir.iterdir():
                f.unlink()
        mats = sorted(data.glob("*/radar_tesseract/*.mat"))
        memory_pass = _read_all(mats)
        runs = {"local_1": _run(data, Path(tmp) / "out", ScaleOptions(workers=1, one_worker_pool=True)),
                "local_2": _run(data, Path(tmp) / "out", ScaleOptions(workers=2))}
        ray_error = None
        if ray:
            try:
                runs["ray_2"] = _ray_run(data, Path(tmp) / "out", 2)
            except Exception as exc:  # Ray missing or failing to start: said, the rest still measured
                ray_error = str(exc)
        driver_rss = peak_rss_mb()
        runs["one_process"] = _run(data, Path(tmp) / "out", ScaleOptions(workers=1))
        tesseract_read = read_split(mats[0])
        _read_all(mats, drop_cache=True)
        cold = _read_all(mats)
    base = runs["local_1"]["frames_per_s"]
    base_busy = runs["local_1"]["frames_per_s_busy"]
    efficiency = {name: r["frames_per_s"] / (r["workers"] * base) for name, r in runs.items()
                  if name != "local_1" and r["workers"] > 1}
    efficiency_busy = {name: r["frames_per_s_busy"] / (r["workers"] * base_busy) for name, r in runs.items()
                       if name != "local_1" and r["workers"] > 1}
    # per-frame CPU seconds with 1 worker / with N: how much a frame's work grows when N share the machine
    # (memory bandwidth, caches), whatever the other users' load does to the wall time
    efficiency_cpu = {name: runs["local_1"]["frame_cpu_median_s"] / r["frame_cpu_median_s"]
                      for name, r in runs.items() if name != "local_1" and r["workers"] > 1}
    split = runs["local_1"]["split_median_s"]
    return {
        "benchmark": "scale", "method": "p3dp", "frames": len(mats), "shape": list(shape),
        "bytes_per_frame": memory_pass["bytes"] // max(1, len(mats)),
        "runs": runs, "scaling_efficiency": efficiency, "scaling_efficiency_busy": efficiency_busy,
        "scaling_efficiency_cpu": efficiency_cpu,
        "ray_start_s": runs["ray_2"]["start_s"] if "ray_2" in runs else None,
        "ray_unavailable": ray_error,
        "per_frame_split_s": split,
        "read_share_of_frame": split["read_s"] / sum(split.values()),
        # core-seconds per frame (CPU time of the worker, less sensitive to a shared machine's load than wall time)
        "frame_cpu_s": runs["local_1"]["frame_cpu_median_s"],
        "per_frame_cpu_split_s": runs["local_1"]["split_cpu_median_s"],
        "memory_pass": memory_pass, "cold_read": cold, "read_tesseract_split_s": tesseract_read,
        "driver_peak_rss_mb": driver_rss,
        "load_average_1m": {"before": load_before[0], "after": os.getloadavg()[0]},
        "machine": machine_info(),
    }
