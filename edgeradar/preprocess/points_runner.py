"""Run a point method over every frame of every sequence (``edgeradar preprocess points``).

Input: an edgeradar point dataset or a View-of-Delft radar folder
(:func:`edgeradar.data.open_point_sequences`). For frame i of a sequence the method sees
frames i, i-1, ..., i-(frames-1) (fewer at a sequence start). Output:
``OUT/<sequence>/<frame stem>.npy`` (float32, N x 7: x, y, z, v_r, rcs, rho, dt) and
``OUT/manifest.json``; the folder is renamed into place when complete.

Each frame is one job (:class:`PointFrameJob`) that reads its own history window, so frames
run in any order on any worker (:mod:`edgeradar.scale`) and give the bytes of a one-process
run; the output is resumable (:mod:`edgeradar.scale.resume`).
"""

from __future__ import annotations

import dataclasses
import secrets
from pathlib import Path
from typing import Any, Callable

from edgeradar_runtime import Frame

from .. import __version__
from .._io import write_npy
from ..data import open_point_sequences
from ..geometry import PAPER_ROI
from ..scale import ScaleOptions
from ..scale.frames_run import FrameTask, clock, frame_result, run_frames
from ..scale.resume import file_sha256, sources_stat
from ..scale.worker_cache import per_run
from .align import OUTPUT_COLUMNS
from .output import check_output, finish_manifest
from .point_methods import point_config, process_frames


def count_frames(in_dir: str | Path) -> int:
    return sum(len(s.stems) for s in open_point_sequences(in_dir))


def frame_index(sequences) -> list[tuple[int, int]]:
    """(sequence, frame) of every frame, in the order of the manifest."""
    return [(s, i) for s, seq in enumerate(sequences) for i in range(len(seq.frames))]


def history_window(frames: list, i: int, n: int) -> list:
    """Frames i, i-1, ..., i-(n-1) of a sequence (fewer at its start): newest first."""
    return [frames[k] for k in range(i, max(-1, i - n), -1)]


def _listing(in_dir: str) -> tuple[list, list[tuple[int, int]]]:
    sequences = open_point_sequences(in_dir)
    return sequences, frame_index(sequences)


@dataclasses.dataclass(frozen=True)
class PointFrameJob:
    """One output frame (picklable): reads its history window, runs the method, writes, returns the entry."""

    in_dir: str
    method: str
    config: Any
    backend: str
    run_id: str
    folder: str = ""

    def __call__(self, index: int) -> dict:
        sequences, index_of = per_run(self.run_id, lambda: _listing(self.in_dir))
        s, i = index_of[index]
        seq = sequences[s]
        frames = seq.frames
        poses, times = seq.poses, seq.timestamps
        window = history_window(frames, i, self.config.frames)
        t0 = clock()
        history = [Frame(f.points(), poses[i - k], float(times[i - k])) for k, f in enumerate(window)]
        t1 = clock()
        pts = process_frames(history, self.method, self.config, backend=self.backend)
        t2 = clock()
        rel = str(Path(seq.name) / f"{frames[i].stem}.npy")
        write_npy(Path(self.folder) / rel, pts)
        entry = {"sequence": seq.name, "frame": frames[i].stem, "weather": seq.weather, "file": rel,
                 "frames_aligned": len(history), "points": int(len(pts)),
                 "sha256": file_sha256(Path(self.folder) / rel),
                 "source_stat": sources_stat(f.points_path for f in window)}
        return frame_result(entry, t0, t1, t2)


def preprocess_points_dataset(in_dir: str | Path, out_dir: str | Path, method: str, config: Any = None, *,
                              reference: bool = False, force: bool = False, resume: bool = False,
                              scale: ScaleOptions | None = None, progress: Callable[..., None] | None = None,
                              frame_stats: list | None = None) -> dict:
    """Process every frame; returns the manifest. ``scale``, ``resume``: as for
    :func:`~edgeradar.preprocess.tensor_runner.preprocess_tensor_dataset`."""
    sequences = open_point_sequences(in_dir)
    out_dir = check_output(out_dir, True, in_dir)  # an existing out_dir is decided by run_frames (--resume)
    config = point_config(method, config)
    backend = "reference" if reference else "torch"
    header = {"format": "edgeradar-points/1", "kind": "points", "edgeradar_version": __version__,
              "input": str(Path(in_dir)), "method": method, "params": config.to_dict(),
              "backend": backend, "roi": PAPER_ROI.to_dict(), "columns": list(OUTPUT_COLUMNS)}
    tasks = []
    for seq in sequences:
        _ = (seq.poses, seq.timestamps)  # read and validated once per sequence, before any frame runs
        frames = seq.frames
        for i, frame in enumerate(frames):
            window = history_window(frames, i, config.frames)
            tasks.append(FrameTask(str(Path(seq.name) / f"{frame.stem}.npy"), tuple(f.points_path for f in window)))
    job = PointFrameJob(str(Path(in_dir).resolve()), method, config, backend, secrets.token_hex(8))
    return run_frames(out_dir, header, tasks, job, scale=scale, force=force, resume=resume, finish=finish_manifest,
                      progress=progress, frame_stats=frame_stats)
