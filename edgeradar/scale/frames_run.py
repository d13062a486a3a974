"""One dataset run: every frame's job mapped over the workers into a resumable output folder.

What the dataset runners (``preprocess tensor``, ``preprocess points``) share: the config hash
of the manifest's header, the frames a rerun can skip, the journal, failed frames named at the
end, and the manifest written in input order with the engine and worker count. A frame job
returns ``{"entry": manifest entry, "timing": {..._s}, "peak_rss_mb": ..}``; only the entry goes
into the manifest, so a frame's bytes and its entry do not depend on the engine.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path
from typing import Callable, Sequence

from .failures import ItemFailed, raise_failures
from .mapping import engine_fields, map_ordered
from .memory import peak_rss_mb
from .options import ScaleOptions
from .resume import HASH_KEY, ResumableDir, config_hash, sources_stat


def clock() -> tuple[float, float]:
    """A mark for :func:`frame_result`: (wall ``perf_counter``, this process's CPU ``process_time``)."""
    return time.perf_counter(), time.process_time()


def frame_result(entry: dict, started, read, computed) -> dict:
    """What a frame job returns: the entry, the wall-time split and the CPU seconds of each step (marks from
    :func:`clock`; on a shared machine CPU seconds are what a frame costs a core), this worker's peak memory."""
    end = clock()
    marks = {"read": (started, read), "graph": (read, computed), "write": (computed, end)}
    return {"entry": entry, "timing": {f"{k}_s": b[0] - a[0] for k, (a, b) in marks.items()},
            "cpu_timing": {f"{k}_cpu_s": b[1] - a[1] for k, (a, b) in marks.items()},
            "cpu_s": end[1] - started[1], "peak_rss_mb": peak_rss_mb(), "pid": os.getpid()}


@dataclasses.dataclass(frozen=True)
class FrameTask:
    """What the driver knows of a frame before running it: its output file and the files it reads (its own first)."""

    file: str
    sources: tuple[Path, ...]


def run_frames(out_dir: Path, header: dict, tasks: Sequence[FrameTask], job: Callable[[int], dict], *,
               scale: ScaleOptions | None, force: bool, resume: bool, finish: Callable[[Path, dict], None],
               progress: Callable[..., None] | None = None, frame_stats: list | None = None) -> dict:
    """Run ``job(index)`` for every task not already done; returns the manifest (header, engine, frames).

    ``job`` writes frame ``index``'s output under ``job.folder`` (the work folder, set here) and
    returns its result. ``finish(folder, manifest)`` writes the manifest. ``frame_stats``, when
    given, receives each frame's timing and peak RSS (for ``bench scale``).
    """
    scale = scale or ScaleOptions(workers=1)
    chash = config_hash({**header, "input": str(Path(header["input"]).resolve())})  # wherever it is run from
    run = ResumableDir(out_dir, chash, force=force, resume=resume).open()
    todo = [i for i, t in enumerate(tasks) if run.finished(t.file, sources_stat(t.sources)) is None]
    if progress is not None and len(tasks) > len(todo):
        progress(len(tasks) - len(todo))  # frames a previous run finished
    job = dataclasses.replace(job, folder=str(run.folder))

    def on_result(k: int, value) -> None:
        if not isinstance(value, ItemFailed):
            run.record(value["entry"])
            if frame_stats is not None:
                frame_stats.append({k: value[k] for k in ("timing", "cpu_timing", "cpu_s", "peak_rss_mb", "pid")})

    info: dict = {}
    results = map_ordered(job, todo, progress=progress, name=lambda i: str(tasks[i].sources[0]), on_result=on_result,
                          info=info, **scale.map_kwargs())
    raise_failures(results, "frames", f"the other frames are written in {run.folder}; rerun the same command to "
                                      f"redo only the failed ones")
    manifest = dict(header)
    manifest[HASH_KEY] = chash
    manifest.update(engine_fields(info))
    if scale.ray_address is not None and scale.record().get("ray_address"):
        manifest["ray_address"] = scale.ray_address
    manifest["frames"] = [run.entries[t.file] for t in tasks]
    run.complete(lambda folder: finish(folder, manifest))
    return {**manifest, "resumed_frames": len(tasks) - len(todo)}  # returned, not written: the same run's bytes
